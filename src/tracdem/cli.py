"""The ``tracdem`` command line: a thin layer over ``load_scenario``, ``Simulation`` and ``open_results``.

    tracdem run SCENARIO [--out DIR] [--overwrite] [--device cpu|cuda] [--until T] [--force-dt] [--no-vtk]
    tracdem resume DIR [--until T] [--device cpu|cuda]
    tracdem info DIR [--quick]

Exit codes: 0 done; 1 the simulation blew up (the message names the step, the particle and the last good
frame); 2 the scenario or a command-line value is invalid (``error: <field>: <message>``, no traceback), the
results folder is being written by another run or holds an earlier run (``run`` without ``--overwrite``), or a
results or checkpoint file is damaged (truncated, corrupt: the message names the file); 130 interrupted with
Ctrl-C (the simulation has closed its files; every finished frame is readable and ``tracdem resume DIR``
continues from the last checkpoint).

A run holds ``DIR/.tracdem.lock`` while it writes (``tracdem.io.results.prepare_results_folder``): a second
``run`` or ``resume`` into DIR is refused at once, and readers open the file in SWMR mode only while it is held.
"""

from __future__ import annotations

import json
import math
import re
import time
import tomllib
import warnings
from pathlib import Path
from typing import Annotated, Any, Optional

import numpy as np
import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeRemainingColumn
from rich.table import Table
from rich.text import Text

from tracdem.core.errors import ScenarioError, SimulationBlowUp

app = typer.Typer(
    name="tracdem",
    help="Discrete element simulations of spheres and convex polyhedra with contact areas and tractions (NVIDIA "
         "Warp).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
)


from tracdem.core.console import err_console as _err  # noqa: E402
from tracdem.core.console import fail as _fail  # noqa: E402
from tracdem.core.console import out_console as _out  # noqa: E402
from tracdem.core.console import plain as _plain  # noqa: E402
from tracdem.core.console import printable as _printable  # noqa: E402


def _flags_without_metavar() -> None:
    """Flags (``--overwrite``, ``--help``) without a ``<bool>`` after them in ``--help``: typer's rich help shows
    the type of every option, flags too (its plain help leaves them out, as click does)."""
    try:
        from typer.core import TyperOption
    except ImportError:  # pragma: no cover - typer always has it
        return
    shown = getattr(TyperOption, "display_type_rich", None)
    if shown is None or getattr(shown, "_tracdem_flags", False):
        return

    def display_type_rich(self, ctx):  # noqa: ANN001 - typer's signature
        if getattr(self, "is_flag", False) and self.metavar is None:
            return None
        return shown(self, ctx)

    display_type_rich._tracdem_flags = True  # type: ignore[attr-defined]
    TyperOption.display_type_rich = display_type_rich  # type: ignore[method-assign]


_flags_without_metavar()


def _fail_scenario(e: ScenarioError) -> typer.Exit:
    problems = getattr(e, "problems", None) or [(e.field, str(e)[len(e.field) + 2:])]
    console = _err()
    for field, message in problems:
        console.print(Text(f"error: {field}: {message}", style="bold red"), soft_wrap=True)
    return typer.Exit(2)


_THREADS_HELP = ("CPU threads the step's kernels are split over (default: the scenario's simulation.threads, "
                 "else $TRACDEM_THREADS, else the cores this process may use); results do not depend on it")


def _check_threads(threads: str | None) -> int | None:
    """``--threads`` as a positive whole number (None passes)."""
    if threads is None:
        return None
    try:
        t = int(threads)
    except ValueError:
        raise _fail("--threads", f"must be a positive whole number, got {threads!r}") from None
    if t < 1:
        raise _fail("--threads", f"must be >= 1, got {threads!r}")
    return t


def _check_device(device: str | None, field: str = "--device") -> str | None:
    """``device`` if it names a Warp device this machine has (None passes); ``field`` names it in errors."""
    if device is None:
        return None
    if not re.fullmatch(r"cpu|cuda(:\d+)?", device):
        raise _fail(field, f"must be cpu, cuda or cuda:N, got {device!r}")
    if device.startswith("cuda"):
        _quiet_warp()
        import warp as wp

        if not wp.is_cuda_available():
            raise _fail(field, f"{device} is not available on this machine (CUDA not found; use --device cpu)")
    return device


def _quiet_warp() -> None:
    """Keep Warp's start-up and module-load messages out of the command's output, and initialise it without the
    native library's "no CUDA driver" line on a CPU-only machine (``init_warp_quietly``)."""
    import warp as wp

    from tracdem.core.console import init_warp_quietly

    # warp 1.19 logs by level (``wp.config.quiet`` no longer silences the start-up banner)
    wp.config.log_level = getattr(wp, "LOG_WARNING", 30)
    init_warp_quietly()


def _check_until(until: float | None) -> float | None:
    if until is not None and not (math.isfinite(until) and until > 0.0):
        raise _fail("--until", f"must be > 0 s, got {until!r}")
    return until


class _ProgressBar:
    """Progress callback for ``Simulation.run``: simulated time, steps/s, ETA, particles and contacts."""

    def __init__(self, console: Console, description: str):
        self.progress = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(bar_width=24),
            TextColumn("t {task.completed:.4f}/{task.total:.4g} s"),
            TextColumn("{task.fields[rate]} steps/s"),
            TextColumn("{task.fields[particles]} particles"),
            TextColumn("{task.fields[contacts]} contacts"),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=console,
        )
        self.description = description
        self.task: TaskID | None = None
        self.last = None

    def __enter__(self) -> "_ProgressBar":
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    def __call__(self, p: Any) -> None:
        self.last = p
        fields = {"rate": f"{p.steps_per_second:,.0f}", "particles": f"{p.n_particles:,}",
                  "contacts": f"{p.n_contacts:,}"}
        if self.task is None:
            self.task = self.progress.add_task(self.description, total=p.end_time, completed=p.time, **fields)
        else:
            self.progress.update(self.task, total=p.end_time, completed=p.time, **fields)

    def finish(self, sim: Any) -> None:
        """The state at the end of the run: the last report came before the final frame was computed, so its
        contact count was the previous frame's."""
        if self.task is not None:
            self.progress.update(self.task, completed=sim.time, particles=f"{sim.n_active:,}",
                                 contacts=f"{sim.n_contacts:,}")


def _out_of_space(e: BaseException | None) -> bool:
    from tracdem.io.checkpoint import out_of_space

    return out_of_space(e)


def _what_was_kept(out_dir: Path) -> tuple[str, bool]:
    """What a run that stopped for want of space left in ``out_dir``, read back from its files, and whether it
    can be resumed (a checkpoint is there)."""
    from tracdem.io.results import open_results

    kept = []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with open_results(out_dir) as res:
                n, times = len(res), res.times
        kept.append(f"results.h5 with {n} complete frame{'s' if n != 1 else ''}"
                    + (f" (the last at t = {times[-1]:.6g} s)" if n else ""))
    except Exception:  # noqa: BLE001 - a report of what is there; the folder may be in any state
        kept.append("results.h5, which could not be read back (check it with tracdem info)")
    resumable = False
    try:
        import h5py

        with h5py.File(out_dir / "checkpoint.h5", "r") as f:
            step, dt = int(f.attrs["step"]), float(f.attrs["dt"])
        kept.append(f"checkpoint.h5, the last complete checkpoint (t = {step * dt:.6g} s, step {step})")
        resumable = True
    except FileNotFoundError:
        kept.append("no checkpoint")
    except Exception:  # noqa: BLE001
        kept.append("checkpoint.h5, which could not be read back")
    return "; ".join(kept), resumable


def _fail_space(e: BaseException, out_dir: Path, stopped: float | None) -> typer.Exit:
    """``error: DIR: no space left ...``: where the run stopped, what it kept and how to go on."""
    message = getattr(e, "message", None)
    if not (isinstance(message, str) and getattr(e, "field", None)):  # a raw OSError: say it from the files
        kept, resumable = _what_was_kept(out_dir)
        at = "" if stopped is None else f" at t = {stopped:.6g} s"
        message = (f"no space left on the device (or in the quota) to write the run's outputs; the run "
                   f"stopped{at}. Kept: {kept}. Free some space, then "
                   + (f"continue with: tracdem resume {out_dir}" if resumable else "run it again"))
    return _fail(str(out_dir), message)


def _fail_folder(e: Exception, out_dir: Path) -> typer.Exit:
    """``error: DIR: ...`` for a results folder that is busy or holds an earlier run."""
    from tracdem.io.results import ResultsFolderBusy, ResultsFolderNotEmpty, describe_holder

    if isinstance(e, ResultsFolderBusy):
        return _fail(str(out_dir), f"another tracdem run ({describe_holder(e.holder)}) is writing to this results "
                                   f"folder; nothing was changed. Wait for it to finish, or use another --out")
    if isinstance(e, ResultsFolderNotEmpty):
        return _fail(str(out_dir), f"holds the results of an earlier run ({', '.join(e.found)}); nothing was "
                                   f"changed. Use --overwrite to replace them, 'tracdem resume {out_dir}' to "
                                   f"continue that run, or another --out")
    return _fail(str(out_dir), str(e))


def _fail_damaged(e: Exception, what: Path) -> typer.Exit:
    """``error: FILE: damaged file: ...`` (``DamagedResultsError``) or ``error: DIR: no readable results file``."""
    from tracdem.io.results import DamagedResultsError

    if isinstance(e, DamagedResultsError):
        return _fail(str(e.path), f"damaged file: {e.reason}")
    if isinstance(e, FileNotFoundError):
        return _fail(str(what), f"no readable results file ({e})")
    return _fail(str(what), str(e))


def _probe(results: Path, *, full: bool = False) -> None:
    """Check the results file in a child process (a crash or hang of HDF5 on corrupt bytes cannot take this
    process with it); exit 2 naming the file when it is missing or damaged."""
    from tracdem.io.results import probe_results

    try:
        probe_results(results, full=full)
    except OSError as e:  # FileNotFoundError, DamagedResultsError
        raise _fail_damaged(e, results) from None


def _simulate(sim: Any, until: float, out_dir: Path, scenario: Any, *, vtk: bool, resume: bool) -> None:
    """Run ``sim`` to ``until`` with a progress bar; map blow-ups and Ctrl-C to exit codes 1 and 130."""
    console = _out()
    run = scenario.run
    t0 = time.perf_counter()
    bar = _ProgressBar(console, out_dir.name or str(out_dir))
    try:
        with bar:
            sim.run(until, out_dir=out_dir, output_interval=run.output_interval,
                    checkpoint_interval=run.checkpoint_every, vtk=vtk, scenario_text=scenario.text,
                    progress=bar, resume=resume)
            bar.finish(sim)
    except SimulationBlowUp as e:
        _err().print(Text(f"error: {e}", style="bold red"), soft_wrap=True)
        raise typer.Exit(1) from None
    except Exception as e:
        from tracdem.io.results import DamagedResultsError, ResultsFolderError

        if isinstance(e, ResultsFolderError):
            raise _fail_folder(e, out_dir) from None
        if _out_of_space(e):
            raise _fail_space(e, out_dir, getattr(sim, "time", None)) from None
        if isinstance(e, DamagedResultsError):
            raise _fail(str(e.path), f"damaged file: {e.reason}; nothing more was written") from None
        raise
    except KeyboardInterrupt:
        t = getattr(bar.last, "time", None)
        at = "" if t is None else f" at t = {t:.6g} s"
        _err().print(Text(f"interrupted{at}; the files in {out_dir} are closed and readable. "
                          f"Continue with: tracdem resume {out_dir}", style="yellow"), soft_wrap=True)
        raise typer.Exit(130) from None
    wall = time.perf_counter() - t0
    console.print(f"done: t = {until:g} s in {wall:.1f} s wall time; results in {out_dir}")


@app.command()
def run(
    scenario: Annotated[Path, typer.Argument(metavar="SCENARIO", help="scenario file (TOML)", show_default=False)],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="results folder (default: out/<scenario stem>)",
                                             show_default=False)] = None,
    device: Annotated[str | None, typer.Option(help="Warp device: cpu, cuda or cuda:N (default: the scenario's)",
                                               show_default=False)] = None,
    until: Annotated[float | None, typer.Option(help="stop at this simulated time, s (default: end_time)",
                                                show_default=False)] = None,
    force_dt: Annotated[bool, typer.Option("--force-dt",
                                           help="run with dt even above the stability limit")] = False,
    no_vtk: Annotated[bool, typer.Option("--no-vtk", help="do not write VTK/PVD files")] = False,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="replace the outputs of an earlier run in the "
                                            "results folder (results.h5, checkpoint.h5, scenario.toml, vtk/, "
                                            "*.pvd, networks/, stats.csv, report.html)")] = False,
    threads: Annotated[str | None, typer.Option(help=_THREADS_HELP, show_default=False)] = None,
) -> None:
    """Run a scenario: results.h5, VTK files and checkpoints in the results folder.

    A folder that holds an earlier run is refused unless --overwrite (or continue it with tracdem resume); a
    folder another run is writing to is refused.
    """
    from tracdem.io.results import ResultsFolderError, check_results_folder, prepare_results_folder
    from tracdem.io.scenario import load_scenario

    try:
        sc = load_scenario(scenario)
    except ScenarioError as e:
        raise _fail_scenario(e) from None
    until = _check_until(until)
    device = _check_device(device) or _check_device(sc.run.device, "simulation.device")
    out_dir = out if out is not None else Path("out") / scenario.stem
    try:  # refuse at once, before the simulation is set up (this creates nothing)
        check_results_folder(out_dir, overwrite=overwrite, resume=False)
    except ResultsFolderError as e:
        raise _fail_folder(e, out_dir) from None

    _quiet_warp()
    from tracdem.simulation import Simulation

    try:
        sim = Simulation(sc.scene, dt=sc.run.dt, device=device, force_dt=force_dt or sc.run.force_dt,
                         skin=sc.run.skin, seed=sc.run.seed, output_interval=sc.run.output_interval,
                         sort_every=sc.run.sort_every, threads=_check_threads(threads) or sc.run.threads)
    except ScenarioError as e:
        raise _fail_scenario(e) from None
    try:  # the lock is held from here to the end of the run; --overwrite clears only once it is held
        lock = prepare_results_folder(out_dir, overwrite=overwrite, resume=False)
    except ResultsFolderError as e:
        raise _fail_folder(e, out_dir) from None
    with lock:
        try:
            (out_dir / "scenario.toml").write_text(sc.text, encoding="utf-8")
            _copy_inputs(sc, out_dir)
        except OSError as e:
            if _out_of_space(e):
                raise _fail(str(out_dir), "no space left on the device (or in the quota) to write scenario.toml; "
                                          "nothing was run") from None
            raise _fail(str(out_dir / "scenario.toml"), f"cannot write it: {e.strerror or e}") from None
        end = sc.run.end_time if until is None else until
        limit = getattr(sim, "dt_limit", None)
        for k, w in enumerate(sc.scene.walls):  # what the loader did to each mesh (merged, dropped, flipped)
            if hasattr(w, "mesh"):
                _out().print(_plain(f"walls[{k}] {w.name}: {w.mesh.summary()}"))
        _out().print(_plain(f"{sc.title or scenario.name}: {sc.scene.capacity:,} particles (max), "
                            f"{len(sc.scene.walls)} walls, "
                            f"dt = {sim.dt:.4g} s{' (auto)' if sc.run.dt == 'auto' else ''}"
                            f"{'' if limit is None else f', stability limit {limit:.4g} s'}, device {device}, "
                            f"until t = {end:g} s -> {out_dir}"))
        _simulate(sim, end, out_dir, sc, vtk=sc.run.vtk and not no_vtk, resume=False)


def _copy_inputs(sc: Any, out_dir: Path) -> None:
    """Copy the files a scenario names by relative paths (mesh walls, shape files) into the results folder at the
    same relative paths, so that ``tracdem resume`` finds them next to the folder's scenario.toml. Absolute paths
    need nothing; a path that climbs out of the scenario's folder (``..``) is left, and a resume names it if it
    has gone."""
    import shutil

    if sc.path is None or sc.data is None:
        return
    base = sc.path.parent
    names = [w.file for w in sc.data.walls if getattr(w, "file", None)]
    names += [sh.path for sh in (sc.data.shapes or []) if getattr(sh, "path", None)]
    for name in names:
        rel = Path(name)
        if rel.is_absolute() or ".." in rel.parts:
            continue
        src, dst = base / rel, out_dir / rel
        if src.is_file() and src.resolve() != dst.resolve():
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)


@app.command()
def resume(
    out_dir: Annotated[Path, typer.Argument(metavar="DIR", help="results folder of an earlier run",
                                            show_default=False)],
    until: Annotated[float | None, typer.Option(help="stop at this simulated time, s (default: end_time)",
                                                show_default=False)] = None,
    device: Annotated[str | None, typer.Option(help="Warp device: cpu, cuda or cuda:N (default: the scenario's)",
                                               show_default=False)] = None,
    threads: Annotated[str | None, typer.Option(help=_THREADS_HELP, show_default=False)] = None,
) -> None:
    """Continue a run from the last checkpoint in DIR, with the settings of DIR/scenario.toml."""
    from tracdem.io.results import DamagedResultsError, ResultsFolderError, prepare_results_folder
    from tracdem.io.scenario import load_scenario

    _quiet_warp()
    from tracdem.simulation import CHECKPOINT_NAME, Simulation

    try:
        sc = load_scenario(out_dir / "scenario.toml")
    except ScenarioError as e:
        raise _fail_scenario(e) from None
    until = _check_until(until)
    device = _check_device(device) or _check_device(sc.run.device, "simulation.device")
    try:  # held to the end: a run still writing to DIR is not resumed under it
        lock = prepare_results_folder(out_dir, resume=True)
    except ResultsFolderError as e:
        raise _fail_folder(e, out_dir) from None
    with lock:
        if not (out_dir / CHECKPOINT_NAME).is_file():
            raise _fail(str(out_dir), f"no {CHECKPOINT_NAME} to resume from")
        try:
            sim = Simulation.from_checkpoint(out_dir, device=device, threads=_check_threads(threads))
        except ScenarioError as e:
            raise _fail_scenario(e) from None
        except DamagedResultsError as e:
            raise _fail(str(e.path), f"damaged file: {e.reason}") from None
        except OSError as e:
            raise _fail(str(out_dir / CHECKPOINT_NAME), f"unreadable checkpoint ({e})") from None
        end = sc.run.end_time if until is None else until
        if end <= sim.time + 0.5 * sim.dt:
            _out().print(f"nothing to do: the checkpoint is at t = {sim.time:g} s, which is not before "
                         f"t = {end:g} s (pass --until to go further)")
            return
        _out().print(f"resuming {out_dir} at t = {sim.time:g} s (step {sim.step_count}), until t = {end:g} s")
        _simulate(sim, end, out_dir, sc, vtk=sc.run.vtk, resume=True)


def _json_list(value: Any) -> list:
    if value is None:
        return []
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except ValueError:
            return [value]
    return list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value]


def _chunked_max(ds: Any, fn, rows: int = 1 << 20) -> float | None:
    """Largest value of ``fn(chunk)`` over a (possibly large) HDF5 dataset, read in chunks of rows."""
    best = None
    for a in range(0, ds.shape[0], rows):
        v = fn(ds[a:a + rows])
        if v.size:
            m = float(np.max(v))
            best = m if best is None else max(best, m)
    return best


@app.command()
def info(
    out_dir: Annotated[Path, typer.Argument(metavar="DIR", help="results folder (or its results.h5)",
                                            show_default=False)],
    quick: Annotated[bool, typer.Option("--quick", help="check only the last frame's checksums, not every "
                                        "frame's")] = False,
) -> None:
    """Summarise a results folder: frames, particles, contacts, forces, tractions, energy.

    Every frame is read back through its checksums first (in a separate process); a damaged file exits 2.
    """
    from tracdem.io.results import open_results

    _probe(out_dir, full=not quick)
    try:
        res = open_results(out_dir)
    except OSError as e:
        raise _fail_damaged(e, out_dir) from None
    try:
        table = _info_table(res, out_dir, quick)
    except OSError as e:  # everything it reads is in the results file
        from tracdem.io.results import DamagedResultsError, _damage_reason

        if not isinstance(e, DamagedResultsError):
            e = DamagedResultsError(res.path, _damage_reason(e))
        raise _fail_damaged(e, out_dir) from None
    finally:
        res.close()
    _out().print(table)


def _info_table(res: Any, out_dir: Path, quick: bool) -> Table:
    with res:
        attrs = res.attrs
        n = len(res)
        table = _PlainTable(title=_printable(out_dir), show_header=True, header_style="bold")
        table.add_column("quantity")
        table.add_column("value")
        title = ""
        if res.scenario_toml:
            try:
                title = str(tomllib.loads(res.scenario_toml).get("title", ""))
            except tomllib.TOMLDecodeError:
                title = ""
        if title:
            table.add_row("scenario", title)
        table.add_row("frames", f"{n}")
        if attrs.get("dt") is not None:
            table.add_row("time step dt", f"{float(attrs['dt']):.4g} s")
        if attrs.get("device") is not None:
            table.add_row("device", str(attrs["device"]))
        materials = _json_list(attrs.get("materials"))
        walls = _json_list(attrs.get("walls"))
        table.add_row("materials", ", ".join(map(str, materials)) or "-")
        table.add_row("walls", f"{len(walls)}: " + ", ".join(map(str, walls)) if walls else "none")
        static = res.static
        if "shape_vertex_start" in static:
            start = np.asarray(static["shape_vertex_start"])
            vol = np.asarray(static["shape_volume"])
            shape = np.asarray(static["particle_shape"])
            used = np.bincount(shape[shape >= 0], minlength=vol.size)  # -1: a sphere of a mixed scene
            table.add_row("shapes", "; ".join(
                [f"#{k}: {int(start[k + 1] - start[k])} vertices, V = {vol[k]:.4g} m^3, {int(used[k])} particles"
                 for k in range(vol.size)] + ([f"spheres: {int(np.count_nonzero(shape < 0))} particles"]
                                              if np.any(shape < 0) else [])))
        else:
            table.add_row("shapes", "spheres")
        if n:
            times, npart, ncont = res.times, res.n_particles, res.n_contacts
            table.add_row("time range", f"{times[0]:.6g} .. {times[-1]:.6g} s (steps {res.steps[0]} .. "
                                        f"{res.steps[-1]})")
            table.add_row("particles",
                          f"{int(npart[0]):,} first, {int(npart[-1]):,} last, {int(npart.max()):,} max")
            table.add_row("contacts per frame", f"min {int(ncont.min()):,}, mean {float(ncont.mean()):,.1f}, "
                                                f"max {int(ncont.max()):,}")
            last = res.contacts(n - 1)
            from tracdem.core.frame import CONTACT_KINDS

            kinds = np.bincount(np.asarray(last.kind, np.int64), minlength=len(CONTACT_KINDS))
            table.add_row("contact kinds (last frame)", ", ".join(
                f"{CONTACT_KINDS.get(k, str(k))} {int(c)}" for k, c in enumerate(kinds) if c) or "none")
            n_last = int(npart[-1])
            if n_last > 0:
                pp = int(np.count_nonzero(last.j >= 0))
                pw = len(last) - pp
                table.add_row("mean coordination number (last frame)",
                              f"{2.0 * pp / n_last:.3f} particle-particle (2 N_pp / N), "
                              f"{(2.0 * pp + pw) / n_last:.3f} with walls")
            h5 = res.h5
            fmax = _chunked_max(h5["contacts/force"], lambda f: np.linalg.norm(f, axis=1))
            table.add_row("max contact force |F| (all frames)", "-" if fmax is None else f"{fmax:.6g} N")
            area, trac = h5["contacts/area"], h5["contacts/traction_magnitude"]
            tmax = tmin = None
            for a in range(0, area.shape[0], 1 << 20):
                t = trac[a:a + (1 << 20)][area[a:a + (1 << 20)] > 0.0]
                if t.size:
                    tmin = float(t.min()) if tmin is None else min(tmin, float(t.min()))
                    tmax = float(t.max()) if tmax is None else max(tmax, float(t.max()))
            table.add_row("traction |F|/A range (all frames)",
                          "-" if tmax is None else f"{tmin:.6g} .. {tmax:.6g} Pa")
            table.add_row("kinetic energy (last frame)", f"{float(res.kinetic_energy[-1]):.6g} J")
            extra = h5["frames/extra"] if "frames/extra" in h5 else {}
            for k, label in enumerate(walls):
                if f"wall{k}_force_x" not in extra:
                    break
                f_w = [float(extra[f"wall{k}_force_{a}"][n - 1]) for a in "xyz"]
                t_w = [float(extra[f"wall{k}_torque_{a}"][n - 1]) for a in "xyz"]
                fy = np.asarray(extra[f"wall{k}_force_y"][:n])
                table.add_row(f"wall {label}: force, torque (last frame)",
                              f"F = [{', '.join(f'{x:.4g}' for x in f_w)}] N, T = [{', '.join(f'{x:.4g}' for x in t_w)}] "
                              f"N m (series: /frames/extra/wall{k}_*; F_y {float(fy.min()):.4g} .. "
                              f"{float(fy.max()):.4g} N)")
        version = attrs.get("tracdem_version")
        if version is not None:
            table.add_row("tracdem version", str(version))
        table.add_row("integrity", "last frame read back (--quick)" if quick else
                      "every frame read back" + (", checksums verified" if res.h5["particles/id"].fletcher32
                                                 else " (a file without checksums)"))
        if res.writer is not None:
            from tracdem.io.results import describe_holder

            table.add_row("writer", f"still being written ({describe_holder(res.writer)})")
    return table


class _PlainTable(Table):
    """A table whose cells are printed as they are: no markup read, control characters dropped (material and
    wall names and the title come from the scenario file)."""

    def add_row(self, *cells: Any, **kwargs: Any) -> None:  # type: ignore[override]
        super().add_row(*(_plain(c) if isinstance(c, str) else c for c in cells), **kwargs)


def _threshold(value: str | None):
    if value is None:
        return None
    try:
        return float(value)
    except ValueError:
        return value


def _check_threshold(value: str | None):
    """``--threshold`` as ``write_networks`` takes it; a value it cannot read exits 2 naming the option."""
    from tracdem.analysis.quantities import threshold_value

    th = _threshold(value)
    try:
        cut = threshold_value(np.array([1.0, 2.0]), th)
    except ValueError:
        cut = math.nan
    if cut is not None and not math.isfinite(cut):
        raise _fail("--threshold", f"must be mean, median, pNN (the NN-th percentile, 0 to 100), Fmean (F times "
                                   f"the mean, e.g. 2mean) or a number in the quantity's unit, got {value!r}")
    return th


def _check_plane(value: str) -> str:
    from tracdem.plot.networks import plane_basis

    try:
        plane_basis(value)
    except ValueError:
        raise _fail("--plane", f"must be two different axes of x, y, z, such as xy, xz or zy, got {value!r}") \
            from None
    return value


def _check_frame_time(results: Path, time_s: float | None) -> None:
    """``--frame T`` must fall within the run (the frame nearest T is drawn; no silent clamping to the last)."""
    if time_s is None:
        return
    from tracdem.io.results import open_results

    try:
        with open_results(results) as res:
            res.index_at(time_s)
    except OSError as e:
        raise _fail_damaged(e, results) from None
    except (ValueError, IndexError) as e:
        raise _fail("--frame", f"{e}; --frame takes a time in s (the frame nearest it is drawn)") from None


@app.command()
def networks(
    results: Annotated[Path, typer.Argument(metavar="RESULTS", help="results folder", show_default=False)],
    frame: Annotated[Optional[float], typer.Option("--frame", help="time (s) of the frame (the nearest one is "
                                                                   "drawn); default the last")] = None,
    all_frames: Annotated[bool, typer.Option("--all", help="every frame")] = False,
    quantity: Annotated[str, typer.Option(help="force, area, traction or all")] = "all",
    plane: Annotated[str, typer.Option(help="projection plane: xy, xz, yz (or zy, ...)")] = "xy",
    threshold: Annotated[Optional[str], typer.Option(help="mean, median, p90, 2mean or a number")] = None,
    svg: Annotated[bool, typer.Option("--svg", help="also write every figure as SVG")] = False,
    out: Annotated[Optional[Path], typer.Option("--out", help="output folder (default RESULTS/networks)")] = None,
) -> None:
    """Force, contact area and traction chain networks as figures (PNG, SVG with --svg), CSV edge lists and
    GraphML."""
    from tracdem.analysis.commands import write_networks

    if quantity not in ("force", "area", "traction", "all"):
        raise _fail("--quantity", f"must be force, area, traction or all, got {quantity!r}")
    plane = _check_plane(plane)
    th = _check_threshold(threshold)
    _probe(results)
    if not all_frames:
        _check_frame_time(results, frame)
    try:
        paths = write_networks(results, frame="all" if all_frames else frame, quantity=quantity, plane=plane,
                               threshold=th, out_dir=out, formats=("png", "svg") if svg else ("png",))
    except OSError as e:
        raise _fail_damaged(e, results) from None
    for p in paths:
        _out().print(str(p))


@app.command()
def stats(
    results: Annotated[Path, typer.Argument(metavar="RESULTS", help="results folder", show_default=False)],
    out: Annotated[Optional[Path], typer.Option("--out", help="CSV file (default RESULTS/stats.csv)")] = None,
) -> None:
    """Statistics per frame (coordination, force/traction distributions, Spearman, Jaccard, fabric, stress)."""
    from tracdem.analysis.commands import write_stats
    from tracdem.analysis.stats import format_table

    _probe(results)
    try:
        rows = write_stats(results, out)
    except OSError as e:
        raise _fail_damaged(e, results) from None
    _out().print(format_table(rows))
    _out().print(f"written: {out if out is not None else Path(results) / 'stats.csv'}")


@app.command()
def report(
    results: Annotated[Path, typer.Argument(metavar="RESULTS", help="results folder", show_default=False)],
    out: Annotated[Optional[Path], typer.Option("--out", help="HTML file (default RESULTS/report.html)")] = None,
) -> None:
    """One self-contained HTML page with the networks, the statistics and the scenario."""
    from tracdem.analysis.commands import write_report

    _probe(results)
    try:
        path = write_report(results, out)
    except OSError as e:
        raise _fail_damaged(e, results) from None
    _out().print(f"written: {path}")


@app.command()
def reproduce(
    name: Annotated[Optional[str], typer.Argument(metavar="NAME|all", help="case to reproduce (see --list), "
                                                  "a comma-separated list, or all", show_default=False)] = None,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="results folder (default: out/reproduce, "
                                                "out/reproduce-quick with --quick)", show_default=False)] = None,
    quick: Annotated[bool, typer.Option("--quick", help="reduced versions: minutes on one CPU core")] = False,
    list_: Annotated[bool, typer.Option("--list", help="list the cases and exit")] = False,
    docs: Annotated[Optional[Path], typer.Option("--docs", help="reproduction page to update (default with all: "
                                                 "docs/reproduction.md; 'none': no page)", show_default=False)] = None,
) -> None:
    """Reproduce the paper: run a case's scenarios, draw its figures, check its claims (exit 1 if one fails)."""
    from tracdem.reproduce.command import reproduce_command

    _quiet_warp()
    raise typer.Exit(reproduce_command(name, out=out, quick=quick, list_cases_=list_, docs=docs, console=_out()))


from tracdem.sweep.cli import sweep_command  # noqa: E402  (dask is imported only when a sweep runs)

app.command(name="sweep")(sweep_command)


def _version(value: bool) -> None:
    if value:
        from tracdem import __version__

        typer.echo(f"tracdem {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="print the version and exit")] = False,
) -> None:
    """Discrete element simulations of spheres and convex polyhedra with contact areas and tractions (NVIDIA Warp)."""


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    """A warning as one line on stderr, ``warning: Category: message`` in yellow (not Python's ``file:line:
    Category: message`` and the source line: the file and line are tracdem's, of no use to the user)."""
    name = getattr(category, "__name__", "Warning")
    _err().print(Text(f"warning: {name}: {_printable(message)}", style="yellow"), soft_wrap=True)


def main() -> None:
    """Entry point of the ``tracdem`` script."""
    warnings.showwarning = _show_warning
    app()


if __name__ == "__main__":
    main()
