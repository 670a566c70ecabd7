"""One variant of a sweep, run in its own folder: the task a Dask worker executes.

A variant's folder holds its ``scenario.toml`` (written by the sweep before it is submitted), the run's own
files (``results.h5``, ``checkpoint.h5``, the VTK series) and ``status.json``::

    {"name": ..., "status": "pending" | "running" | "done" | "failed", "error": null or "field: message",
     "traceback": the failure's traceback or null, "wall_time": s (every attempt's together), "device": ...,
     "attempts": [{"started": ISO time, "updated": ISO time (the last sign of life), "finished": ISO time
                   or null, "host": ..., "pid": ..., "worker": Dask address or null, "task": Dask key or null,
                   "resumed_from_time": s or null, "resumed_from_step": n or null, "wall_time": s,
                   "outcome": "done" | "failed" | "lost" | null, "note": ...}, ...],
     "progress": {"time": s, "end_time": s, "step": n, "updated": ISO time},
     "metrics": {"final_time": s, "kinetic_energy": J, "coordination": -, ...}}

``status.json`` is replaced atomically (a temporary file, fsync, ``os.replace``), so a reader sees either the
old or the new status, never half of one. ``run_variant`` resumes from ``checkpoint.h5`` when there is one
(a run interrupted by a lost worker or a killed sweep) and starts afresh otherwise; errors of the run itself
(an invalid scenario value, a blow-up, anything raised) are caught and recorded as ``failed``: they are not
worth retrying, since the run would fail the same way. Only the loss of the worker escapes, and the sweep
submits the task again.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import socket
import threading
import time
import traceback
from pathlib import Path
from typing import Any

__all__ = ["METRICS", "STATUS_NAME", "read_status", "run_variant", "variant_metrics", "write_status"]

STATUS_NAME = "status.json"
STATES = ("pending", "running", "done", "failed")

#: the summary metrics of a finished variant (from its last frame): unit and description
METRICS: dict[str, tuple[str, str]] = {
    "final_time": ("s", "simulated time of the last frame"),
    "steps": ("-", "solver step of the last frame"),
    "frames": ("-", "number of output frames"),
    "n_particles": ("-", "active particles in the last frame"),
    "n_contacts": ("-", "contacts in the last frame (walls included)"),
    "kinetic_energy": ("J", "kinetic energy of the last frame"),
    "coordination": ("-", "mean coordination number 2 N_pp / N of the last frame"),
    "coordination_walls": ("-", "mean coordination number with wall contacts, (2 N_pp + N_pw) / N"),
    "mean_force": ("N", "mean particle-particle contact force |F| of the last frame"),
    "mean_traction": ("Pa", "mean particle-particle traction |F| / A of the last frame"),
    "spearman_force_traction": ("-", "Spearman rank correlation of |F| and |F| / A over the particle-particle "
                                     "contacts of the last frame"),
}

_PROGRESS_EVERY = 0.5  # s of wall time between progress updates in status.json
HEARTBEAT_EVERY = 5.0  # s of wall time between signs of life of a running attempt
STALE_AFTER = 60.0  # s without a sign of life after which a run on another host counts as lost


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


def _elapsed(start: str, end: str | None) -> float:
    try:
        a = _dt.datetime.fromisoformat(start)
        b = _dt.datetime.fromisoformat(end) if end else a
        return max(0.0, (b - a).total_seconds())
    except (TypeError, ValueError):
        return 0.0


def read_status(folder: str | os.PathLike) -> dict[str, Any] | None:
    """The variant's ``status.json``, or None where there is none (or it cannot be read)."""
    path = Path(folder) / STATUS_NAME
    try:
        with open(path, encoding="utf-8") as f:
            status = json.load(f)
    except (OSError, ValueError):
        return None
    return status if isinstance(status, dict) else None


_WRITE_LOCK = threading.Lock()


def write_status(folder: str | os.PathLike, status: dict[str, Any]) -> None:
    """Replace the variant's ``status.json`` atomically."""
    folder = Path(folder)
    path = folder / STATUS_NAME
    with _WRITE_LOCK:
        text = json.dumps(status, indent=1, default=_jsonable) + "\n"
        tmp = folder / f".{STATUS_NAME}.{socket.gethostname()}.{os.getpid()}.{threading.get_ident()}.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)


def _jsonable(v: Any) -> Any:
    if hasattr(v, "item"):
        return v.item()
    return str(v)


def _finite(x: Any) -> float | None:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def variant_metrics(folder: str | os.PathLike) -> dict[str, Any]:
    """The ``METRICS`` of a results folder, from its last frame (None where undefined, e.g. no contacts).
    The statistics of ``tracdem.analysis.stats`` are included when that module is available."""
    from tracdem.io.results import open_results

    out: dict[str, Any] = {name: None for name in METRICS}
    with open_results(folder) as res:
        n = len(res)
        out["frames"] = n
        if not n:
            return out
        frame = res.frame(n - 1)
        out.update(final_time=float(frame.time), steps=int(frame.step), n_particles=int(len(frame.particles)),
                   n_contacts=int(len(frame.contacts)), kinetic_energy=_finite(frame.kinetic_energy))
        try:
            from tracdem.analysis.stats import frame_statistics
        except ImportError:
            return out
        try:
            row = frame_statistics(frame, chains=False)
        except Exception as e:  # noqa: BLE001 - the run is done; a statistic it cannot compute is left out
            out["metrics_error"] = f"{type(e).__name__}: {e}"
            return out
        for name in ("coordination", "coordination_walls", "mean_force", "mean_traction",
                     "spearman_force_traction"):
            out[name] = _finite(row.get(name))
    return out


def _resolve_device(device: str) -> str:
    """``cuda`` on a numbered worker of a local cluster with several GPUs: one GPU per worker, round robin."""
    if device != "cuda":
        return device
    try:
        from distributed import get_worker

        name = get_worker().name
    except (ImportError, ValueError):
        return device
    import warp as wp

    count = wp.get_cuda_device_count()
    if isinstance(name, int) and count > 1:
        return f"cuda:{name % count}"
    return device


def _worker_task() -> tuple[str | None, str | None]:
    """The Dask worker's address and the task's key (None, None outside a worker)."""
    try:
        from distributed import get_worker

        w = get_worker()
    except (ImportError, ValueError):
        return None, None
    try:
        key = w.get_current_task()
    except Exception:  # noqa: BLE001 - informative only
        key = None
    return str(w.address), None if key is None else str(key)


def _error_text(e: BaseException) -> str:
    from tracdem.core.errors import ScenarioError, SimulationBlowUp

    if isinstance(e, ScenarioError):
        problems = getattr(e, "problems", None)
        if problems and len(problems) > 1:
            return "; ".join(f"{f}: {m}" for f, m in problems)
        return str(e)
    if isinstance(e, SimulationBlowUp):
        return f"blow-up: {e}"
    return f"{type(e).__name__}: {e}"


def _age(stamp: str | None) -> float:
    """Seconds since the ISO time ``stamp`` (inf if there is none)."""
    if not stamp:
        return math.inf
    try:
        return (_dt.datetime.now(_dt.timezone.utc) - _dt.datetime.fromisoformat(stamp)).total_seconds()
    except (TypeError, ValueError):
        return math.inf


def _pid_alive(pid: Any) -> bool:
    try:
        os.kill(int(pid), 0)
    except (ProcessLookupError, ValueError, TypeError):
        return False
    except PermissionError:
        return True
    return True


def _alive(attempt: dict[str, Any]) -> bool:
    """Whether the run of an unfinished ``attempt`` may still be going on: on this host, its process exists
    and has shown a sign of life lately; elsewhere, it has shown one within ``STALE_AFTER``."""
    fresh = _age(attempt.get("updated") or attempt.get("started")) < STALE_AFTER
    if attempt.get("host") == socket.gethostname() and attempt.get("pid") != os.getpid():
        return _pid_alive(attempt.get("pid")) and fresh
    return fresh


def _open_attempt(status: dict[str, Any] | None) -> dict[str, Any] | None:
    if not status or status.get("status") != "running":
        return None
    attempts = status.get("attempts") or []
    last = attempts[-1] if attempts else None
    return last if last is not None and last.get("finished") is None and last.get("outcome") is None else None


def run_variant(folder: str, device: str | None = None, threads: int | None = None) -> dict[str, Any]:
    """Run (or resume) the variant in ``folder`` to its scenario's end time and return its final status.

    ``folder`` holds ``scenario.toml``; ``device`` overrides ``simulation.device``; ``threads``: the run's
    CPU threads (default: the scenario's, else ``tracdem.engine.threads``' default). Resumes from
    ``checkpoint.h5`` when there is one. Never raises for a failure of the run itself (the status says
    ``failed`` and gives the error); only a lost process stops it. A variant already done is not run again;
    one that another process may still be running (a task the scheduler gave up on, whose thread goes on) is
    waited for until it finishes or stops showing signs of life.
    """
    folder_path = Path(folder)
    status = read_status(folder_path)
    waited = False
    while True:
        if status is not None and (status.get("status") == "done"
                                   or (waited and status.get("status") == "failed")):
            return status
        holder = _open_attempt(status)
        if holder is None or not _alive(holder):
            break
        time.sleep(min(2.0, HEARTBEAT_EVERY))
        waited = True
        status = read_status(folder_path)
    status = status or {"name": folder_path.name}
    attempts = status.setdefault("attempts", [])
    # an attempt left open was cut off (lost worker, killed sweep): close it with its last sign of life
    for a in attempts:
        if a.get("finished") is None and a.get("outcome") is None:
            a["outcome"] = "lost"
            a["wall_time"] = _elapsed(a.get("started"), a.get("updated") or a.get("started"))
    worker, task = _worker_task()
    attempt: dict[str, Any] = {"started": _now(), "updated": _now(), "finished": None,
                               "host": socket.gethostname(), "pid": os.getpid(), "worker": worker, "task": task,
                               "resumed_from_time": None, "resumed_from_step": None, "wall_time": None,
                               "outcome": None}
    attempts.append(attempt)
    # every key the run sets exists before the heartbeat thread starts writing (no dict changes size under it)
    status.update(status="running", error=None, traceback=None, device=status.get("device"),
                  progress=status.get("progress"), metrics=None, wall_time=status.get("wall_time"))
    attempt["note"] = None
    write_status(folder_path, status)
    t0 = time.perf_counter()
    stop = threading.Event()

    def heartbeat() -> None:
        while not stop.wait(HEARTBEAT_EVERY):
            attempt["updated"] = _now()
            try:
                write_status(folder_path, status)
            except Exception:  # noqa: BLE001 - a missed sign of life is harmless; the next one follows
                pass

    beat = threading.Thread(target=heartbeat, name=f"tracdem-sweep-heartbeat-{folder_path.name}", daemon=True)
    beat.start()
    try:
        _run(folder_path, device, status, attempt, threads)
        status["status"] = "done"
        attempt["outcome"] = "done"
    except Exception as e:  # noqa: BLE001 - every failure of the run is recorded, not raised
        status["status"] = "failed"
        status["error"] = _error_text(e)
        status["traceback"] = traceback.format_exc(limit=20)
        attempt["outcome"] = "failed"
    finally:
        stop.set()
        beat.join()
    attempt["finished"] = _now()
    attempt["updated"] = attempt["finished"]
    attempt["wall_time"] = time.perf_counter() - t0
    status["wall_time"] = float(sum(a.get("wall_time") or 0.0 for a in attempts))
    write_status(folder_path, status)
    return status


def _run(folder: Path, device: str | None, status: dict[str, Any], attempt: dict[str, Any],
         threads: int | None = None) -> None:
    import warp as wp

    wp.config.log_level = getattr(wp, "LOG_ERROR", 40)
    from tracdem.core.errors import ScenarioError
    from tracdem.io.scenario import load_scenario
    from tracdem.simulation import CHECKPOINT_NAME, Simulation

    sc = load_scenario(folder / "scenario.toml")
    run = sc.run
    dev = _resolve_device(device or run.device)
    if dev.startswith("cuda") and not wp.is_cuda_available():
        field = "--device" if device else "simulation.device"
        raise ScenarioError(field, f"{dev} is not available on {socket.gethostname()} (CUDA not found)")
    status["device"] = dev
    sim = None
    resume = False
    if (folder / CHECKPOINT_NAME).is_file():
        try:
            sim = Simulation.from_checkpoint(folder, device=dev, threads=threads)
            resume = True
            attempt["resumed_from_time"] = float(sim.time)
            attempt["resumed_from_step"] = int(sim.step_count)
        except ScenarioError:
            raise
        except Exception as e:  # noqa: BLE001 - an unreadable checkpoint: start again
            attempt["note"] = f"checkpoint unreadable ({type(e).__name__}: {e}); started from t = 0"
            sim = None
    if sim is None:
        sim = Simulation(sc.scene, dt=run.dt, device=dev, force_dt=run.force_dt, skin=run.skin, seed=run.seed,
                         output_interval=run.output_interval, sort_every=run.sort_every,
                         threads=threads if threads is not None else run.threads)
    status["progress"] = {"time": float(sim.time), "end_time": float(run.end_time), "step": int(sim.step_count),
                          "updated": _now()}
    attempt["updated"] = status["progress"]["updated"]
    write_status(folder, status)
    last = [time.perf_counter()]

    def progress(p: Any) -> None:
        now = time.perf_counter()
        if now - last[0] < _PROGRESS_EVERY:
            return
        last[0] = now
        status["progress"] = {"time": float(p.time), "end_time": float(p.end_time), "step": int(p.step),
                              "updated": _now()}
        attempt["updated"] = status["progress"]["updated"]
        write_status(folder, status)

    sim.run(run.end_time, out_dir=folder, output_interval=run.output_interval,
            checkpoint_interval=run.checkpoint_every, vtk=run.vtk, scenario_text=sc.text, progress=progress,
            resume=resume, overwrite=not resume)  # a variant restarted from t = 0 replaces its earlier outputs
    status["progress"] = {"time": float(sim.time), "end_time": float(run.end_time), "step": int(sim.step_count),
                          "updated": _now()}
    status["metrics"] = variant_metrics(folder)
