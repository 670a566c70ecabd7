"""Console helpers shared by the command-line entry points (``tracdem.cli``, ``tracdem.sweep.cli``)."""

from __future__ import annotations

import os
import re
import sys
import tempfile

import typer
from rich.console import Console
from rich.text import Text

# C0 and C1 control characters and the bidirectional overrides
_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u200e\u200f\u202a-\u202e\u2066-\u2069]+")

#: the line Warp's native library prints on stderr when it initialises on a machine without a CUDA driver
WARP_NO_DRIVER = b"Warp CUDA warning: Could not find or load the NVIDIA CUDA driver"


def out_console() -> Console:
    return Console(highlight=False)


def err_console() -> Console:
    return Console(stderr=True, highlight=False)


def printable(text: object) -> str:
    """``text`` safe to print on a terminal, on one line: control characters (an escape sequence in a scenario's
    title could clear the screen or retitle the window) and bidirectional overrides removed, line breaks and
    tabs made spaces."""
    return _CONTROL.sub("", re.sub(r"[\t\n\r\v\f]+", " ", str(text))).strip()


def plain(text: object, style: str = "") -> Text:
    """``printable(text)`` as a rich ``Text``: printed as it is, no markup (``[bold]``) or emoji codes read."""
    return Text(printable(text), style=style)


def fail(field: str, message: str, code: int = 2) -> typer.Exit:
    """Print ``error: field: message`` in red on stderr; return the ``typer.Exit`` to raise."""
    err_console().print(Text(f"error: {field}: {message}", style="bold red"), soft_wrap=True)
    return typer.Exit(code)


def init_warp_quietly() -> None:
    """Initialise Warp (once; later calls do nothing) without the "Could not find or load the NVIDIA CUDA driver"
    warning its native library prints on every start on a machine without CUDA.

    The library writes it with ``fprintf(stderr)`` from ``wp.init()``, below Python and ``wp.config``: file
    descriptor 2 is captured while Warp initialises and everything else it printed there (a real error, a driver
    too old) is written back, so only that line, which says nothing on a CPU-only machine, is dropped. A CUDA
    device that was asked for and is missing is reported by the caller (``--device``)."""
    import warp as wp

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    try:
        saved = os.dup(2)
        capture = tempfile.TemporaryFile()
    except OSError:  # no descriptor 2 to redirect: let the line through
        wp.init()
        return
    try:
        os.dup2(capture.fileno(), 2)
        try:
            wp.init()
        finally:
            try:
                sys.stderr.flush()
            except (AttributeError, OSError, ValueError):
                pass
            os.dup2(saved, 2)
            capture.seek(0)
            text = capture.read()
            rest = b"".join(line for line in text.splitlines(keepends=True) if WARP_NO_DRIVER not in line)
            if rest:
                os.write(2, rest)
    finally:
        os.close(saved)
        capture.close()
