"""Running a sweep on Dask: prepare the variant folders, submit the runs, follow them, write the summary.

``run_sweep(sweep, out_dir)`` lays out ``out_dir``::

    out_dir/sweep.toml            the sweep file (a copy)
    out_dir/sweep.csv, sweep.h5   the summary, one row per variant (tracdem.sweep.summary)
    out_dir/<variant>/            one results folder per variant: scenario.toml, status.json, results.h5,
                                  checkpoint.h5, vtk/ (a folder ``tracdem resume`` and ``tracdem info`` take)
    out_dir/.sweep.lock           held while a sweep writes into out_dir

and runs every variant that is not done on a Dask cluster: a ``LocalCluster`` of one single-threaded worker
process per core by default, or the scheduler at ``scheduler`` (an address such as ``tcp://host:8786`` or a
scheduler file), or the ``client`` given (any cluster: dask-jobqueue, Kubernetes, ...). Workers write into
the variant folders themselves, so on a cluster ``out_dir`` must be on a file system they all see.

Faults: a variant that fails (invalid value, blow-up, any error of the run) is marked failed with its error
and the others go on. Running the same sweep again skips the variants that are done (and those that failed,
unless ``retry_failed``), resumes the interrupted ones from their checkpoints and starts the rest. A worker
lost in the middle of a run: the scheduler gives the task to another worker (up to its
``distributed.scheduler.allowed-failures``), and when it gives up (``KilledWorker``) the sweep submits the task
again, up to ``retries`` times; every new attempt resumes from the variant's checkpoint. A variant folder whose
``scenario.toml`` no longer matches the sweep file (the file or its base changed) is refused if it holds a
finished or interrupted run: nothing already written is overwritten.
"""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import time
import tomllib
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from tracdem.sweep.runner import read_status, run_variant, write_status
from tracdem.sweep.spec import Sweep, SweepError, Variant, load_sweep
from tracdem.sweep.summary import write_summary

__all__ = ["SweepProgress", "SweepResult", "VariantProgress", "prepare_sweep", "run_sweep"]

LOCK_NAME = ".sweep.lock"
SUMMARY_EVERY = 2.0  # s of wall time between rewrites of the summary while variants finish (and at the end)


@dataclass
class VariantProgress:
    """A running variant: its name and simulated time (s) out of its end time."""

    name: str
    time: float | None
    end_time: float | None


@dataclass
class SweepProgress:
    """What a progress callback receives: counts over every variant of the sweep, the running ones, and the
    variants that finished since the last call (name -> status dict)."""

    total: int
    done: int
    failed: int
    running: list[VariantProgress]
    pending: int
    skipped: int  # done (or failed) before this call of run_sweep
    finished: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)


@dataclass
class SweepResult:
    """The outcome of ``run_sweep``: the summary rows (``tracdem.sweep.summary``) and the counts."""

    out_dir: Path
    rows: list[dict[str, Any]]
    ran: list[str]  # the variants submitted by this call
    skipped: list[str]  # done or failed before, not run again

    @property
    def done(self) -> list[str]:
        return [r["name"] for r in self.rows if r["status"] == "done"]

    @property
    def failed(self) -> list[str]:
        return [r["name"] for r in self.rows if r["status"] == "failed"]

    @property
    def ok(self) -> bool:
        return all(r["status"] == "done" for r in self.rows)


# ---- the output folder ------------------------------------------------------------------------------------------
def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class _Lock:
    """``out_dir/.sweep.lock``: one sweep at a time writes into a folder. A lock left by a process of this host
    that no longer exists is taken over."""

    def __init__(self, out_dir: Path):
        self.path = out_dir / LOCK_NAME
        self.held = False

    def acquire(self) -> None:
        me = {"host": socket.gethostname(), "pid": os.getpid(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    other = json.loads(self.path.read_text(encoding="utf-8"))
                except (OSError, ValueError):
                    other = {}
                if other.get("host") == me["host"] and isinstance(other.get("pid"), int) \
                        and not _pid_alive(other["pid"]):
                    self.path.unlink(missing_ok=True)  # stale: its sweep was killed
                    continue
                who = (f"pid {other.get('pid')} on {other.get('host')}, started {other.get('started')}"
                       if other else "unknown")
                raise SweepError([("--out", f"another sweep ({who}) is writing to {str(self.path.parent)!r}; if "
                                            f"it is not running any more, delete {str(self.path)!r}")]) from None
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(me, f)
            self.held = True
            return
        raise SweepError([("--out", f"cannot take the lock {str(self.path)!r}")])

    def release(self) -> None:
        if self.held:
            self.path.unlink(missing_ok=True)
            self.held = False


@dataclass
class _Entry:
    variant: Variant
    folder: Path
    state: str  # "todo", "done", "failed"


def _reset(folder: Path, status: dict[str, Any] | None, name: str, keep_history: bool) -> None:
    """Make a variant folder ready for a fresh run: no checkpoint to resume from, status pending."""
    from tracdem.simulation import CHECKPOINT_NAME

    (folder / CHECKPOINT_NAME).unlink(missing_ok=True)
    new = {"name": name, "status": "pending", "error": None, "attempts": []}
    if keep_history and status:
        new["previous_attempts"] = (status.get("previous_attempts") or []) + (status.get("attempts") or [])
        new["previous_error"] = status.get("error")
    write_status(folder, new)


def prepare_sweep(sweep: Sweep, out_dir: str | os.PathLike, *, retry_failed: bool = False) -> list[_Entry]:
    """Create ``out_dir`` and a folder per variant (its ``scenario.toml`` and a pending ``status.json``), and
    say which variants are to run. Raises ``SweepError`` for a folder whose run belongs to other parameters."""
    from tracdem.simulation import CHECKPOINT_NAME

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    entries: list[_Entry] = []
    conflicts: list[tuple[str, str]] = []
    for v in sweep.variants:
        folder = out_dir / v.name
        data = sweep.scenario_data(v)
        status = read_status(folder)
        scenario = folder / "scenario.toml"
        try:
            existing = tomllib.loads(scenario.read_text(encoding="utf-8")) if scenario.is_file() else None
        except (OSError, ValueError):
            existing = {}
        state = (status or {}).get("status")
        changed = existing is not None and existing != data
        if changed:
            if state in ("done", "running") or (state is None and (folder / CHECKPOINT_NAME).exists()):
                conflicts.append((v.name, f"{str(scenario)!r} holds other parameters than this variant's (the "
                                          f"sweep file or its base changed) and a {state or 'earlier'} run; "
                                          f"nothing is overwritten: use another --out, or delete that folder "
                                          f"to run the variant again"))
                continue
            folder.mkdir(parents=True, exist_ok=True)
            scenario.write_text(sweep.scenario_text(v), encoding="utf-8")
            _reset(folder, status, v.name, keep_history=False)
            entries.append(_Entry(v, folder, "todo"))
            continue
        folder.mkdir(parents=True, exist_ok=True)
        if existing is None:
            scenario.write_text(sweep.scenario_text(v), encoding="utf-8")
        if state == "done":
            entries.append(_Entry(v, folder, "done"))
        elif state == "failed" and not retry_failed:
            entries.append(_Entry(v, folder, "failed"))
        else:
            if state == "failed":  # --retry-failed: from the start, the failure kept as history
                _reset(folder, status, v.name, keep_history=True)
            elif status is None:  # a new variant (or a lost status.json: a checkpoint there is resumed)
                write_status(folder, {"name": v.name, "status": "pending", "error": None, "attempts": []})
            entries.append(_Entry(v, folder, "todo"))
    if conflicts:
        raise SweepError(conflicts, source=str(sweep.path or "<string>"))
    (out_dir / "sweep.toml").write_text(sweep.text, encoding="utf-8")
    return entries


# ---- the cluster ------------------------------------------------------------------------------------------------
def default_workers(device: str | None = None) -> int:
    """One worker per core (per GPU for ``cuda``)."""
    if device is not None and device.startswith("cuda"):
        if device != "cuda":
            return 1
        import warp as wp

        return max(1, wp.get_cuda_device_count())
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def split_cores(n_variants: int, workers: int | None = None, threads: int | None = None,
                cores: int | None = None) -> tuple[int, int]:
    """Workers and threads per worker for a local cluster: workers x threads <= cores. By default as many
    workers as variants (at most one per core), and the cores left over shared out as threads."""
    from tracdem.engine.threads import available_cores

    cores = cores or available_cores()
    if workers is None:
        workers = max(1, min(cores // (threads or 1), max(1, n_variants)))
    if threads is None:
        threads = max(1, cores // workers)
    return int(workers), int(threads)


def connect(*, scheduler: str | None = None, workers: int | None = None, device: str | None = None):
    """A Dask client and the cluster it made (None if it joined an existing one): ``scheduler`` is an address
    or a scheduler file; without one, a LocalCluster of ``workers`` single-threaded worker processes."""
    from distributed import Client, LocalCluster

    if scheduler:
        if Path(scheduler).is_file():
            return Client(scheduler_file=scheduler), None
        return Client(scheduler), None
    cluster = LocalCluster(n_workers=workers or default_workers(device), threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    return Client(cluster), cluster


def _is_killed_worker(exc: BaseException | None) -> bool:
    try:
        from distributed import KilledWorker
    except ImportError:  # pragma: no cover
        return False
    return isinstance(exc, KilledWorker)


# ---- running ----------------------------------------------------------------------------------------------------
def run_sweep(
    sweep: Sweep | str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    *,
    client: Any = None,
    scheduler: str | None = None,
    workers: int | None = None,
    device: str | None = None,
    retries: int = 2,
    retry_failed: bool = False,
    progress: Callable[[SweepProgress], None] | None = None,
    poll_interval: float = 0.5,
    on_cluster: Callable[[Any], None] | None = None,
    threads: int | None = None,
    on_split: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Run every variant of ``sweep`` (a ``Sweep`` or a sweep file) that is not done, into ``out_dir``
    (default ``out/<sweep stem>``), and write the summary.

    ``client``: a ``distributed.Client`` to use (left open); else ``scheduler`` (an address or a scheduler
    file) is joined, else a LocalCluster of ``workers`` processes (default: one per core) is started and closed
    at the end. ``device`` overrides every variant's ``simulation.device``. ``retries``: how many times a run
    whose worker was lost is submitted again after the scheduler gives up on it (``KilledWorker``); also passed
    to Dask for errors outside the run. ``progress`` is called about every ``poll_interval`` s;
    ``on_cluster(client)`` once the cluster is up. Raises ``SweepError`` for an invalid sweep or out_dir;
    a ``KeyboardInterrupt`` stops the local cluster, and the next call resumes. ``threads``: CPU threads of
    each run; on a local cluster workers x threads stay within the cores (``split_cores``), and
    ``on_split(workers, threads)`` is told the split.
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    out_dir = Path(out_dir) if out_dir is not None else Path("out") / sweep.stem
    out_dir.mkdir(parents=True, exist_ok=True)
    lock = _Lock(out_dir)
    lock.acquire()
    own_client = own_cluster = None
    futures: dict[Any, _Entry] = {}
    prepared = completed = False
    try:
        entries = prepare_sweep(sweep, out_dir, retry_failed=retry_failed)
        prepared = True
        todo = [e for e in entries if e.state == "todo"]
        skipped = [e.variant.name for e in entries if e.state != "todo"]
        counts = {state: sum(e.state == state for e in entries) for state in ("done", "failed")}
        if not todo:
            _report(progress, [], counts, {}, skipped, len(entries))
            completed = True
            return SweepResult(out_dir, write_summary(sweep, out_dir), [], skipped)
        known = {e.variant.name: read_status(e.folder) for e in entries}  # read once; then kept up to date
        write_summary(sweep, out_dir, known)
        if client is None and scheduler is None and not (device or "").startswith("cuda"):
            workers, threads = split_cores(len(todo), workers, threads)
            if on_split is not None:
                on_split(workers, threads)
        if client is None:
            own_client, own_cluster = connect(scheduler=scheduler, workers=workers, device=device)
            client = own_client
        if on_cluster is not None:
            on_cluster(client)
        from distributed import as_completed

        token = uuid.uuid4().hex[:8]
        resubmits: dict[str, int] = {}

        def submit(e: _Entry):
            n = resubmits.get(e.variant.name, 0)
            key = f"tracdem-sweep-{e.variant.name}-{token}" + (f"-retry{n}" if n else "")
            fut = client.submit(run_variant, str(e.folder.resolve()), device, threads, key=key, pure=False,
                                retries=retries)
            futures[fut] = e
            return fut

        ac = as_completed([submit(e) for e in todo])
        remaining = len(todo)
        finished: dict[str, dict[str, Any]] = {}
        last_report = last_summary = 0.0
        stale = False
        while remaining:
            batch = ac.next_batch(block=False) if ac.has_ready() else []
            for fut in batch:
                e = futures.pop(fut)
                status = _outcome(fut, e, retries, resubmits)
                if status is None:  # submitted again
                    ac.add(submit(e))
                    continue
                remaining -= 1
                counts[status.get("status", "failed")] = counts.get(status.get("status", "failed"), 0) + 1
                finished[e.variant.name] = known[e.variant.name] = status
                stale = True
            now = time.monotonic()
            if stale and now - last_summary >= SUMMARY_EVERY:
                write_summary(sweep, out_dir, known)
                stale, last_summary = False, now
            if progress is not None and (finished or now - last_report >= poll_interval):
                _report(progress, _busy(client, futures), counts, finished, skipped, len(entries))
                finished = {}
                last_report = now
            if not batch:
                time.sleep(min(poll_interval, 0.1))
        rows = write_summary(sweep, out_dir)
        completed = True
        if progress is not None:
            _report(progress, [], counts, finished, skipped, len(entries))
        return SweepResult(out_dir, rows, [e.variant.name for e in todo], skipped)
    finally:
        if futures and client is not None:
            try:
                client.cancel(list(futures))
            except Exception:  # noqa: BLE001 - the cluster may be gone already
                pass
        if own_client is not None:
            try:
                own_client.close()
            finally:
                if own_cluster is not None:
                    own_cluster.close()
        if prepared and not completed:
            try:
                write_summary(sweep, out_dir)
            except Exception:  # noqa: BLE001 - keep the original error
                pass
        lock.release()


def _outcome(fut: Any, e: _Entry, retries: int, resubmits: dict[str, int]) -> dict[str, Any] | None:
    """The final status of a finished future, or None when it is to be submitted again (a lost worker)."""
    if fut.status == "finished":
        try:
            status = fut.result()
        except Exception:  # noqa: BLE001 - fall through to the error path
            status = None
        if isinstance(status, dict):
            return status
    exc = fut.exception() if fut.status == "error" else None
    lost = exc is None or _is_killed_worker(exc)  # cancelled or lost: the scheduler lost it
    name = e.variant.name
    if lost and resubmits.get(name, 0) < retries:
        resubmits[name] = resubmits.get(name, 0) + 1
        return None
    status = read_status(e.folder) or {"name": name, "attempts": []}
    if status.get("status") in ("done", "failed"):
        return status  # the run itself recorded its outcome
    for a in status.get("attempts") or []:
        if a.get("finished") is None and a.get("outcome") is None:
            a["outcome"] = "lost"
    why = "the task was cancelled" if exc is None else f"{type(exc).__name__}: {exc}"
    status.update(status="failed", error=(f"worker lost {resubmits.get(name, 0) + 1} time(s), giving up: {why}"
                                          if lost else f"the task failed outside the run: {why}"))
    write_status(e.folder, status)
    return status


def _busy(client: Any, futures: dict[Any, _Entry]) -> list[_Entry]:
    """The variants whose tasks the scheduler has given to a worker (all in flight if it cannot say)."""
    try:
        keys = {str(k) for ks in client.processing().values() for k in ks}
    except Exception:  # noqa: BLE001 - informative only
        return list(futures.values())
    return [e for f, e in futures.items() if str(f.key) in keys]


def _report(progress, active: list[_Entry], counts: dict[str, int], finished: dict[str, dict[str, Any]],
            skipped: list[str], total: int) -> None:
    if progress is None:
        return
    running: list[VariantProgress] = []
    for e in active:
        status = read_status(e.folder)
        if status and status.get("status") == "running":
            p = status.get("progress") or {}
            running.append(VariantProgress(e.variant.name, p.get("time"), p.get("end_time")))
    done, failed = counts.get("done", 0), counts.get("failed", 0)
    progress(SweepProgress(total=total, done=done, failed=failed, running=running,
                           pending=max(0, total - done - failed - len(running)), skipped=len(skipped),
                           finished=dict(finished)))
