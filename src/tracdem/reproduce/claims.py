"""Claims of the paper as numbers, and what a reproduced case returns.

A ``Claim`` is one statement of the paper (or of docs/reproduction.md, "The paper's scenarios") with what this
code measured and whether the statement holds: ``holds`` is True or False for a check, None for a value that is
only reported (context for the reader, no verdict). A case's ``check(measured, quick)`` turns a dictionary of
measured numbers into claims, so that a check can be fed a perturbed result and shown to fail (tests/reproduce).

The constructors below cover the kinds of claims the cases make:

* ``approx(name, paper, measured, rel=...)``: ``|measured - paper| <= rel |paper|`` (or ``abs_tol``);
* ``above(name, limit, measured)`` / ``below(...)``: a one-sided bound (strict);
* ``true(name, paper_text, measured_text, holds)``: a statement that is true or false;
* ``info(name, paper_text, measured)``: a reported value without a verdict.

NaN never holds (a missing measurement fails its check).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["CaseResult", "Claim", "above", "approx", "below", "fmt", "info", "true"]


@dataclass
class Claim:
    """One claim: ``paper`` says it, ``measured`` is what we got, ``holds`` the verdict (None: reported only).

    ``tolerance`` says how the verdict was reached ("1 %", "< 0.5", ...); ``value`` keeps the measured number
    (NaN for statements) for the JSON summary.
    """

    name: str
    paper: str
    measured: str
    holds: bool | None
    tolerance: str = ""
    value: float = math.nan

    @property
    def verdict(self) -> str:
        return {True: "yes", False: "NO", None: "-"}[self.holds]

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "paper": self.paper, "measured": self.measured, "holds": self.holds,
                "tolerance": self.tolerance, "value": None if not math.isfinite(self.value) else self.value}


@dataclass
class CaseResult:
    """What one case returns: its claims, its figures (paths), its wall time (s) and where it ran."""

    name: str
    title: str
    quick: bool
    claims: list[Claim] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    wall_time: float = math.nan  # s
    machine: str = ""
    command: str = ""
    out_dir: Path | None = None
    paper_section: str = ""
    scenarios: tuple[str, ...] = ()
    notes: list[str] = field(default_factory=list)
    error: str | None = None  # the run itself failed (an exception): the case fails
    measured: dict = field(default_factory=dict)  # the numbers the claims were checked on

    @property
    def checks(self) -> list[Claim]:
        return [c for c in self.claims if c.holds is not None]

    @property
    def failed(self) -> list[Claim]:
        return [c for c in self.claims if c.holds is False]

    @property
    def ok(self) -> bool:
        return self.error is None and not self.failed and bool(self.checks)

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "title": self.title, "quick": self.quick, "ok": self.ok,
                "wall_time_s": self.wall_time, "machine": self.machine, "command": self.command,
                "paper_section": self.paper_section, "scenarios": list(self.scenarios),
                "out_dir": None if self.out_dir is None else str(self.out_dir),
                "figures": [str(p) for p in self.figures], "notes": self.notes, "error": self.error,
                "claims": [c.as_dict() for c in self.claims], "measured": _plain(self.measured)}


def _plain(v: Any) -> Any:
    """``v`` with numpy scalars and arrays, paths and NaN made JSON-friendly."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, Path):
        return str(v)
    if hasattr(v, "tolist"):
        return _plain(v.tolist())
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def fmt(value: float, unit: str = "", digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits and its unit ("nan" when not finite)."""
    if value is None or not math.isfinite(float(value)):
        return "nan"
    text = f"{float(value):.{digits}g}"
    return f"{text} {unit}".rstrip()


def _finite(x: float) -> bool:
    return x is not None and math.isfinite(float(x))


def approx(name: str, paper: float, measured: float, *, unit: str = "", rel: float | None = None,
           abs_tol: float | None = None, paper_text: str | None = None, digits: int = 4) -> Claim:
    """``measured`` equals ``paper`` within ``rel`` (relative) or ``abs_tol`` (absolute, in ``unit``)."""
    if (rel is None) == (abs_tol is None):
        raise ValueError("give exactly one of rel and abs_tol")
    tol = rel * abs(paper) if rel is not None else abs_tol
    holds = _finite(measured) and abs(float(measured) - paper) <= tol
    tol_text = f"{rel * 100:g} %" if rel is not None else f"+/- {fmt(abs_tol, unit)}"
    m = fmt(measured, unit, digits)
    if _finite(measured) and paper != 0.0:
        m += f" ({(float(measured) / paper - 1.0) * 100:+.2f} %)"
    return Claim(name, paper_text or fmt(paper, unit, digits), m, bool(holds), tol_text,
                 float(measured) if _finite(measured) else math.nan)


def above(name: str, limit: float, measured: float, *, unit: str = "", paper_text: str | None = None,
          digits: int = 4) -> Claim:
    """``measured > limit``."""
    holds = _finite(measured) and float(measured) > limit
    return Claim(name, paper_text or f"> {fmt(limit, unit, digits)}", fmt(measured, unit, digits), bool(holds),
                 f"> {fmt(limit, unit, digits)}", float(measured) if _finite(measured) else math.nan)


def below(name: str, limit: float, measured: float, *, unit: str = "", paper_text: str | None = None,
          digits: int = 4) -> Claim:
    """``measured < limit``."""
    holds = _finite(measured) and float(measured) < limit
    return Claim(name, paper_text or f"< {fmt(limit, unit, digits)}", fmt(measured, unit, digits), bool(holds),
                 f"< {fmt(limit, unit, digits)}", float(measured) if _finite(measured) else math.nan)


def true(name: str, paper_text: str, measured_text: str, holds: bool, *, tolerance: str = "",
         value: float = math.nan) -> Claim:
    """A statement that holds or not."""
    return Claim(name, paper_text, measured_text, bool(holds), tolerance, value)


def info(name: str, paper_text: str, measured: float | str, *, unit: str = "", digits: int = 4) -> Claim:
    """A value reported for context, without a verdict."""
    if isinstance(measured, str):
        return Claim(name, paper_text, measured, None)
    return Claim(name, paper_text, fmt(measured, unit, digits), None, "",
                 float(measured) if _finite(measured) else math.nan)
