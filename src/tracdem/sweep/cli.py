"""``tracdem sweep SWEEP [--out DIR] [--workers N] [--scheduler ADDRESS] [--device cpu|cuda]``.

``sweep_command`` is the command (``tracdem.cli`` registers it as ``sweep``); ``python -m tracdem.sweep`` runs
it on its own. Exit codes: 0 every variant done; 1 some variant failed (the summary gives each error); 2 the
sweep file or a command-line value is invalid (``error: <field>: <message>``); 130 interrupted with Ctrl-C
(finished variants are kept; the same command resumes the rest).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated, Any, Optional

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeElapsedColumn
from rich.table import Table
from rich.text import Text

__all__ = ["app", "main", "sweep_command"]


from tracdem.core.console import err_console as _err  # noqa: E402
from tracdem.core.console import fail as _fail  # noqa: E402
from tracdem.core.console import out_console as _out  # noqa: E402


def _fail_problems(e: Exception) -> typer.Exit:
    field = getattr(e, "field", "sweep")
    problems = getattr(e, "problems", None) or [(field, str(e)[len(field) + 2:])]
    console = _err()
    for f, message in problems:
        console.print(Text(f"error: {f}: {message}", style="bold red"), soft_wrap=True)
    return typer.Exit(2)


def _fmt(v: Any, spec: str = ".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec) if isinstance(v, (int, float)) else str(v)


class _Display:
    """The sweep's progress: a bar over the variants (done, running, failed, pending) and one line per running
    variant with its simulated time; a line per variant as it finishes."""

    def __init__(self, console: Console, label: str):
        self.console = console
        self.progress = Progress(
            TextColumn("{task.description}"),
            BarColumn(bar_width=24),
            TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(),
            console=console,
        )
        self.label = label
        self.overall: TaskID | None = None
        self.rows: dict[str, TaskID] = {}

    def __enter__(self) -> "_Display":
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    def __call__(self, p: Any) -> None:
        for name, status in p.finished.items():
            if status.get("status") == "done":
                self.progress.console.print(Text(f"done    {name} ({_fmt(status.get('wall_time'), '.1f')} s)",
                                                 style="green"))
            else:
                self.progress.console.print(Text(f"failed  {name}: {status.get('error')}", style="red"),
                                            soft_wrap=True)
        info = (f"{p.done} done, {len(p.running)} running, {p.failed} failed, {p.pending} pending"
                + (f" ({p.skipped} finished earlier)" if p.skipped else ""))
        if self.overall is None:
            self.overall = self.progress.add_task(f"[bold]{self.label}", total=p.total,
                                                  completed=p.done + p.failed, info=info)
        else:
            self.progress.update(self.overall, total=p.total, completed=p.done + p.failed, info=info)
        now = {r.name: r for r in p.running}
        for name in list(self.rows):
            if name not in now:
                self.progress.remove_task(self.rows.pop(name))
        for name, r in now.items():
            total = r.end_time or 1.0
            done = min(r.time or 0.0, total)
            info = f"t {_fmt(r.time, '.4g')}/{_fmt(r.end_time, '.4g')} s"
            if name in self.rows:
                self.progress.update(self.rows[name], total=total, completed=done, info=info)
            else:
                self.rows[name] = self.progress.add_task(f"  {name}", total=total, completed=done, info=info)


def _summary_table(rows: list[dict[str, Any]], title: str) -> Table:
    table = Table(title=title, show_header=True, header_style="bold")
    errors = any(r.get("error") for r in rows)
    for c in ("variant", "status", "wall s", "KE (J)", "Z", "mean traction (Pa)", "Spearman F-t") + (
            ("error",) if errors else ()):
        table.add_column(c, overflow="fold")
    for r in rows:
        cells = [r["name"], r["status"], _fmt(r.get("wall_time"), ".1f"), _fmt(r.get("kinetic_energy")),
                 _fmt(r.get("coordination"), ".3f"), _fmt(r.get("mean_traction")),
                 _fmt(r.get("spearman_force_traction"), ".3f")]
        table.add_row(*cells, *([r.get("error") or ""] if errors else []))
    return table


def sweep_command(
    sweep: Annotated[Path, typer.Argument(metavar="SWEEP", help="sweep file (TOML)", show_default=False)],
    out: Annotated[Optional[Path], typer.Option(
        "--out", "-o", help="sweep folder: one results folder per variant, sweep.csv, sweep.h5 "
                            "(default: out/<sweep stem>)", show_default=False)] = None,
    workers: Annotated[Optional[int], typer.Option(
        "--workers", "-w", min=1, help="worker processes of the local cluster (default: one per core)",
        show_default=False)] = None,
    scheduler: Annotated[Optional[str], typer.Option(
        "--scheduler", help="run on an existing Dask cluster: its scheduler address (tcp://host:8786) or "
                            "scheduler file", show_default=False)] = None,
    device: Annotated[Optional[str], typer.Option(
        help="Warp device of every variant: cpu, cuda or cuda:N (default: each scenario's)",
        show_default=False)] = None,
    retries: Annotated[int, typer.Option(
        min=0, help="times a run whose worker was lost is submitted again")] = 2,
    retry_failed: Annotated[bool, typer.Option(
        "--retry-failed", help="run the variants that failed before again (default: keep their failure)")] = False,
    threads: Annotated[Optional[int], typer.Option(
        "--threads", min=1, help="CPU threads of each run (default: the cores shared out between the workers, "
                                 "workers x threads <= cores)", show_default=False)] = None,
) -> None:
    """Run every variant of a parameter sweep on Dask (local worker processes, or an existing cluster).

    Variants already done are skipped and interrupted ones resume from their checkpoints, so the same command
    continues a sweep that was stopped.
    """
    from tracdem.core.errors import ScenarioError
    from tracdem.sweep.spec import load_sweep

    if device is not None and not re.fullmatch(r"cpu|cuda(:\d+)?", device):
        raise _fail("--device", f"must be cpu, cuda or cuda:N, got {device!r}")
    if workers is not None and scheduler is not None:
        raise _fail("--workers", "sizes the local cluster; with --scheduler the cluster has its own workers")
    if device is not None and device.startswith("cuda") and scheduler is None:
        import warp as wp

        wp.config.log_level = getattr(wp, "LOG_ERROR", 40)
        if not wp.is_cuda_available():
            raise _fail("--device", f"{device} is not available on this machine (CUDA not found; "
                                    f"use --device cpu)")
    try:
        sw = load_sweep(sweep)
    except ScenarioError as e:
        raise _fail_problems(e) from None
    out_dir = out if out is not None else Path("out") / sw.stem
    console = _out()
    label = sw.title or sweep.name
    console.print(f"{label}: {len(sw.variants)} variant{'s' if len(sw.variants) != 1 else ''} of "
                  f"{sw.base_path.name} -> {out_dir}")

    def on_cluster(client: Any) -> None:
        try:
            n = len(client.scheduler_info().get("workers", {}))
        except Exception:  # noqa: BLE001 - informative only
            n = 0
        where = f"the Dask scheduler at {scheduler}" if scheduler else "a local Dask cluster"
        link = getattr(client, "dashboard_link", None)
        import importlib.util

        dash = f", dashboard {link}" if link and importlib.util.find_spec("bokeh") else ""
        console.print(f"running on {where}: {n} worker{'s' if n != 1 else ''}{dash}")

    from tracdem.sweep.dispatch import run_sweep

    try:
        with _Display(console, "sweep") as display:
            def on_split(w: int, t: int) -> None:
                from tracdem.engine.threads import available_cores

                console.print(f"{w} worker{'s' if w != 1 else ''} x {t} thread{'s' if t != 1 else ''} on "
                              f"{available_cores()} cores")

            result = run_sweep(sw, out_dir, scheduler=scheduler, workers=workers, device=device, retries=retries,
                               retry_failed=retry_failed, progress=display, on_cluster=on_cluster,
                               threads=threads, on_split=on_split)
    except ScenarioError as e:
        raise _fail_problems(e) from None
    except KeyboardInterrupt:
        _err().print(Text(f"interrupted; the finished variants in {out_dir} are kept. Run the same command again "
                          f"to resume the others", style="yellow"), soft_wrap=True)
        raise typer.Exit(130) from None
    except OSError as e:
        if scheduler is not None:
            raise _fail("--scheduler", f"cannot reach the Dask scheduler {scheduler!r}: {e}", 2) from None
        raise
    rows = result.rows
    if len(rows) <= 60:
        console.print(_summary_table(rows, str(out_dir)))
    n_done, n_failed = len(result.done), len(result.failed)
    console.print(f"{n_done} done, {n_failed} failed of {len(rows)}"
                  + (f" ({len(result.skipped)} finished earlier, not run again)" if result.skipped else "")
                  + f"; summary in {out_dir / 'sweep.csv'} and {out_dir / 'sweep.h5'}")
    if n_failed or n_done < len(rows):
        raise typer.Exit(1)


app = typer.Typer(name="tracdem-sweep", add_completion=False, pretty_exceptions_show_locals=False)
app.command(name="sweep")(sweep_command)


def main() -> None:
    """``python -m tracdem.sweep SWEEP ...``."""
    app()
