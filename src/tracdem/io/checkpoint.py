"""Checkpoint files: the complete restartable state as named numpy arrays plus scalar attributes, in HDF5.

Layout::

    /                  attrs: the caller's attrs (str / int / float / bool), e.g. step, time, dt, scenario hash
    /arrays            attrs: format="tracdem.checkpoint", format_version=1
    /arrays/<name>     one dataset per array, stored with its exact dtype and shape (contiguous, no filters);
                       names may contain "/" (nested groups)

Every array reads back bit-exactly (dtype, byte order and shape preserved; 0-d and empty arrays included).
Writing is atomic: the file is written to ``path.with_suffix(".tmp")``, fsynced, and moved onto ``path`` with
``os.replace``, so ``path`` is always either the previous complete checkpoint or the new complete one.

Which scenario a checkpoint belongs to: ``scene_checkpoint_attrs(scene)`` gives the root attrs
``scene_digest`` (sha256 of ``scene_digest``'s summary), ``scene_summary`` (that summary, JSON) and
``scene_digest_version``; ``check_checkpoint(scene, attrs)`` refuses a checkpoint of another scenario with a
``ScenarioError("checkpoint", ...)`` naming what differs ("capacity 60 vs 120",
"contact.particle_particle.friction_static 0.5 vs 0.3"), and loads one without a digest (written before digests
existed) with an ``UncheckedCheckpointWarning``.

The digest covers the scene's physics, what a resumed run takes from the scene rather than from the checkpoint:
materials, contact sets (every parameter, cohesion included), walls (not their names), the polyhedron shapes in
use, the particle count and capacity, each initial particle's radius, material and shape, the inlets, gravity
and the inertia factor. Not covered: the initial positions, velocities and orientations (the checkpoint holds
the state) and the run settings (end time, intervals, device; dt, skin and seed come from the checkpoint).
Numbers enter exactly (``repr``), except those a scene rebuilt from its scenario text may reproduce only to
rounding: plane normals (the loader normalises them), and the shapes and polyhedron radii (a shape built from
arbitrary points is written to within rounding, ``tracdem.io.scene_toml``), which enter rounded to 1e-10 of
their scale. Shapes are numbered by first use (particles, then inlets), as the scenario loader numbers them.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from tracdem.core.errors import TracdemError

FORMAT_NAME = "tracdem.checkpoint"
FORMAT_VERSION = 1

#: version of the scene summary behind ``scene_digest``; a checkpoint of another version is loaded unchecked
SCENE_DIGEST_VERSION = 1

__all__ = ["SCENE_DIGEST_VERSION", "UncheckedCheckpointWarning", "check_checkpoint", "read_checkpoint",
           "scene_checkpoint_attrs", "scene_digest", "write_checkpoint"]


def _attr(key: str, value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return np.bool_(value)
    if isinstance(value, (int, np.integer)):
        return np.int64(value)
    if isinstance(value, (float, np.floating)):
        return np.float64(value)
    if isinstance(value, str):
        return value
    raise TypeError(f"checkpoint attribute {key!r}: expected str, int, float or bool, got {type(value).__name__}")


def _py(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


#: errno values of a full disk or an exhausted quota
NO_SPACE = frozenset({errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)})


def out_of_space(e: BaseException | None) -> bool:
    """Whether ``e`` (or what caused it) is a write that failed for want of space; h5py reports HDF5's failed
    writes as an ``OSError`` with the C errno only in its text ("... errno = 28, error message = ...")."""
    for _ in range(10):
        if e is None:
            return False
        if isinstance(e, OSError):
            text = str(e)
            if e.errno in NO_SPACE or "No space left on device" in text or "Disk quota exceeded" in text \
                    or "errno = 28" in text:
                return True
        e = e.__cause__ or e.__context__
    return False


class OutputSpaceError(TracdemError, OSError):
    """A run's outputs could not be written for want of space (ENOSPC, EDQUOT). Like ``ScenarioError``:
    ``field`` names the results folder and ``message`` says what stopped and what was kept; ``str(e)`` is
    ``"field: message"`` (the CLI prints ``error: field: message`` and exits 2)."""

    def __init__(self, folder: str | os.PathLike, message: str):
        self.field = str(folder)
        self.message = message
        OSError.__init__(self, errno.ENOSPC, message)

    def __str__(self) -> str:
        return f"{self.field}: {self.message}"


def write_checkpoint(path: str | os.PathLike, arrays: Mapping[str, np.ndarray], attrs: Mapping[str, Any]) -> Path:
    """Write ``arrays`` and ``attrs`` to ``path`` atomically (temp file, fsync, ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    if tmp == path:
        tmp = path.with_name(path.name + ".tmp")
    try:
        with h5py.File(tmp, "w") as f:
            for key, value in attrs.items():
                f.attrs[key] = _attr(key, value)
            group = f.create_group("arrays")
            group.attrs["format"] = FORMAT_NAME
            group.attrs["format_version"] = FORMAT_VERSION
            for name, arr in arrays.items():
                a = np.asarray(arr)
                if a.dtype.kind not in "biufc":
                    raise TypeError(f"checkpoint array {name!r}: unsupported dtype {a.dtype}")
                group.create_dataset(name, data=a, dtype=a.dtype)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException as e:
        tmp.unlink(missing_ok=True)
        if out_of_space(e) and not isinstance(e, OutputSpaceError):
            kept = (f"the previous {path.name} is kept, complete" if path.exists()
                    else f"no {path.name} was written")
            raise OutputSpaceError(path.parent, f"no space left on the device (or in the quota) to write "
                                                f"{path.name}: {kept} (the partial {tmp.name} was removed)") from e
        raise
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass
    return path


def read_checkpoint(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a checkpoint: ``(arrays, attrs)``, arrays bit-exact, attrs as plain Python values.

    A truncated or corrupt file raises ``tracdem.io.results.DamagedResultsError`` (an ``OSError``) naming it.
    """
    from tracdem.io.results import DamagedResultsError, _damage_reason, check_file_size

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(path)
    check_file_size(path)
    arrays: dict[str, np.ndarray] = {}
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise DamagedResultsError(path, _damage_reason(e)) from None
    with f:
        if "arrays" not in f or f["arrays"].attrs.get("format") != FORMAT_NAME:
            raise ValueError(f"{path} is not a tracdem checkpoint")
        try:
            attrs = {k: _py(v) for k, v in f.attrs.items()}

            def visit(name: str, obj: Any) -> None:
                if isinstance(obj, h5py.Dataset):
                    data = obj[()]
                    arrays[name] = np.asarray(data, dtype=obj.dtype).reshape(obj.shape)

            f["arrays"].visititems(visit)
        except (OSError, KeyError, RuntimeError) as e:
            raise DamagedResultsError(path, _damage_reason(e)) from None
    return arrays, attrs


# ---- which scenario a checkpoint belongs to ---------------------------------------------------------------------
class UncheckedCheckpointWarning(UserWarning):
    """A checkpoint holds no scenario digest (written before digests existed, or by another digest version): it
    is loaded without checking that it belongs to the scenario."""


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _canonical(obj: Any) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("utf-8")


def _array_sha(a: Any, dtype: Any) -> str:
    return _sha(np.ascontiguousarray(np.asarray(a), dtype=dtype).tobytes())


def _near(x: Any, scale: float = 1.0) -> str:
    """``x`` rounded to 1e-10 of ``scale`` (-0.0 and +0.0 alike): for numbers a rebuilt scene gives to rounding."""
    return f"{round(float(x) / scale, 10) + 0.0:.10f}"


def _sig(x: Any) -> str:
    """``x`` to ten significant digits."""
    return f"{float(x) + 0.0:.9e}"


def _num(x: Any) -> float | None:
    return None if x is None else float(x)


def _contact_summary(prefix: str, m: Any) -> dict[str, Any]:
    out: dict[str, Any] = {f"{prefix}.model": str(m.model)}
    moduli = m.law.needs_moduli
    out[f"{prefix}.k_n"] = None if moduli else float(m.k_n)
    out[f"{prefix}.k_t"] = None if moduli else float(m.kt)
    out[f"{prefix}.restitution"] = float(m.restitution)
    out[f"{prefix}.friction_static"] = float(m.mu_s)
    out[f"{prefix}.friction_kinetic"] = float(m.mu_k)
    out[f"{prefix}.rolling_friction"] = float(m.rolling_friction)
    out[f"{prefix}.tangential_damping"] = float(m.tangential_damping)
    out[f"{prefix}.area"] = str(m.area)
    c = m.cohesion
    if c is None:
        out[f"{prefix}.cohesion"] = None
    else:
        c = c if isinstance(c, Mapping) else c.model_dump()
        for key, value in c.items():
            out[f"{prefix}.cohesion.{key}"] = value if isinstance(value, (str, bool)) or value is None \
                else float(value)
    return out


def scene_digest(scene: Any) -> tuple[str, dict[str, Any]]:
    """The digest of a ``Scene``'s physics (hex sha256) and the summary it is the hash of: a flat dict of the
    main quantities by dotted name (``capacity``, ``materials.<name>.density``,
    ``contact.particle_particle.friction_static``, ``walls``...) plus ``digest.<section>`` hashes of the walls,
    shapes, initial particles and inlets (see the module docstring for what is covered)."""
    from tracdem.io.scene_toml import shape_order
    from tracdem.scene.model import Plane

    order = shape_order(scene)
    canon = {k: j for j, k in enumerate(order)}
    summary: dict[str, Any] = {"capacity": int(scene.capacity), "particles": int(scene.n_initial),
                               "materials": len(scene.materials)}
    for m in scene.materials:
        summary[f"materials.{m.name}.density"] = float(m.density)
        summary[f"materials.{m.name}.youngs_modulus"] = _num(m.youngs_modulus)
        summary[f"materials.{m.name}.poisson_ratio"] = _num(m.poisson_ratio)
    summary["gravity"] = [float(g) for g in scene.gravity]
    summary["inertia_factor"] = float(scene.inertia_factor)
    for key in ("particle_particle", "particle_wall"):
        m = getattr(scene, key)
        if m is None:
            summary[f"contact.{key}"] = None
        else:
            summary.update(_contact_summary(f"contact.{key}", m))
    summary["contact.pairs"] = len(scene.contact_pairs)
    for k, cp in enumerate(scene.contact_pairs):
        prefix = f"contact.pairs[{k}]"
        summary[f"{prefix}.materials"] = None if cp.materials is None else [str(x) for x in cp.materials]
        summary[f"{prefix}.shapes"] = None if cp.shapes is None else [str(x) for x in cp.shapes]
        summary.update(_contact_summary(prefix, cp.model))
    summary["walls"] = len(scene.walls)
    summary["shapes"] = len(order)
    summary["inlets"] = len(scene.inlets)

    walls = []
    for w in scene.walls:
        if isinstance(w, Plane):
            n = np.asarray(w.normal, dtype=np.float64)
            n = n / np.linalg.norm(n)
            walls.append({"type": "plane", "point": [float(x) for x in w.point], "normal": [_near(x) for x in n],
                          "material": w.material})
        elif hasattr(w, "mesh"):
            from tracdem.walls.mesh import mesh_fingerprint

            walls.append({"type": "mesh", "mesh": mesh_fingerprint(w.mesh), "two_sided": bool(w.mesh.two_sided),
                          "curvature": float(w.curvature), "material": w.material})
        else:
            walls.append({"type": "polygon", "vertices": np.asarray(w.vertices, dtype=np.float64).tolist(),
                          "material": w.material})
        m = getattr(w, "motion", None)
        if m is not None:  # the motion decides the walls' poses at every later step
            import dataclasses

            walls[-1]["motion"] = {"type": type(m).__name__, **{
                f.name: np.asarray(getattr(m, f.name), dtype=np.float64).tolist() for f in dataclasses.fields(m)}}
    shapes = []
    for k in order:
        sh = scene.shapes[k]
        r = float(sh.bounding_radius)
        shapes.append({"vertices": int(sh.n_vertices), "faces": int(sh.n_faces),
                       "points": [[_near(x, r) for x in v] for v in np.asarray(sh.vertices).tolist()],
                       "volume": _sig(sh.volume), "inertia": [_sig(x) for x in sh.inertia],
                       "bounding_radius": _sig(r)})
    pshape = np.asarray(scene.particle_shape, dtype=np.int64)
    radii = np.where(pshape < 0, np.asarray(scene.radii, dtype=np.float64), 0.0)  # polyhedra: from the shape
    lut = np.full(len(scene.shapes) + 1, -1, dtype=np.int64)  # scene index -> loader index; -1 (spheres) -> -1
    for k, j in canon.items():
        lut[k] = j
    particles = {"n": int(scene.n_initial), "radius": _array_sha(radii, "<f8"),
                 "material": _array_sha(scene.particle_material, "<i4"),
                 "shape": _array_sha(lut[pshape], "<i4")}
    inlets = []
    for i in scene.inlets:
        entry = {"lo": [float(x) for x in i.lo], "hi": [float(x) for x in i.hi],
                 "velocity": [float(x) for x in i.velocity], "rate": float(i.rate), "total": int(i.total),
                 "material": str(i.material), "start": float(i.start), "seed": int(i.seed)}
        if i.shape is None:
            entry["radius"] = [float(x) for x in i.radius_range()]
        else:
            entry["shape"] = canon[next(j for j, s in enumerate(scene.shapes) if s is i.shape)]
            entry["random_orientation"] = bool(i.random_orientation)
        inlets.append(entry)
    for name, section in (("walls", walls), ("shapes", shapes), ("particles", particles), ("inlets", inlets)):
        summary[f"digest.{name}"] = _sha(_canonical(section))[:16]
    summary = json.loads(json.dumps(summary))  # as it reads back from the checkpoint (tuples become lists)
    return _sha(_canonical(summary)), summary


def scene_checkpoint_attrs(scene: Any) -> dict[str, Any]:
    """The checkpoint attrs that say which scenario it belongs to: ``scene_digest``, ``scene_summary`` (JSON)
    and ``scene_digest_version``."""
    digest, summary = scene_digest(scene)
    return {"scene_digest": digest, "scene_summary": json.dumps(summary),
            "scene_digest_version": SCENE_DIGEST_VERSION}


_SECTIONS = {
    "digest.walls": "the walls (their points, normals, vertices or materials)",
    "digest.shapes": "the polyhedron shapes (their vertices, volume or inertia)",
    "digest.particles": "the initial particles (their radii, materials or shapes)",
    "digest.inlets": "the inlets (their boxes, rates, totals, radii, shapes, materials, velocities, start times "
                     "or seeds)",
}


def _show(v: Any) -> str:
    if v is None:
        return "none"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_show(x) for x in v) + "]"
    return str(v)


def _differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """``key old vs new`` for each entry that differs, in the order of ``new`` (then keys only in ``old``)."""
    out, changed_sections = [], []
    for key in list(new) + [k for k in old if k not in new]:
        a, b = old.get(key), new.get(key)
        if a == b and (key in old) == (key in new):
            continue
        if key in _SECTIONS:
            changed_sections.append(_SECTIONS[key])
            continue
        out.append(f"{key} {_show(a)} vs {_show(b)}")
    if changed_sections:
        out.append("differences in " + ", ".join(changed_sections))
    return out


def check_checkpoint(scene: Any, attrs: Mapping[str, Any], *, arrays: Mapping[str, np.ndarray] | None = None,
                     source: str | os.PathLike | None = None) -> None:
    """Refuse a checkpoint (its ``attrs``, as ``read_checkpoint`` gives them) that another scenario wrote:
    ``ScenarioError("checkpoint", ...)`` naming each main quantity that differs (checkpoint vs ``scene``).

    A checkpoint without a digest (or of another digest version) is loaded with an
    ``UncheckedCheckpointWarning``; with ``arrays`` given, its particle arrays must still have the scene's
    capacity. ``source`` names the file in the messages."""
    from tracdem.core.errors import ScenarioError

    where = str(source) if source is not None else "the checkpoint"
    stored = attrs.get("scene_digest")
    if stored is None or attrs.get("scene_digest_version") != SCENE_DIGEST_VERSION:
        why = ("holds no scenario digest (it was written before checkpoints recorded one)" if stored is None else
               f"has a scenario digest of version {attrs.get('scene_digest_version')!r}, not "
               f"{SCENE_DIGEST_VERSION}")
        warnings.warn(f"{where} {why}: it is loaded without checking that it belongs to this scenario",
                      UncheckedCheckpointWarning, stacklevel=2)
        n = next((np.asarray(arrays[k]).shape[0] for k in ("active", "pos") if arrays is not None and k in arrays),
                 None)
        if n is not None and int(n) != int(scene.capacity):
            raise ScenarioError("checkpoint", f"{where} belongs to another scenario: it holds {int(n):,} "
                                f"particle slots, this scenario's capacity is {int(scene.capacity):,} (initial "
                                f"particles plus every inlet's total); resume with the scenario the run was "
                                f"started with")
        return
    digest, summary = scene_digest(scene)
    if digest == stored:
        return
    try:
        old = json.loads(attrs.get("scene_summary") or "{}")
    except (TypeError, ValueError):
        old = {}
    diffs = _differences(old, summary) if isinstance(old, dict) and old else []
    shown = "; ".join(diffs[:8]) + (f"; and {len(diffs) - 8} more" if len(diffs) > 8 else "")
    what = (f"checkpoint vs this scenario: {shown}" if diffs else
            "its scenario digest differs and it holds no summary to say where")
    raise ScenarioError("checkpoint", f"{where} belongs to another scenario ({what}); resume with the scenario "
                        f"the run was started with (the results folder's scenario.toml as the run wrote it), or "
                        f"start a new run")
