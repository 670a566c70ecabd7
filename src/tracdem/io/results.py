"""The results file ``results.h5``: one HDF5 file per run holding every output frame, readable with h5py alone.

The file is written in SWMR mode (single writer, multiple readers: ``libver="latest"``, every dataset created
before ``swmr_mode`` is switched on, a flush after every frame), so a crash, ``kill -9`` or Ctrl-C leaves every
finished frame readable, and a file that is still being written can be read (``open_results`` opens it with
``swmr=True`` while its writer holds the folder's lock, see below; ``Results.refresh()`` picks up new frames).

Layout (F frames, capacity C particle slots, M_total contacts over all frames; every dataset is chunked and
resizable, has a Fletcher-32 checksum per chunk, and carries the attributes ``unit`` and ``description``)::

    /                               attrs: format="tracdem.results", format_version=1, and the caller's attrs
                                    (scenario text, version, dt, ...; values str / int / float / bool)
    /scenario_toml                  scalar UTF-8 string dataset, the scenario TOML text (if given)
    /static/<name>                  arrays given once at creation (wall geometry, material table, ...)
    /frames/step                    (F,)   int64   solver step of the frame
    /frames/time                    (F,)   float64 s
    /frames/kinetic_energy          (F,)   float64 J
    /frames/n_particles             (F,)   int64   number of active particles
    /frames/contact_offset          (F+1,) int64   frame k's contacts: rows offset[k]:offset[k+1] of /contacts/*
    /frames/extra/<name>            (F,)   float64 optional per-frame scalars (declared up front)
    /particles/<field>              (F, C[, 3 | 4]) see ``tracdem.core.frame.PARTICLE_UNITS``; a particle is stored
                                    at row ``id``; rows of particles that are not active in the frame hold NaN
                                    (float fields) or -1 (``id``, ``material``), so ``id >= 0`` marks active rows
    /contacts/<field>               (M_total[, 3]) every field of ``ContactTable`` (``CONTACT_UNITS``)

Conventions are those of ``tracdem.core.frame``: ``normal`` points from ``i`` to ``j``; ``force`` acts on ``j``
from ``i``; a wall contact has ``j = -1 - wall_id``; ``kind`` codes are ``CONTACT_KINDS``; quaternions are
``(x, y, z, w)``. The number of frames is the length of ``/frames/step`` (trailing frames whose datasets are not
all complete, as after a crash in the middle of a frame, are ignored by the reader).

Resume: ``ResultsWriter(..., resume_after_step=s)`` on an existing file keeps the frames with ``step <= s``,
drops the later ones (and their contacts) and appends after them. A file left by a crashed writer cannot be
reopened for writing by HDF5 (its consistency flags are still set), so it is first rewritten, frames <= s only,
into a temporary file that atomically replaces it.

Results folders (``prepare_results_folder``): a writer holds ``<folder>/.tracdem.lock`` (``fcntl.flock``,
exclusive, the holder's pid, host and start time written in it) for as long as it writes, so a second writer is
refused at once (``ResultsFolderBusy``) and a reader knows whether the file is live. A run into a folder that
holds an earlier run's outputs is refused (``ResultsFolderNotEmpty``) unless it overwrites (the outputs are
removed, under the lock) or resumes. ``ResultsWriter`` takes the same lock (re-entrant within a process).

Reading and damage: a file is opened in SWMR mode only while a writer holds the folder's lock (or when HDF5 says
the file was left open for writing, as after a crash); otherwise plainly, so HDF5's own checks apply without the
SWMR retry loop that makes a damaged file hang a reader. Before HDF5 sees the file its superblock is read in
Python: a file shorter than the end-of-file address HDF5 expects is refused as truncated. Every dataset carries
a Fletcher-32 checksum per chunk, so corrupt bytes in a frame raise instead of reading back as numbers.
``open_results`` reads the last frame of every dataset; ``Results.verify()`` reads every chunk. Damage is
reported as ``DamagedResultsError`` (an ``OSError``) naming the file; ``probe_results`` runs the opening checks in
a child process, so a reader survives even an HDF5 library that crashes or hangs on the bytes.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import socket
import struct
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from tracdem.core.errors import TracdemError
from tracdem.core.frame import CONTACT_UNITS, PARTICLE_UNITS, ContactTable, Frame, ParticleFrame

try:
    import fcntl
except ImportError:  # not POSIX: folders are not locked (a warning says so when a run starts)
    fcntl = None  # type: ignore[assignment]

FORMAT_NAME = "tracdem.results"
FORMAT_VERSION = 1
RESULTS_FILENAME = "results.h5"

#: particle fields: dtype, trailing shape, fill value of inactive rows, description
PARTICLE_SPECS: dict[str, tuple[type, tuple[int, ...], Any, str]] = {
    "id": (np.int64, (), -1, "particle index in the scene (= row); -1 marks a row not active in this frame"),
    "position": (np.float64, (3,), np.nan, "centre of mass, world frame"),
    "velocity": (np.float64, (3,), np.nan, "velocity of the centre of mass, world frame"),
    "angular_velocity": (np.float64, (3,), np.nan, "angular velocity, world frame"),
    "orientation": (np.float64, (4,), np.nan, "unit quaternion (x, y, z, w), body frame to world frame"),
    "radius": (np.float64, (), np.nan, "radius (bounding radius for non-spheres)"),
    "mass": (np.float64, (), np.nan, "mass"),
    "material": (np.int32, (), -1, "material index into the material table; -1 for inactive rows"),
}

#: contact fields: dtype, trailing shape, description
CONTACT_SPECS: dict[str, tuple[type, tuple[int, ...], str]] = {
    "i": (np.int64, (), "particle index of the first body"),
    "j": (np.int64, (), "particle index of the second body, or -1 - wall_id for a wall contact"),
    "kind": (np.int8, (), "contact kind code (tracdem.core.frame.CONTACT_KINDS): 0 sphere-sphere, 1 sphere-wall, 2 face-face, 3 edge-face, 4 vertex-face, 5 edge-edge, 6 face-wall, 7 edge-wall, 8 vertex-wall, 9 sphere-polyhedron"),
    "point": (np.float64, (3,), "contact point"),
    "normal": (np.float64, (3,), "unit contact normal, from i towards j (wall: from the particle into the wall)"),
    "depth": (np.float64, (), "penetration depth"),
    "volume": (np.float64, (), "overlap volume"),
    "area": (np.float64, (), "contact area"),
    "force": (np.float64, (3,), "total contact force on j from i (normal + tangential + damping)"),
    "force_normal": (np.float64, (3,), "normal part of force: (force . normal) normal"),
    "force_tangential": (np.float64, (3,), "tangential part of force: force - force_normal"),
    "traction": (np.float64, (3,), "mean traction vector force / area"),
    "traction_magnitude": (np.float64, (), "|force| / area"),
    "triangle": (np.int64, (), "a mesh wall contact's triangle (its index in the cleaned mesh: the file's faces less degenerate ones); -1 otherwise"),
}

#: per-frame scalars: dtype, unit, fill value, description
FRAME_SPECS: dict[str, tuple[type, str, Any, str]] = {
    "time": (np.float64, "s", np.nan, "simulated time of the frame"),
    "kinetic_energy": (np.float64, "J", np.nan, "kinetic energy (translational + rotational) of active particles"),
    "n_particles": (np.int64, "-", -1, "number of active particles in the frame"),
    # written last in every frame: a frame exists once its step is written
    "step": (np.int64, "-", -1, "solver step of the frame"),
}

_OFFSET_DESC = "contacts of frame k are rows contact_offset[k]:contact_offset[k+1] of the /contacts datasets"

_CHUNK_BYTES_PARTICLES = 1 << 20
_CHUNK_BYTES_CONTACTS = 1 << 16
_CHUNK_FRAMES = 1024


def results_file(path: str | os.PathLike) -> Path:
    """The ``results.h5`` path for ``path``, a results folder or the ``.h5`` file itself."""
    p = Path(path)
    if p.suffix.lower() in (".h5", ".hdf5"):
        return p
    return p / RESULTS_FILENAME


# ====================================================================== errors


class DamagedResultsError(TracdemError, OSError):
    """A results (or checkpoint) file is truncated or corrupt. ``path`` is the file, ``reason`` what is wrong.

    An ``OSError``, so code that handles unreadable files (``except OSError``) handles it too.
    """

    def __init__(self, path: str | os.PathLike, reason: str):
        self.path = Path(path)
        self.reason = reason
        OSError.__init__(self, f"{self.path}: damaged file: {reason}")

    def __str__(self) -> str:
        return f"{self.path}: damaged file: {self.reason}"

    def __reduce__(self):
        return type(self), (self.path, self.reason)


class ResultsFolderError(TracdemError, RuntimeError):
    """A results folder cannot be written now (``folder``): it is busy or holds an earlier run."""

    def __init__(self, folder: str | os.PathLike, message: str):
        self.folder = Path(folder)
        self.message = message
        super().__init__(f"{self.folder}: {message}")

    def __reduce__(self):
        return type(self), (self.folder, self.message)


class ResultsFolderBusy(ResultsFolderError):
    """Another process holds the folder's lock: ``holder`` is what it wrote there (pid, host, started)."""

    def __init__(self, folder: str | os.PathLike, holder: Mapping[str, Any]):
        self.holder = dict(holder)
        self.pid = self.holder.get("pid")
        super().__init__(folder, f"another tracdem run ({describe_holder(self.holder)}) is writing to this "
                                 f"results folder; nothing was changed. Wait for it to finish, or write to "
                                 f"another folder")

    def __reduce__(self):
        return type(self), (self.folder, self.holder)


class ResultsFolderNotEmpty(ResultsFolderError):
    """The folder holds outputs of an earlier run (``found``: their names) and neither overwrite nor resume."""

    def __init__(self, folder: str | os.PathLike, found: Sequence[str]):
        self.found = list(found)
        super().__init__(folder, f"holds the results of an earlier run ({', '.join(self.found)}); nothing was "
                                 f"changed. Pass overwrite=True to replace them, resume=True (tracdem resume) to "
                                 f"continue that run, or write to another folder")

    def __reduce__(self):
        return type(self), (self.folder, self.found)


# ====================================================================== results folders and their lock

LOCK_FILENAME = ".tracdem.lock"

#: what ``prepare_results_folder(..., overwrite=True)`` removes (folders, files and glob patterns); everything
#: but ``scenario.toml`` and the temporaries marks a folder as holding an earlier run
OUTPUT_NAMES: tuple[str, ...] = ("results.h5", "checkpoint.h5", "vtk", "*.pvd", "networks", "stats.csv",
                                 "report.html")
_INPUT_COPY = "scenario.toml"  # written by callers before the run; alone it is not an earlier run
_TEMPORARIES: tuple[str, ...] = ("results.h5.resume.tmp", "checkpoint.tmp", ".*.tmp.pvd")

_held_lock = threading.Lock()
_HELD: dict[str, dict[str, Any]] = {}  # realpath of the folder -> {"fd", "count", "pid", "info"}


def describe_holder(holder: Mapping[str, Any]) -> str:
    """``pid 123 on host, started 2025-01-01T12:00:00+0000`` from a lock file's content."""
    if not holder:
        return "pid unknown"
    out = f"pid {holder.get('pid', 'unknown')}"
    if holder.get("host"):
        out += f" on {holder['host']}"
    if holder.get("started"):
        out += f", started {holder['started']}"
    return out


def _read_holder(lock_path: Path) -> dict[str, Any]:
    try:
        data = json.loads(lock_path.read_text(encoding="utf-8") or "{}")
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _key(folder: Path) -> str:
    return os.path.realpath(folder)


class FolderLock:
    """The lock of a results folder held by this process (see ``acquire_folder_lock``).

    ``nested`` is true when this process already held the lock (a second holder in the same process);
    ``locked`` is false only where the file system refused ``flock`` (a warning said so). ``release()`` (or the
    ``with`` block's end) gives it up; the lock file is removed when the last holder in the process releases.
    """

    def __init__(self, folder: Path, *, nested: bool, locked: bool) -> None:
        self.folder = folder
        self.path = folder / LOCK_FILENAME
        self.nested = nested
        self.locked = locked
        self._released = False

    @property
    def held(self) -> bool:
        return not self._released

    def release(self) -> None:
        """Give the lock up (idempotent)."""
        if self._released:
            return
        self._released = True
        if not self.locked:
            return
        with _held_lock:
            entry = _HELD.get(_key(self.folder))
            if entry is None or entry["pid"] != os.getpid():
                return
            entry["count"] -= 1
            if entry["count"] > 0:
                return
            del _HELD[_key(self.folder)]
            fd = entry["fd"]
            try:
                st, cur = os.fstat(fd), os.stat(self.path)
                if (st.st_dev, st.st_ino) == (cur.st_dev, cur.st_ino):
                    os.unlink(self.path)  # while still holding it: a waiting writer re-opens the new file
            except OSError:
                pass
            os.close(fd)  # releases the flock

    def __enter__(self) -> "FolderLock":
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def __repr__(self) -> str:
        return f"FolderLock({str(self.folder)!r}, nested={self.nested}, held={self.held})"


def acquire_folder_lock(folder: str | os.PathLike) -> FolderLock:
    """Take ``folder/.tracdem.lock`` (``flock`` LOCK_EX | LOCK_NB) or raise ``ResultsFolderBusy`` at once.

    Creates the folder. Re-entrant within a process (a nested acquisition counts, the lock goes at the last
    release). The lock file holds the pid, host and start time for the message another writer gets.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_FILENAME
    key = _key(folder)
    with _held_lock:
        entry = _HELD.get(key)
        if entry is not None and entry["pid"] == os.getpid():
            entry["count"] += 1
            return FolderLock(folder, nested=True, locked=True)
        if entry is not None:  # inherited through fork: not ours
            del _HELD[key]
        if fcntl is None:
            warnings.warn(f"{folder}: results folders cannot be locked on this system; two runs writing into "
                          f"it at once will not be detected", stacklevel=2)
            return FolderLock(folder, nested=False, locked=False)
        for attempt in range(50):
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                os.close(fd)
                if e.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    warnings.warn(f"{folder}: cannot lock the results folder ({e}); two runs writing into it "
                                  f"at once will not be detected", stacklevel=2)
                    return FolderLock(folder, nested=False, locked=False)
                if attempt < 4:  # a reader checks the lock for a few microseconds: look again shortly
                    time.sleep(0.02)
                    continue
                raise ResultsFolderBusy(folder, _read_holder(path)) from None
            try:
                st, cur = os.fstat(fd), os.stat(path)
                same = (st.st_dev, st.st_ino) == (cur.st_dev, cur.st_ino)
            except FileNotFoundError:
                same = False
            if not same:  # the previous holder removed the file between our open and our flock: again
                os.close(fd)
                continue
            info = {"pid": os.getpid(), "host": socket.gethostname(),
                    "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "argv": " ".join(sys.argv)[:500]}
            try:
                os.ftruncate(fd, 0)
                os.pwrite(fd, json.dumps(info).encode("utf-8"), 0)
            except OSError:
                pass
            _HELD[key] = {"fd": fd, "count": 1, "pid": os.getpid(), "info": info}
            return FolderLock(folder, nested=False, locked=True)
    raise ResultsFolderError(folder, f"cannot take the lock {path}")


def writer_holder(folder: str | os.PathLike) -> dict[str, Any] | None:
    """What the live writer of ``folder`` wrote in its lock (pid, host, started), or None when none is live."""
    folder = Path(folder)
    with _held_lock:
        entry = _HELD.get(_key(folder))
        if entry is not None and entry["pid"] == os.getpid():
            return dict(entry["info"])
    path = folder / LOCK_FILENAME
    if fcntl is None:
        return None
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError as e:
        if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return _read_holder(path) or {"pid": "unknown"}
        return None
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def writer_is_live(folder: str | os.PathLike) -> bool:
    """Whether a writer holds the lock of the results folder ``folder`` now."""
    return writer_holder(folder) is not None


def earlier_outputs(folder: str | os.PathLike) -> list[str]:
    """The names in ``folder`` that mark an earlier run (see ``OUTPUT_NAMES``), sorted; [] for a fresh folder."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found: set[str] = set()
    for pattern in OUTPUT_NAMES:
        for p in folder.glob(pattern):
            found.add(p.name + ("/" if p.is_dir() else ""))
    return sorted(found)


def clear_outputs(folder: str | os.PathLike) -> list[str]:
    """Remove tracdem's outputs from ``folder`` (``OUTPUT_NAMES``, ``scenario.toml`` and leftover temporaries);
    other files stay. Returns the names removed. Call it only while holding the folder's lock."""
    folder = Path(folder)
    removed = []
    for pattern in OUTPUT_NAMES + (_INPUT_COPY,) + _TEMPORARIES:
        for p in sorted(folder.glob(pattern)):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink(missing_ok=True)
            removed.append(p.name)
    return removed


def check_results_folder(out_dir: str | os.PathLike, *, overwrite: bool = False, resume: bool = False) -> None:
    """What ``prepare_results_folder`` would refuse, without taking the lock or creating anything.

    Raises ``ResultsFolderBusy`` while another process writes there, ``ResultsFolderNotEmpty`` for a folder
    holding an earlier run (neither ``overwrite`` nor ``resume``). Lets a caller refuse before costly set-up.
    """
    folder = Path(out_dir)
    if not folder.is_dir():
        return
    holder = writer_holder(folder)
    if holder is not None:
        with _held_lock:
            mine = _HELD.get(_key(folder), {}).get("pid") == os.getpid()
        if not mine:
            raise ResultsFolderBusy(folder, holder)
        return
    if not (overwrite or resume):
        found = earlier_outputs(folder)
        if found:
            raise ResultsFolderNotEmpty(folder, found)


def prepare_results_folder(out_dir: str | os.PathLike, *, overwrite: bool = False,
                           resume: bool = False) -> FolderLock:
    """Make ``out_dir`` ready for a run and return its lock, held until ``release()`` (or a ``with`` block ends).

    Takes the folder's lock first (``ResultsFolderBusy`` at once if another process writes there; nothing is
    touched). Then: ``resume``: the folder is kept as it is (the run appends to it). Otherwise a folder holding
    an earlier run (results.h5, checkpoint.h5, vtk/, \\*.pvd, networks/, stats.csv, report.html) raises
    ``ResultsFolderNotEmpty`` (the lock is given back), unless ``overwrite``: then those outputs,
    ``scenario.toml`` and leftover temporaries are removed (other files stay). ``scenario.toml`` alone does not
    mark an earlier run (callers write it before the run). In a process that already holds the lock (a caller
    that prepared the folder, then calls ``Simulation.run``) the lock is nested and the same checks apply.
    """
    if overwrite and resume:
        raise ValueError("overwrite and resume exclude each other")
    lock = acquire_folder_lock(out_dir)
    try:
        if not resume:
            found = earlier_outputs(out_dir)
            if found:
                if not overwrite:
                    raise ResultsFolderNotEmpty(out_dir, found)
                clear_outputs(out_dir)
    except BaseException:
        lock.release()
        raise
    return lock


# ====================================================================== damage checks (before HDF5 opens a file)

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _superblock_eof(path: Path) -> tuple[int, int] | None:
    """(offset of the superblock, absolute end-of-file address it records), read without HDF5; None when the
    file has no HDF5 signature at 0, 512, 1024, ... (a file that is not HDF5, or whose start is destroyed)."""
    size = os.path.getsize(path)
    candidates = [0] + [512 << k for k in range(40) if (512 << k) + 48 <= size]
    with open(path, "rb") as fh:
        for where in candidates:
            fh.seek(where)
            head = fh.read(96)
            if head[:8] != _HDF5_SIGNATURE:
                continue
            version = head[8]
            if version in (0, 1):
                so, base_at = head[13] if len(head) > 13 else 0, 24 if version == 0 else 28
            else:
                so, base_at = head[9] if len(head) > 9 else 0, 12
            if so not in (2, 4, 8) or len(head) < base_at + 4 * so:
                raise _Unreadable(f"its HDF5 superblock (version {version}) is cut off or unreadable")
            fmt = {2: "<H", 4: "<I", 8: "<Q"}[so]
            base = struct.unpack_from(fmt, head, base_at)[0]
            eof = struct.unpack_from(fmt, head, base_at + 2 * so)[0]  # base, free space | extension, EOF
            undefined = (1 << (8 * so)) - 1
            if base == undefined or eof == undefined:
                raise _Unreadable("its HDF5 superblock records no end-of-file address")
            return where, base + eof
    return None


class _Unreadable(Exception):
    pass


def check_file_size(path: str | os.PathLike, *, live: bool = False) -> None:
    """Raise ``DamagedResultsError`` if ``path`` is not an HDF5 file or is shorter than the end-of-file address
    its superblock records (a truncated file). With ``live`` (a writer holds the folder's lock) a short file is
    looked at again for up to a second, as a writer grows the file just after it records the new end."""
    path = Path(path)
    for attempt in range(11):
        try:
            size = os.path.getsize(path)
            if size == 0:
                raise _Unreadable("the file is empty (0 bytes)")
            found = _superblock_eof(path)
            if found is None:
                raise _Unreadable("not an HDF5 file (no HDF5 signature; its first bytes are destroyed?)")
            _, eof = found
        except _Unreadable as e:
            raise DamagedResultsError(path, str(e)) from None
        if size >= eof:
            return
        if not live or attempt == 10:
            raise DamagedResultsError(path, f"truncated: {size:,} bytes on disk, but HDF5 expects {eof:,} "
                                            f"({100.0 * size / eof:.0f} %); an interrupted copy or a full disk?")
        time.sleep(0.1)


def _damage_reason(e: BaseException) -> str:
    """What an HDF5 error about a file's bytes means, then HDF5's own words."""
    text = str(e) or type(e).__name__
    low = text.lower()
    if "metadata checksum" in low:
        what = "corrupt: a checksum of the file's structure does not match"
    elif "filter returned failure" in low or "fletcher32" in low or "checksum" in low:
        what = "corrupt: a data checksum does not match (damaged frame data)"
    elif "truncated" in low:
        what = "truncated"
    elif "signature" in low:
        what = "corrupt: an HDF5 structure is not where the file says"
    else:
        what = "HDF5 cannot read it"
    return f"{what} (HDF5: {text})"


_OPEN_FOR_WRITE = "already open for write"
_LOCKED = "unable to lock file"


def _rows(nbytes_target: int, itemsize: int, ncomp: int) -> int:
    return max(1, nbytes_target // (itemsize * ncomp))


def _ncomp(trail: tuple[int, ...]) -> int:
    return int(np.prod(trail)) if trail else 1


def _set_meta(ds: h5py.Dataset, unit: str, description: str) -> None:
    ds.attrs["unit"] = unit
    ds.attrs["description"] = description


def _check_attr_value(key: str, value: Any) -> Any:
    if isinstance(value, (str, bool, int, float, np.integer, np.floating, np.bool_)):
        return value
    if isinstance(value, (list, tuple, np.ndarray)):
        arr = np.asarray(value)
        if arr.dtype.kind in "biuf":
            return arr
    raise TypeError(f"attribute {key!r}: values must be str, int, float or bool, got {type(value).__name__}")


def _py(value: Any) -> Any:
    """HDF5 attribute value -> plain Python value."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "SO":
            return [v.decode("utf-8") if isinstance(v, bytes) else v for v in value.tolist()]
        return value
    return value


def _create_layout(
    f: h5py.File, capacity: int, frame_scalars: Sequence[str], compression: str | None
) -> None:
    """Create the empty frame, particle and contact datasets (all groups exist before SWMR starts)."""
    frames = f.create_group("frames")
    for name, (dtype, unit, fill, desc) in FRAME_SPECS.items():
        ds = frames.create_dataset(
            name, shape=(0,), maxshape=(None,), chunks=(_CHUNK_FRAMES,), dtype=dtype, fillvalue=fill,
            fletcher32=True,
        )
        _set_meta(ds, unit, desc)
    ds = frames.create_dataset(
        "contact_offset", data=np.zeros(1, np.int64), maxshape=(None,), chunks=(_CHUNK_FRAMES,), fillvalue=-1,
        fletcher32=True,
    )
    _set_meta(ds, "-", _OFFSET_DESC)
    extra = frames.create_group("extra")
    for name in frame_scalars:
        _create_extra(extra, name, 0)

    particles = f.create_group("particles")
    for name, (dtype, trail, fill, desc) in PARTICLE_SPECS.items():
        rows = min(capacity, _rows(_CHUNK_BYTES_PARTICLES, np.dtype(dtype).itemsize, _ncomp(trail)))
        ds = particles.create_dataset(
            name,
            shape=(0, capacity) + trail,
            maxshape=(None, None) + trail,
            chunks=(1, rows) + trail,
            dtype=dtype,
            fillvalue=fill,
            compression=compression,
            fletcher32=True,
        )
        _set_meta(ds, PARTICLE_UNITS[name], desc)

    contacts = f.create_group("contacts")
    for name, (dtype, trail, desc) in CONTACT_SPECS.items():
        rows = _rows(_CHUNK_BYTES_CONTACTS, np.dtype(dtype).itemsize, _ncomp(trail))
        ds = contacts.create_dataset(
            name,
            shape=(0,) + trail,
            maxshape=(None,) + trail,
            chunks=(rows,) + trail,
            dtype=dtype,
            compression=compression,
            fletcher32=True,
        )
        _set_meta(ds, CONTACT_UNITS[name], desc)


def _create_extra(group: h5py.Group, name: str, n_frames: int) -> h5py.Dataset:
    ds = group.create_dataset(
        name, shape=(n_frames,), maxshape=(None,), chunks=(_CHUNK_FRAMES,), dtype=np.float64, fillvalue=np.nan,
        fletcher32=True,
    )
    _set_meta(ds, "unspecified", f"per-frame scalar {name!r} from Frame.extra (NaN where not given)")
    return ds


def _frame_datasets(f: h5py.File) -> list[h5py.Dataset]:
    """Every dataset that grows along the frame axis, except contact_offset."""
    out = [f["frames"][name] for name in FRAME_SPECS]
    out += [f["frames/extra"][name] for name in f["frames/extra"]]
    out += [f["particles"][name] for name in PARTICLE_SPECS]
    return out


def _consistent_counts(f: h5py.File) -> tuple[int, int]:
    """(number of complete frames, number of contact rows they use), robust to a frame cut off mid-write."""
    offset_ds = f["frames/contact_offset"]
    n = min(min(ds.shape[0] for ds in _frame_datasets(f)), offset_ds.shape[0] - 1)
    n = max(n, 0)
    m_avail = min(f["contacts"][name].shape[0] for name in CONTACT_SPECS)
    if n == 0:
        return 0, 0
    offsets = offset_ds[: n + 1]
    steps = f["frames/step"][:n]
    # a frame is complete when its step is written (written last) and its contacts are present
    while n > 0 and (steps[n - 1] < 0 or offsets[n] < offsets[n - 1] or offsets[n] > m_avail):
        n -= 1
    return n, int(offsets[n])


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _copy_static(src: h5py.File, dst: h5py.File) -> None:
    if "static" in src:
        src.copy(src["static"], dst, name="static")
    else:
        dst.create_group("static")
    if "scenario_toml" in src:
        src.copy(src["scenario_toml"], dst, name="scenario_toml")
    for k, v in src.attrs.items():
        dst.attrs[k] = v


def _rewrite_prefix(file: Path, resume_after_step: int) -> None:
    """Rewrite ``file`` keeping only the frames with step <= resume_after_step (for files HDF5 won't reopen r+).

    The original stays untouched until the new file is complete and fsynced, then ``os.replace`` swaps them.
    """
    tmp = file.with_name(file.name + ".resume.tmp")
    check_file_size(file)  # SWMR reading of a truncated file would hang
    try:
        src_file = h5py.File(file, "r", libver="latest", swmr=True)
    except OSError as e:
        raise DamagedResultsError(file, _damage_reason(e)) from None
    with src_file as src:
        n, _ = _consistent_counts(src)
        n_keep = _n_keep(src["frames/step"][:n], resume_after_step)
        offsets = src["frames/contact_offset"][: n_keep + 1]
        m_keep = int(offsets[-1])
        capacity = int(src["particles/id"].shape[1])
        compression = src["particles/id"].compression
        extras = list(src["frames/extra"]) if "frames/extra" in src else []
        with h5py.File(tmp, "w", libver="latest") as dst:
            _copy_static(src, dst)
            _create_layout(dst, capacity, extras, compression)
            for name in list(FRAME_SPECS):
                dst["frames"][name].resize((n_keep,))
                dst["frames"][name][:] = src["frames"][name][:n_keep]
            for name in extras:
                dst["frames/extra"][name].resize((n_keep,))
                dst["frames/extra"][name][:] = src["frames/extra"][name][:n_keep]
            dst["frames/contact_offset"].resize((n_keep + 1,))
            dst["frames/contact_offset"][:] = offsets
            for name in PARTICLE_SPECS:
                s, d = src["particles"][name], dst["particles"][name]
                d.resize((n_keep,) + s.shape[1:])
                block = max(1, (64 << 20) // max(1, s.dtype.itemsize * int(np.prod(s.shape[1:]))))
                for a in range(0, n_keep, block):
                    b = min(n_keep, a + block)
                    d[a:b] = s[a:b]
            for name in CONTACT_SPECS:
                s, d = src["contacts"][name], dst["contacts"][name]
                d.resize((m_keep,) + s.shape[1:])
                block = 1 << 22
                for a in range(0, m_keep, block):
                    b = min(m_keep, a + block)
                    d[a:b] = s[a:b]
    _fsync_path(tmp)
    os.replace(tmp, file)
    _fsync_dir(file.parent)


def _n_keep(steps: np.ndarray, resume_after_step: int) -> int:
    """Length of the leading run of frames with step <= resume_after_step."""
    later = np.nonzero(steps > resume_after_step)[0]
    return int(later[0]) if later.size else int(steps.shape[0])


class ResultsWriter:
    """Append-only writer of ``results.h5`` (see the module docstring for the layout).

    ``path`` is the results folder (created if needed; the file is ``path / "results.h5"``) or the ``.h5`` file.
    ``capacity`` is the initial number of particle rows (the largest particle id + 1 expected); it grows
    automatically if a frame brings a larger id. ``static`` arrays go to ``/static/<name>`` (a name may contain
    ``/``; ``static_units`` gives their units), ``attrs`` become root attributes (``attrs["scenario_toml"]``
    is stored as the dataset ``/scenario_toml`` instead). ``frame_scalars`` names float entries of
    ``Frame.extra`` that are stored per frame in ``/frames/extra/<name>`` (others are ignored with a warning).

    Without ``resume_after_step`` an existing file is replaced. With it, an existing file keeps its frames with
    ``step <= resume_after_step`` and the new frames are appended after them; its static data are kept and its
    attributes updated with ``attrs``.

    The writer holds the lock of the file's folder (``acquire_folder_lock``) until ``close()``: a writer in
    another process is refused with ``ResultsFolderBusy`` before anything is touched, and readers know the file
    is live. Checking that the folder holds no earlier run is ``prepare_results_folder``'s job.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        capacity: int,
        static: Mapping[str, np.ndarray] | None = None,
        attrs: Mapping[str, Any] | None = None,
        resume_after_step: int | None = None,
        frame_scalars: Sequence[str] = (),
        static_units: Mapping[str, str] | None = None,
        compression: str | None = None,
    ) -> None:
        if int(capacity) < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.path: Path = results_file(path)
        static = dict(static or {})
        attrs = dict(attrs or {})
        static_units = dict(static_units or {})
        self._warned: set[str] = set()
        self._f: h5py.File | None = None
        self._lock: FolderLock | None = acquire_folder_lock(self.path.parent)
        try:
            self._open(capacity, static, attrs, resume_after_step, frame_scalars, static_units, compression)
        except BaseException:
            self._lock.release()
            self._lock = None
            raise

    def _open(self, capacity, static, attrs, resume_after_step, frame_scalars, static_units, compression) -> None:
        if resume_after_step is not None and self.path.exists():
            check_file_size(self.path)
            try:
                f = h5py.File(self.path, "r+", libver="latest")
            except OSError as e:
                if not any(m in str(e) for m in (_OPEN_FOR_WRITE, _LOCKED)):
                    raise DamagedResultsError(self.path, _damage_reason(e)) from None
                # left open by a crashed writer (consistency flags set), or held open by a reader (HDF5's own
                # lock): rewrite the kept prefix into a new file that replaces it, then reopen
                _rewrite_prefix(self.path, int(resume_after_step))
                f = h5py.File(self.path, "r+", libver="latest")
            try:
                self._open_existing(f, int(capacity), attrs, frame_scalars, int(resume_after_step))
            except BaseException:
                f.close()
                raise
        else:
            f = h5py.File(self.path, "w", libver="latest")
            try:
                self._write_header(f, static, static_units, attrs)
                _create_layout(f, int(capacity), list(frame_scalars), compression)
            except BaseException:
                f.close()
                raise
            self._n = 0
            self._m = 0
        self._f = f
        self._frame_scalars = list(f["frames/extra"])
        self._bufs: dict[str, np.ndarray] = {}
        f.swmr_mode = True
        f.flush()

    # ------------------------------------------------------------------ setup
    @staticmethod
    def _write_attrs(f: h5py.File, attrs: Mapping[str, Any]) -> None:
        for key, value in attrs.items():
            if key == "scenario_toml":
                continue
            f.attrs[key] = _check_attr_value(key, value)
        if attrs.get("scenario_toml") is not None:
            if "scenario_toml" in f:
                del f["scenario_toml"]
            ds = f.create_dataset("scenario_toml", data=str(attrs["scenario_toml"]), dtype=h5py.string_dtype())
            _set_meta(ds, "-", "scenario TOML text of the run")
        f.attrs["format"] = FORMAT_NAME
        f.attrs["format_version"] = FORMAT_VERSION

    def _write_header(
        self, f: h5py.File, static: Mapping[str, Any], static_units: Mapping[str, str], attrs: Mapping[str, Any]
    ) -> None:
        self._write_attrs(f, attrs)
        group = f.create_group("static")
        for name, value in static.items():
            if isinstance(value, str):
                ds = group.create_dataset(name, data=value, dtype=h5py.string_dtype())
            else:
                ds = group.create_dataset(name, data=np.asarray(value))
            _set_meta(ds, static_units.get(name, "unspecified"), f"static input {name!r}")

    def _open_existing(
        self,
        f: h5py.File,
        capacity: int,
        attrs: Mapping[str, Any],
        frame_scalars: Sequence[str],
        resume_after_step: int,
    ) -> None:
        if f.attrs.get("format") != FORMAT_NAME:
            raise ValueError(f"{self.path} is not a tracdem results file")
        n, _ = _consistent_counts(f)
        n_keep = _n_keep(f["frames/step"][:n], resume_after_step)
        m_keep = int(f["frames/contact_offset"][n_keep])
        for ds in _frame_datasets(f):
            ds.resize((n_keep,) + ds.shape[1:])
        f["frames/contact_offset"].resize((n_keep + 1,))
        for name in CONTACT_SPECS:
            ds = f["contacts"][name]
            ds.resize((m_keep,) + ds.shape[1:])
        cap_now = f["particles/id"].shape[1]
        if capacity > cap_now:
            for name in PARTICLE_SPECS:
                ds = f["particles"][name]
                ds.resize((n_keep, capacity) + ds.shape[2:])
        for name in frame_scalars:
            if name not in f["frames/extra"]:
                _create_extra(f["frames/extra"], name, n_keep)
        self._write_attrs(f, attrs)
        self._n = n_keep
        self._m = m_keep

    # ------------------------------------------------------------------ writing
    @property
    def n_frames(self) -> int:
        """Number of frames in the file."""
        return self._n

    def __len__(self) -> int:
        return self._n

    @property
    def capacity(self) -> int:
        """Current number of particle rows."""
        return int(self._file["particles/id"].shape[1])

    @property
    def _file(self) -> h5py.File:
        if self._f is None:
            raise ValueError("ResultsWriter is closed")
        return self._f

    def _grow(self, needed: int) -> None:
        f = self._file
        cap = max(needed, 2 * self.capacity)
        for name in PARTICLE_SPECS:
            ds = f["particles"][name]
            ds.resize((ds.shape[0], cap) + ds.shape[2:])
        self._bufs.clear()

    def write_frame(self, frame: Frame) -> None:
        """Append one frame and flush it to disk."""
        f = self._file
        k, m0 = self._n, self._m
        p, c = frame.particles, frame.contacts

        ids = np.asarray(p.id, dtype=np.int64).reshape(-1)
        n = ids.shape[0]
        if n:
            if ids.min() < 0:
                raise ValueError("particle ids must be >= 0")
            if np.unique(ids).shape[0] != n:
                raise ValueError("particle ids of a frame must be unique")
            if ids.max() >= self.capacity:
                self._grow(int(ids.max()) + 1)
        pdata = {}
        for name, (dtype, trail, _, _) in PARTICLE_SPECS.items():
            arr = np.asarray(getattr(p, name))
            if arr.shape != (n,) + trail:
                raise ValueError(f"particles.{name}: expected shape {(n,) + trail}, got {arr.shape}")
            pdata[name] = arr.astype(dtype, copy=False)
        m = len(c)
        cdata = {}
        for name, (dtype, trail, _) in CONTACT_SPECS.items():
            arr = np.asarray(getattr(c, name))
            if arr.shape != (m,) + trail:
                raise ValueError(f"contacts.{name}: expected shape {(m,) + trail}, got {arr.shape}")
            cdata[name] = arr.astype(dtype, copy=False)

        try:
            self._append(f, k, m0, n, m, ids, pdata, cdata, frame)
        except BaseException:
            # an interruption (Ctrl-C, a full disk) part-way through a frame: every dataset back to the last
            # complete frame, so that readers never see a frame whose datasets disagree in length
            self._rollback(f, k, m0)
            raise
        self._n = k + 1
        self._m = m0 + m

    def _rollback(self, f: h5py.File, k: int, m0: int) -> None:
        """Every dataset back to ``k`` complete frames and ``m0`` contact rows."""
        try:
            for name in CONTACT_SPECS:
                f["contacts"][name].resize((m0,) + f["contacts"][name].shape[1:])
            for name in PARTICLE_SPECS:
                f["particles"][name].resize((k,) + f["particles"][name].shape[1:])
            for name in self._frame_scalars:
                f["frames/extra"][name].resize((k,))
            f["frames/contact_offset"].resize((k + 1,))
            for name in FRAME_SPECS:
                f["frames"][name].resize((k,))
            f.flush()
        except Exception:  # noqa: BLE001 - the file may be unwritable (a full disk): readers check lengths too
            pass

    def _append(self, f: h5py.File, k: int, m0: int, n: int, m: int, ids: np.ndarray, pdata: dict, cdata: dict,
                frame: Frame) -> None:
        """Write frame ``k`` (contact rows from ``m0``): contacts, particle rows, extras, then the frame scalars,
        ``step`` last."""
        # 1. contacts
        for name, arr in cdata.items():
            ds = f["contacts"][name]
            ds.resize((m0 + m,) + ds.shape[1:])
            if m:
                ds[m0 : m0 + m] = arr
        # 2. particles, one full row per frame, inactive rows filled
        cap = self.capacity
        for name, (dtype, trail, fill, _) in PARTICLE_SPECS.items():
            buf = self._bufs.get(name)
            if buf is None or buf.shape[0] != cap:
                buf = self._bufs[name] = np.empty((cap,) + trail, dtype=dtype)
            buf.fill(fill)
            buf[ids] = pdata[name]
            ds = f["particles"][name]
            ds.resize((k + 1,) + ds.shape[1:])
            ds[k] = buf
        # 3. extras
        extra = dict(frame.extra or {})
        for name in self._frame_scalars:
            ds = f["frames/extra"][name]
            ds.resize((k + 1,))
            value = extra.get(name)
            ds[k] = np.nan if value is None else float(value)
        for name in extra:
            if name not in self._frame_scalars and name not in self._warned:
                self._warned.add(name)
                warnings.warn(
                    f"Frame.extra[{name!r}] is not stored (not declared in frame_scalars)", stacklevel=2
                )
        # 4. frame scalars, step last
        values = {
            "time": float(frame.time),
            "kinetic_energy": float(frame.kinetic_energy),
            "n_particles": n,
            "step": int(frame.step),
        }
        ds = f["frames/contact_offset"]
        ds.resize((k + 2,))
        ds[k + 1] = m0 + m
        for name in FRAME_SPECS:
            ds = f["frames"][name]
            ds.resize((k + 1,))
            ds[k] = values[name]
        f.flush()

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        """Flush and close the file and give the folder's lock back (idempotent)."""
        try:
            if self._f is not None:
                try:
                    self._f.flush()
                finally:
                    self._f.close()
                    self._f = None
        finally:
            if self._lock is not None:
                self._lock.release()
                self._lock = None

    def __enter__(self) -> "ResultsWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ====================================================================== reading


def _open_for_reading(path: Path) -> tuple[h5py.File, bool, dict[str, Any] | None]:
    """(open file, SWMR?, the live writer's lock info or None), damage refused before HDF5 may hang on it."""
    holder = writer_holder(path.parent)
    check_file_size(path, live=holder is not None)
    if holder is None:
        try:
            return h5py.File(path, "r"), False, None
        except OSError as e:
            if not any(m in str(e) for m in (_OPEN_FOR_WRITE, _LOCKED)):
                raise DamagedResultsError(path, _damage_reason(e)) from None
            # the consistency flags of a writer are set (one that crashed, or one writing without the lock), or
            # a writer holds HDF5's own lock: SWMR
    for attempt in range(21 if holder is not None else 1):
        try:
            return h5py.File(path, "r", swmr=True), True, holder
        except OSError as e:
            if _LOCKED in str(e) or "SWMR" in str(e):
                if attempt < 20 and holder is not None:  # a writer that has not switched SWMR on yet
                    time.sleep(0.1)
                    continue
                raise OSError(errno.EAGAIN, f"{path}: another process holds the file open for writing "
                                            f"without SWMR ({e})") from None
            raise DamagedResultsError(path, _damage_reason(e)) from None
    raise AssertionError("unreachable")


class ResultsFormatWarning(UserWarning):
    """A results file was written by a newer tracdem (a higher ``format_version`` than this one reads): it is
    read as far as its layout is this version's, which may miss or misread what the newer version added."""


def _warn_if_newer(path: Path, version: Any) -> None:
    try:
        v = int(_py(version))
    except (TypeError, ValueError):
        return  # no version (a file older than the attribute) or not a number: read as this version
    if v > FORMAT_VERSION:
        warnings.warn(f"{path}: format_version {v} is newer than the version {FORMAT_VERSION} this tracdem reads; "
                      f"it is read as version {FORMAT_VERSION}, which may miss or misread what is new (update "
                      f"tracdem to read it fully)", ResultsFormatWarning, stacklevel=3)


class Results:
    """Read access to a results file (also while it is being written). See ``open_results``.

    ``writer`` is the lock information (pid, host, started) of the process writing the file when it was
    opened, or None. Damage found while reading raises ``DamagedResultsError`` naming the file.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path: Path = results_file(path)
        self._f: h5py.File | None = None
        if not self.path.exists():
            raise FileNotFoundError(self.path)
        if self.path.is_dir():
            raise DamagedResultsError(self.path, "a folder, not a results file")
        self._f, self._swmr, self.writer = _open_for_reading(self.path)
        try:
            with self._guard():
                f = self._f
                if "frames" not in f or "particles" not in f or "contacts" not in f:
                    raise DamagedResultsError(self.path, "not a tracdem results file (no /frames, /particles, "
                                                         "/contacts)")
                _warn_if_newer(self.path, f.attrs.get("format_version"))
                self.refresh()
                self.verify(full=False)
        except BaseException:
            self.close()
            raise

    @contextlib.contextmanager
    def _guard(self) -> Iterator[None]:
        """Turn HDF5's errors about the file's bytes into ``DamagedResultsError`` naming the file."""
        try:
            yield
        except DamagedResultsError:
            raise
        except (OSError, KeyError, RuntimeError) as e:
            if self._f is None:
                raise
            raise DamagedResultsError(self.path, _damage_reason(e)) from None

    # ------------------------------------------------------------------ state
    def refresh(self) -> None:
        """Pick up frames appended since opening (for a file that is still being written)."""
        with self._guard():
            f = self._file
            if self._swmr:
                for group in ("frames", "frames/extra", "particles", "contacts"):
                    for ds in f[group].values():
                        if isinstance(ds, h5py.Dataset):
                            ds.refresh()
            self._n, self._m = _consistent_counts(f)
            self._steps = f["frames/step"][: self._n]
            self._times = f["frames/time"][: self._n]
            self._offsets = f["frames/contact_offset"][: self._n + 1]

    def verify(self, *, full: bool = True) -> int:
        """Read the file's bytes back through their checksums; returns the number of bytes read.

        ``full``: every chunk of every dataset (the frames that are complete); otherwise the last frame of every
        per-frame dataset (what ``open_results`` checks, with the frame index it has read). Raises
        ``DamagedResultsError`` at the first checksum or structure error. Files written before checksums were
        added (no Fletcher-32 filter) are checked for their structure only.
        """
        n, m = self._n, self._m
        total = 0
        datasets: list[tuple[str, h5py.Dataset]] = []
        with self._guard():
            f = self._file
            if full:
                f.visititems(lambda name, obj: datasets.append((name, obj))
                             if isinstance(obj, h5py.Dataset) else None)
            else:
                names = [f"particles/{k}" for k in PARTICLE_SPECS] + [f"contacts/{k}" for k in CONTACT_SPECS]
                names += ["frames/kinetic_energy", "frames/n_particles"]
                names += [f"frames/extra/{k}" for k in f["frames/extra"]]
                datasets = [(name, f[name]) for name in names]
            for name, ds in datasets:
                if ds.shape == ():
                    total += np.asarray(ds[()]).nbytes if h5py.check_string_dtype(ds.dtype) is None \
                        else len(ds.asstr()[()])
                    continue
                group = name.split("/", 1)[0]
                if group == "frames":
                    rows = n + 1 if name == "frames/contact_offset" else n
                    lo = 0 if full else max(n - 1, 0)
                elif group == "particles":
                    rows = n
                    lo = 0 if full else max(n - 1, 0)
                elif group == "contacts":
                    rows = m
                    last = int(self._offsets[n - 1]) if n else 0
                    lo = 0 if full else min(last, max(m - 1, 0))
                else:
                    rows = ds.shape[0]
                    lo = 0
                rows = min(rows, ds.shape[0])
                row_bytes = ds.dtype.itemsize * int(np.prod(ds.shape[1:], dtype=np.int64))
                step0 = (ds.chunks or (rows or 1,))[0]
                block = max(step0, ((32 << 20) // max(row_bytes, 1)) // step0 * step0)
                for a in range(lo, rows, block):
                    total += ds[a:min(rows, a + block)].nbytes
        return total
    @property
    def _file(self) -> h5py.File:
        if self._f is None:
            raise ValueError("Results is closed")
        return self._f

    @property
    def h5(self) -> h5py.File:
        """The underlying open ``h5py.File``."""
        return self._file

    def __len__(self) -> int:
        return self._n

    @property
    def times(self) -> np.ndarray:
        """(F,) frame times, s."""
        return self._times.copy()

    @property
    def steps(self) -> np.ndarray:
        """(F,) frame steps."""
        return self._steps.copy()

    @property
    def kinetic_energy(self) -> np.ndarray:
        """(F,) kinetic energy of every frame, J."""
        with self._guard():
            return self._file["frames/kinetic_energy"][: self._n]

    @property
    def n_particles(self) -> np.ndarray:
        """(F,) number of active particles of every frame."""
        with self._guard():
            return self._file["frames/n_particles"][: self._n]

    @property
    def n_contacts(self) -> np.ndarray:
        """(F,) number of contacts of every frame."""
        return np.diff(self._offsets)

    @property
    def capacity(self) -> int:
        return int(self._file["particles/id"].shape[1])

    @property
    def attrs(self) -> dict[str, Any]:
        """Root attributes as plain Python values, plus ``scenario_toml`` when the run stored it."""
        with self._guard():
            f = self._file
            out = {k: _py(v) for k, v in f.attrs.items()}
            if "scenario_toml" in f:
                out["scenario_toml"] = f["scenario_toml"].asstr()[()]
            return out

    @property
    def scenario_toml(self) -> str | None:
        with self._guard():
            f = self._file
            return f["scenario_toml"].asstr()[()] if "scenario_toml" in f else None

    @property
    def static(self) -> dict[str, Any]:
        """The ``/static`` datasets by name (nested names joined with ``/``); string datasets as ``str``."""
        f = self._file
        out: dict[str, Any] = {}
        if "static" not in f:
            return out

        def visit(name: str, obj: Any) -> None:
            if isinstance(obj, h5py.Dataset):
                if h5py.check_string_dtype(obj.dtype) is not None:
                    out[name] = obj.asstr()[()]
                else:
                    out[name] = obj[()]

        with self._guard():
            f["static"].visititems(visit)
        return out

    def _index(self, k: int) -> int:
        if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)):
            hint = (f"; for the frame nearest a time in s use Results.at({float(k)!r})"
                    if isinstance(k, (float, np.floating)) else "")
            raise TypeError(f"a frame index must be an integer (0 .. {self._n - 1}, negative from the end), "
                            f"got {type(k).__name__} {k!r}{hint}")
        k = int(k)
        if not -self._n <= k < self._n:
            raise IndexError(f"frame {k} out of range ({self._n} frames: 0 .. {self._n - 1}, or -{self._n} .. -1)")
        return k + self._n if k < 0 else k

    def index_at(self, time: float) -> int:
        """Index of the frame nearest ``time`` (s; the earlier one on a tie). A time outside the run
        (before its first frame or after its last, beyond rounding) raises ``ValueError`` naming the range."""
        if isinstance(time, (bool, np.bool_)) or not isinstance(time, (int, float, np.integer, np.floating)):
            raise TypeError(f"a time must be a number (s), got {type(time).__name__} {time!r}")
        t = float(time)
        times = self._times
        if not times.size:
            raise IndexError("the results have no frames")
        lo, hi = float(times[0]), float(times[-1])
        tol = 1e-9 * max(abs(lo), abs(hi), hi - lo)
        if not (lo - tol <= t <= hi + tol):
            frames = f"{len(times)} frame{'s' if len(times) != 1 else ''}"
            raise ValueError(f"no frame at t = {t:g} s: the run has {frames} from t = {lo:g} s to t = {hi:g} s")
        return int(np.argmin(np.abs(times - t)))

    def at(self, time: float) -> Frame:
        """The frame nearest ``time`` (s); a time outside the run raises ``ValueError`` (see ``index_at``).
        ``frame(k)`` takes the frame's index instead."""
        return self.frame(self.index_at(time))

    # ------------------------------------------------------------------ frames
    def particles(self, k: int) -> ParticleFrame:
        """The active particles of frame ``k`` (rows with ``id >= 0``), in increasing id order."""
        k = self._index(k)
        with self._guard():
            g = self._file["particles"]
            ids = g["id"][k]
            active = np.nonzero(ids >= 0)[0]
            data = {name: g[name][k][active] for name in PARTICLE_SPECS if name != "id"}
        return ParticleFrame(id=ids[active], **data)

    def contacts(self, k: int) -> ContactTable:
        """The contact table of frame ``k``."""
        k = self._index(k)
        a, b = int(self._offsets[k]), int(self._offsets[k + 1])
        with self._guard():
            g = self._file["contacts"]
            data = {name: g[name][a:b] for name in CONTACT_SPECS if name in g}  # older files: no triangle
        return ContactTable(**data)

    def frame(self, k: int) -> Frame:
        """Frame ``k``, an index (negative ``k`` counts from the end); a float raises ``TypeError``: the frame
        nearest a time is ``at(time)``."""
        k = self._index(k)
        f = self._file
        with self._guard():
            extra = {name: float(ds[k]) for name, ds in f["frames/extra"].items()} if "frames/extra" in f else {}
            kinetic = float(f["frames/kinetic_energy"][k])
        return Frame(
            step=int(self._steps[k]),
            time=float(self._times[k]),
            particles=self.particles(k),
            contacts=self.contacts(k),
            kinetic_energy=kinetic,
            extra=extra,
        )

    def __getitem__(self, k: int) -> Frame:
        return self.frame(k)

    def __iter__(self) -> Iterator[Frame]:
        for k in range(self._n):
            yield self.frame(k)

    # ------------------------------------------------------------------ pandas
    def contacts_dataframe(self, k: int):
        """Frame ``k``'s contacts as a pandas DataFrame (vector fields as ``<name>_x``, ``_y``, ``_z``)."""
        c = self.contacts(k)
        return _dataframe({name: getattr(c, name) for name in CONTACT_SPECS}, "contacts_dataframe")

    def particles_dataframe(self, k: int):
        """Frame ``k``'s active particles as a pandas DataFrame (orientation as ``orientation_x .. _w``)."""
        p = self.particles(k)
        return _dataframe({name: getattr(p, name) for name in PARTICLE_SPECS}, "particles_dataframe")

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        if self._f is not None:
            try:
                self._f.close()
            except Exception:  # noqa: BLE001 - closing a damaged file may complain; it is closed anyway
                pass
            self._f = None

    def __enter__(self) -> "Results":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Results({str(self.path)!r}, frames={getattr(self, '_n', 0)})"


def _dataframe(columns: Mapping[str, np.ndarray], what: str):
    try:
        import pandas as pd
    except ImportError as exc:
        raise ImportError(
            f"Results.{what}() needs pandas, which is not installed (pip install pandas); "
            "the arrays are available without it via Results.contacts(k) / Results.particles(k)"
        ) from exc
    out: dict[str, np.ndarray] = {}
    for name, arr in columns.items():
        if arr.ndim == 1:
            out[name] = arr
        else:
            for c, suffix in zip(range(arr.shape[1]), "xyzw"):
                out[f"{name}_{suffix}"] = arr[:, c]
    return pd.DataFrame(out)


def open_results(path: str | os.PathLike) -> Results:
    """Open a results folder (containing ``results.h5``) or the ``.h5`` file itself, read-only.

    SWMR (frames appended by the writer appear after ``Results.refresh()``) while a writer holds the folder's
    lock, plain otherwise. A truncated or corrupt file raises ``DamagedResultsError`` (an ``OSError``) naming
    it: the superblock's end-of-file address is checked against the file's size, then the frame index and the
    last frame of every dataset are read through their checksums. ``Results.verify()`` reads everything.
    """
    return Results(path)


def _probe_main(path: str, full: bool = False) -> int:
    """The child of ``probe_results``: 0 readable, 3 damaged (the reason on stdout), 4 not found."""
    try:
        with Results(path) as res:
            if full:
                res.verify(full=True)
    except DamagedResultsError as e:
        print(e.reason, flush=True)
        return 3
    except FileNotFoundError:
        return 4
    return 0


def probe_results(path: str | os.PathLike, *, full: bool = False, timeout: float | None = None) -> None:
    """Check ``path`` (a results folder or file) as ``open_results`` does, ``full``: every chunk as
    ``Results.verify()``, in a child process, so that neither a crash of the HDF5 library on corrupt bytes nor
    a read that never ends takes the caller with it. Raises ``FileNotFoundError`` or ``DamagedResultsError``
    (crash, ``timeout`` s passed: default 60 s, plus 1 s per 50 MB with ``full``, or damage found)."""
    import signal

    file = results_file(path)
    if not file.exists():
        raise FileNotFoundError(file)
    if timeout is None:
        timeout = 60.0 + (file.stat().st_size / 50e6 if full else 0.0)
    src = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    code = ("import sys; from tracdem.io.results import _probe_main; "
            "sys.exit(_probe_main(sys.argv[1], sys.argv[2] == 'full'))")
    try:
        proc = subprocess.run([sys.executable, "-c", code, str(file), "full" if full else "quick"],
                              capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        raise DamagedResultsError(file, f"reading it did not end within {timeout:.0f} s (HDF5 loops on its "
                                        f"bytes)") from None
    if proc.returncode == 3:
        lines = proc.stdout.strip().splitlines()
        raise DamagedResultsError(file, lines[-1] if lines else "damaged")
    if proc.returncode == 4:
        raise FileNotFoundError(file)
    if proc.returncode < 0:
        try:
            name = signal.Signals(-proc.returncode).name
        except ValueError:
            name = f"signal {-proc.returncode}"
        raise DamagedResultsError(file, f"the HDF5 library crashed reading it ({name}): its bytes are corrupt")
    # 0: readable; anything else is a failure of the check itself, not a verdict on the file


__all__ = [
    "CONTACT_SPECS", "DamagedResultsError", "FRAME_SPECS", "FolderLock", "LOCK_FILENAME", "OUTPUT_NAMES",
    "PARTICLE_SPECS", "Results", "ResultsFolderBusy", "ResultsFolderError", "ResultsFolderNotEmpty",
    "ResultsFormatWarning", "ResultsWriter", "acquire_folder_lock", "check_file_size", "check_results_folder",
    "clear_outputs", "earlier_outputs", "open_results", "prepare_results_folder", "probe_results", "results_file",
    "writer_holder", "writer_is_live",
]
