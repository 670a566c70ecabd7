"""A ``Scene`` and its run settings as scenario TOML text (``scene_to_toml``), which
``tracdem.io.scenario.parse_scenario`` loads back into an equal scene: the file a run started from Python writes
as ``scenario.toml``, so that ``tracdem resume DIR`` and ``Simulation.from_checkpoint(DIR)`` can rebuild it.

What is written (docs/scenario-reference.md has every key):
- ``[simulation]``: the run settings given (``run_settings`` collects them from a ``Simulation``), ``dt`` as a
  number, plus the scene's ``gravity`` and ``inertia_factor``.
- ``[[materials]]``, ``[contact.particle_particle]``, ``[contact.particle_wall]``, ``[[contact.pairs]]`` (by
  materials and/or body kinds) with their ``cohesion = { model = ... }`` sub-tables. Friction is written resolved
  (``friction_static = mu_s``, ``friction_kinetic = mu_k``); a Hertz-Mindlin set has no ``k_n``/``k_t``.
- ``[[shapes]]``: every polyhedron shape the particles or inlets use, as ``type = "vertices"`` with the points
  in the shape's *input frame* (``x_input = rotation.T @ x_body + centroid``, ``ConvexPolyhedron``), because
  that is the frame the loader builds a shape from and in which ``orientations`` are given. The points are
  recovered from the body-frame vertices and checked: the loader's ``ConvexPolyhedron.from_vertices`` of the
  written points must give the shape back bit for bit (vertices, faces, normals, offsets, volume, inertia,
  rotation, centroid). That holds for the built-in kinds and for shapes built from points with up to about 15
  significant digits (the recovered points are snapped to the nearest short decimals when that reproduces the
  shape). A shape built from arbitrary doubles, or from a point set with interior points, cannot be recovered
  exactly from what ``ConvexPolyhedron`` keeps; it is then written to within rounding (about 1e-16 of its
  size), with a comment saying so. Shapes are numbered by first use: particles in id order, then inlets (the
  loader's order); unused shapes are left out.
- ``[[particles]]``: the initial particles as explicit groups, one per run of consecutive particles of one kind,
  material and shape, so that particle ids are kept: ``positions``, ``radius`` (spheres: one number if all are
  equal, else one per particle), ``velocities`` and ``angular_velocities`` (left out when all +0.0),
  ``orientations`` (polyhedra: composed with the shape's principal-frame rotation as the loader undoes it).
- ``[[walls]]``: planes (a box was expanded into planes by the Scene) and polygons, with names and materials.
- ``[[inlets]]``: every field of ``Inlet``, a polyhedron inlet naming its shape.

Floats are written with ``repr()`` (the shortest text that reads back to the same double), so every array reads
back bit for bit, with two exceptions the loader's own arithmetic makes: it normalises quaternions and plane
normals again (already unit vectors can move by an ulp; Scene.add_polyhedra normalises once more), and a shape
with a principal-frame rotation other than the identity has its orientations composed with that rotation (an
ulp or two). Neither matters to a resumed run, which takes the state from the checkpoint; the shapes, radii,
materials and contact parameters, which it takes from the scene, are exact (shapes: see above).

TOML writing: Python's standard library reads TOML (``tomllib``) but does not write it, and neither ``tomli_w``
nor ``tomlkit`` is a dependency of tracdem (nor installed); the subset needed here (bare keys, strings, numbers,
booleans, arrays, inline tables, tables and arrays of tables, comments) is small, so it is written by hand below
rather than adding a dependency. ``tracdem.sweep.spec.toml_dumps`` (and the reproduce runner's) write a dict
the same way, but on one line per array (a scene's positions are one row a line here) and without comments, and
``tracdem.io`` does not depend on ``tracdem.sweep``, which builds on it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["RUN_KEYS", "NotResumableWarning", "run_scenario_text", "run_settings", "scene_to_toml", "shape_order",
           "shape_points"]

#: the ``[simulation]`` keys a run settings mapping may hold (``RunConfig``'s fields)
RUN_KEYS = ("end_time", "dt", "force_dt", "output_interval", "checkpoint_interval", "device", "vtk", "skin",
            "seed", "sort_every", "threads")

_WRAP = 8  # numbers per line of a long flat array


# ---- TOML values ------------------------------------------------------------------------------------------------
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _string(s: str) -> str:
    """A TOML basic string: quotation mark, backslash and control characters (but tab) escaped."""
    out = []
    for ch in str(s):
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _float(x: Any) -> str:
    v = float(x)
    if not math.isfinite(v):
        raise ValueError(f"cannot write {v!r} to a scenario file (it takes finite numbers only)")
    return repr(v)  # the shortest text that reads back to the same double: '0.1', '1e-05', '-0.0', '5000.0'


def _value(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return _float(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }" if v else "{}"
    raise TypeError(f"cannot write a {type(v).__name__} to TOML: {v!r}")


def _finite(a: Any) -> list:
    """``a`` as nested lists of Python floats, every one finite."""
    arr = np.asarray(a, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].ravel()[0]
        raise ValueError(f"cannot write {float(bad)!r} to a scenario file (it takes finite numbers only)")
    return arr.tolist()


def _rows(a: np.ndarray) -> str:
    """A 2-d float array as a TOML array of arrays, one row a line (a list's repr is TOML's array syntax, its
    floats written by ``repr``)."""
    return "[\n" + "".join(f"  {r!r},\n" for r in _finite(a)) + "]"


def _flat(a: np.ndarray) -> str:
    """A 1-d float array as a TOML array, ``_WRAP`` numbers a line."""
    vals = _finite(a)
    if len(vals) <= _WRAP:
        return repr(vals)
    lines = ["  " + repr(vals[k:k + _WRAP])[1:-1] + ",\n" for k in range(0, len(vals), _WRAP)]
    return "[\n" + "".join(lines) + "]"


class _Writer:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def table(self, header: str, *, array: bool = False, comment: str | None = None) -> None:
        if self.lines:
            self.lines.append("")
        if comment:
            self.lines.extend(f"# {c}" for c in comment.splitlines())
        self.lines.append(f"[[{header}]]" if array else f"[{header}]")

    def key(self, key: str, value: Any) -> None:
        self.lines.append(f"{key} = {value if isinstance(value, _Raw) else _value(value)}")

    def text(self) -> str:
        return "\n".join(self.lines) + "\n"


def _write_motion(w: "_Writer", m) -> None:
    """The ``[walls.motion]`` table of a wall's motion (``tracdem.walls.motion``)."""
    from tracdem.walls.motion import MOTIONS

    kind = next(k for k, c in MOTIONS.items() if isinstance(m, c))
    w.table("walls.motion")
    w.key("type", kind)
    for f in dataclasses.fields(m):
        v = getattr(m, f.name)
        if isinstance(v, (int, float)):
            w.key(f.name, float(v))
        else:
            a = np.asarray(v, dtype=np.float64)
            w.key(f.name, _Raw(_rows(a)) if a.ndim == 2 else [float(x) for x in a])


class _Raw(str):
    """Already TOML text (a multi-line array)."""


# ---- shapes -----------------------------------------------------------------------------------------------------
def shape_order(scene) -> list[int]:
    """The indices into ``scene.shapes`` of the shapes in use, in the order the scenario loader registers them:
    first use by the initial particles (in id order), then by the inlets. Shapes nothing uses are left out."""
    order: list[int] = []
    shape = np.asarray(scene.particle_shape)
    if shape.size:
        ids = shape[shape >= 0]
        if ids.size:
            _, first = np.unique(ids, return_index=True)
            order = [int(ids[k]) for k in sorted(first)]
    for inlet in scene.inlets:
        if inlet.shape is not None:
            k = next(j for j, s in enumerate(scene.shapes) if s is inlet.shape)
            if k not in order:
                order.append(k)
    return order


def _same_shape(a, b) -> bool:
    """Two ``ConvexPolyhedron``s are equal bit for bit."""
    if len(a.faces) != len(b.faces) or any(not np.array_equal(f, g) for f, g in zip(a.faces, b.faces)):
        return False
    for name in ("vertices", "face_normals", "face_offsets", "inertia", "rotation", "centroid"):
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        if x.shape != y.shape or x.tobytes() != y.tobytes():
            return False
    return (np.float64(a.volume).tobytes() == np.float64(b.volume).tobytes()
            and np.float64(a.bounding_radius).tobytes() == np.float64(b.bounding_radius).tobytes())


def _snapped(points: np.ndarray) -> list[np.ndarray]:
    """Candidates for the points a shape was built from: the points themselves, then the nearest decimals with
    15 down to 6 digits (relative to the shape's size, and relative to each number)."""
    scale = float(np.max(np.abs(points))) or 1.0
    e = math.floor(math.log10(scale))
    out = [points]
    flat = points.ravel().tolist()
    for d in range(15, 5, -1):
        n = max(0, d - 1 - e)
        out.append(np.array([float(f"{x:.{n}f}") for x in flat]).reshape(points.shape))
        out.append(np.array([float(f"{x:.{d}g}") for x in flat]).reshape(points.shape))
    return out


def shape_points(shape) -> tuple[np.ndarray, bool, Any]:
    """Points in ``shape``'s input frame whose convex hull is the shape: ``(points, exact, rebuilt)``.

    ``rebuilt`` is ``ConvexPolyhedron.from_vertices(points)``, what the loader makes of them; ``exact`` says it
    equals ``shape`` bit for bit (else the first candidate, the body-frame vertices mapped back to the input
    frame, is returned: equal to within rounding)."""
    from tracdem.shapes.polyhedron import ConvexPolyhedron

    points = np.asarray(shape.to_input_frame(shape.vertices), dtype=np.float64)
    first = None
    seen: set[bytes] = set()
    for cand in _snapped(points):
        key = cand.tobytes()
        if key in seen:
            continue
        seen.add(key)
        try:
            rebuilt = ConvexPolyhedron.from_vertices(cand)
        except ValueError:
            continue
        if first is None:
            first = (cand, rebuilt)
        if _same_shape(rebuilt, shape):
            return cand, True, rebuilt
    if first is None:  # cannot happen for a valid shape: its own vertices span a volume
        raise ValueError("the shape's vertices span no volume")
    return first[0], False, first[1]


def _file_orientations(q_world: np.ndarray, rebuilt) -> np.ndarray:
    """Quaternions to write for a group of polyhedra of the shape the loader rebuilds as ``rebuilt``: the loader
    composes the file's orientation with the shape's body-to-input rotation (``ParticlesSection.
    polyhedron_arrays``), so the file holds ``q_world * rotation`` (identity rotation: ``q_world`` itself); the
    sign is chosen so that the loader's quaternion has the sign of ``q_world``."""
    rot = np.asarray(rebuilt.rotation)
    q_world = np.asarray(q_world, dtype=np.float64)
    if np.array_equal(rot, np.eye(3)):
        return q_world
    from scipy.spatial.transform import Rotation

    q = (Rotation.from_quat(q_world) * Rotation.from_matrix(rot)).as_quat()
    back = (Rotation.from_quat(q) * Rotation.from_matrix(rot.T)).as_quat()
    flip = np.einsum("ij,ij->i", back, q_world) < 0.0
    q[flip] = -q[flip]
    return q


# ---- run settings -----------------------------------------------------------------------------------------------
def run_settings(sim, until: float, *, output_interval: float | None = None,
                 checkpoint_interval: float | None = None, vtk: bool = True) -> dict[str, Any]:
    """The ``[simulation]`` settings of ``sim.run(until, output_interval=..., checkpoint_interval=..., vtk=...)``
    (a ``tracdem.Simulation``): what ``scene_to_toml`` needs so that the written file runs, and resumes, as this
    run does. ``dt`` is the step in use (a number), ``force_dt`` is set where it exceeds the stability limit,
    ``skin``, ``seed``, ``sort_every`` and ``device`` are the simulation's; no ``output_interval`` means one
    frame at the start and one at the end (written as ``output_interval = until``)."""
    end = float(until)
    dt = float(sim.dt)
    limit = getattr(sim, "dt_limit", None)
    return {
        "end_time": end if end > 0.0 else dt,
        "dt": dt,
        "force_dt": bool(limit is not None and dt > float(limit)),
        "output_interval": float(output_interval) if output_interval else max(end, dt),
        "checkpoint_interval": None if checkpoint_interval is None else float(checkpoint_interval),
        "device": str(sim.device),
        "vtk": bool(vtk),
        "skin": float(sim.skin),
        "seed": int(sim.seed),
        "sort_every": int(sim.sort_every),
    }


class NotResumableWarning(UserWarning):
    """A run started from Python could not write its scene as ``scenario.toml``: it runs, but cannot be resumed
    from its results folder."""


def run_scenario_text(sim, until: float, *, output_interval: float | None = None,
                      checkpoint_interval: float | None = None, vtk: bool = True,
                      files: dict | None = None) -> str | None:
    """The scenario text ``Simulation.run`` writes for a run started from Python (``scene_to_toml`` of its scene
    with ``run_settings``), or None with a ``NotResumableWarning`` naming the problem where the scene cannot be
    written (the run goes on: the file only serves ``resume``). ``files`` receives the mesh files the text
    names (``scene_to_toml``), to be written next to it."""
    try:
        return scene_to_toml(sim.scene, run_settings(sim, until, output_interval=output_interval,
                                                     checkpoint_interval=checkpoint_interval, vtk=vtk),
                             files=files)
    except Exception as e:  # noqa: BLE001 (a side file: the run itself must not fail for it)
        import warnings

        warnings.warn(f"the scene cannot be written as a scenario file ({type(e).__name__}: {e}): the run goes "
                      f"on, but its results folder cannot be resumed", NotResumableWarning, stacklevel=3)
        return None


def _run_dict(run: Any) -> dict[str, Any]:
    if dataclasses.is_dataclass(run) and not isinstance(run, type):
        run = dataclasses.asdict(run)
    if not isinstance(run, Mapping):
        raise TypeError(f"run: expected a RunConfig or a mapping of its fields, got {type(run).__name__}")
    unknown = [k for k in run if k not in RUN_KEYS]
    if unknown:
        raise ValueError(f"run: unknown setting(s) {unknown}; known: {list(RUN_KEYS)}")
    for key in ("end_time", "output_interval"):
        if run.get(key) is None:
            raise ValueError(f"run: {key!r} is required (s)")
    return dict(run)


# ---- the scene --------------------------------------------------------------------------------------------------
def _contact_keys(w: _Writer, m) -> None:
    """The keys of one ``ContactModel`` (``[contact.particle_particle]`` and the like)."""
    w.key("model", str(m.model))
    if not m.law.needs_moduli:
        w.key("k_n", float(m.k_n))
        if m.k_t is not None:
            w.key("k_t", float(m.k_t))
    w.key("restitution", float(m.restitution))
    w.key("friction_static", float(m.mu_s))
    w.key("friction_kinetic", float(m.mu_k))
    w.key("rolling_friction", float(m.rolling_friction))
    w.key("tangential_damping", float(m.tangential_damping))
    w.key("area", str(m.area))
    if m.cohesion is not None:
        c = m.cohesion if isinstance(m.cohesion, Mapping) else m.cohesion.model_dump()
        w.key("cohesion", {k: v for k, v in c.items() if v is not None})


def _same_bits(a: Any, b: Any) -> bool:
    """Every entry of ``a`` equals ``b`` (broadcast) bit for bit (so -0.0 differs from +0.0)."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(np.broadcast_to(np.asarray(b, dtype=np.float64), a.shape))
    return a.tobytes() == b.tobytes()


def _zero(a: np.ndarray) -> bool:
    """Every entry is +0.0 (what the loader fills in when the key is left out)."""
    return _same_bits(a, 0.0)


def _obj_text(mesh) -> str:
    """A mesh as OBJ text with every coordinate written exactly (17 significant digits)."""
    lines = [f"# written by tracdem.io.scene_toml: {mesh.source}"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(mesh.vertices, dtype=np.float64).tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(mesh.triangles, dtype=np.int64).tolist()]
    return "\n".join(lines) + "\n"


def scene_to_toml(scene, run: Any, *, title: str = "", description: str = "", files: dict | None = None) -> str:
    """The scenario TOML text of ``scene`` (a ``tracdem.Scene``) with the run settings ``run`` (a ``RunConfig``
    or a mapping of its fields, ``end_time`` and ``output_interval`` required; ``run_settings`` makes one from
    a ``Simulation``). ``parse_scenario`` of the text gives back an equal scene (see the module docstring for
    what is exact). Raises ``ValueError`` for what a scenario file cannot hold (a non-finite number). A mesh wall
    is written as ``walls-k.obj`` (exact coordinates) into ``files`` (name -> text), which the caller writes next
    to the scenario; without ``files`` a mesh wall raises ``TypeError``."""
    from tracdem.scene.model import MeshWall, Plane, Polygon

    settings = _run_dict(run)
    w = _Writer()
    if title:
        w.key("title", str(title))
    w.key("description", str(description) if description else
          "written by tracdem.io.scene_toml.scene_to_toml from a Python Scene")

    w.table("simulation")
    for key in RUN_KEYS:
        v = settings.get(key)
        if v is None:
            continue
        if key == "dt" and isinstance(v, str):
            w.key(key, v)  # "auto"
        elif key in ("end_time", "dt", "output_interval", "checkpoint_interval", "skin"):
            w.key(key, float(v))
        elif key in ("seed", "sort_every", "threads"):
            w.key(key, int(v))
        elif key in ("force_dt", "vtk"):
            w.key(key, bool(v))
        else:
            w.key(key, str(v))
    w.key("gravity", [float(g) for g in scene.gravity])
    w.key("inertia_factor", float(scene.inertia_factor))

    for m in scene.materials:
        w.table("materials", array=True)
        w.key("name", m.name)
        w.key("density", float(m.density))
        if m.youngs_modulus is not None:
            w.key("youngs_modulus", float(m.youngs_modulus))
        if m.poisson_ratio is not None:
            w.key("poisson_ratio", float(m.poisson_ratio))

    wrote_contact = False
    for key in ("particle_particle", "particle_wall"):
        m = getattr(scene, key)
        if m is not None:
            w.table(f"contact.{key}")
            _contact_keys(w, m)
            wrote_contact = True
    for cp in scene.contact_pairs:
        w.table("contact.pairs", array=True)
        if cp.materials is not None:
            w.key("materials", [str(x) for x in cp.materials])
        if cp.shapes is not None:
            w.key("shapes", [str(x) for x in cp.shapes])
        _contact_keys(w, cp.model)
        wrote_contact = True
    if not wrote_contact:
        w.table("contact")  # required, even where the scene forms no contact

    order = shape_order(scene)
    names = {k: f"shape{j}" for j, k in enumerate(order)}
    rebuilt = {}
    for k in order:
        points, exact, rebuilt[k] = shape_points(scene.shapes[k])
        note = None if exact else (
            f"{names[k]}: the convex hull of these points equals the scene's shape to within rounding (about "
            f"1e-16 of its size), not bit for bit:\nthe points it was built from cannot be recovered exactly")
        w.table("shapes", array=True, comment=note)
        w.key("name", names[k])
        w.key("type", "vertices")
        w.key("vertices", _Raw(_rows(points)))

    n = scene.n_initial
    if n:
        pshape = np.asarray(scene.particle_shape, dtype=np.int64)
        pmat = np.asarray(scene.particle_material, dtype=np.int64)
        change = np.flatnonzero((np.diff(pshape) != 0) | (np.diff(pmat) != 0)) + 1
        bounds = np.concatenate([[0], change, [n]])
        for a, b in zip(bounds[:-1], bounds[1:]):
            w.table("particles", array=True)
            w.key("material", scene.materials[int(pmat[a])].name)
            sh = int(pshape[a])
            if sh >= 0:
                w.key("shape", names[sh])
            w.key("positions", _Raw(_rows(scene.positions[a:b])))
            if sh < 0:
                r = np.asarray(scene.radii[a:b], dtype=np.float64)
                w.key("radius", float(r[0]) if _same_bits(r, r[0]) else _Raw(_flat(r)))
            else:
                q = np.asarray(scene.orientations[a:b], dtype=np.float64)
                identity = np.array_equal(rebuilt[sh].rotation, np.eye(3)) and _same_bits(q, [0.0, 0.0, 0.0, 1.0])
                if not identity:
                    w.key("orientations", _Raw(_rows(_file_orientations(q, rebuilt[sh]))))
            for key, arr in (("velocities", scene.velocities), ("angular_velocities", scene.angular_velocities)):
                v = np.asarray(arr[a:b], dtype=np.float64)
                if not _zero(v):
                    w.key(key, _Raw(_rows(v)))

    for k, wall in enumerate(scene.walls):
        w.table("walls", array=True)
        if isinstance(wall, Plane):
            w.key("type", "plane")
            w.key("point", [float(x) for x in wall.point])
            w.key("normal", [float(x) for x in wall.normal])
        elif isinstance(wall, Polygon):
            w.key("type", "polygon")
            w.key("vertices", _Raw(_rows(np.asarray(wall.vertices, dtype=np.float64))))
        elif isinstance(wall, MeshWall) and files is not None:
            name = f"walls-{k}.obj"
            files[name] = _obj_text(wall.mesh)
            w.key("type", "mesh")
            w.key("file", name)
            if wall.mesh.two_sided:
                w.key("two_sided", True)
            w.key("curvature", float(wall.curvature))
        else:
            raise TypeError(f"walls[{k}]: cannot write a {type(wall).__name__} wall")
        if wall.name:
            w.key("name", str(wall.name))
        if wall.material is not None:
            w.key("material", str(wall.material))
        if getattr(wall, "motion", None) is not None:
            _write_motion(w, wall.motion)

    for inlet in scene.inlets:
        w.table("inlets", array=True)
        w.key("lo", [float(x) for x in inlet.lo])
        w.key("hi", [float(x) for x in inlet.hi])
        w.key("velocity", [float(x) for x in inlet.velocity])
        w.key("rate", float(inlet.rate))
        w.key("total", int(inlet.total))
        if inlet.shape is not None:
            k = next(j for j, s in enumerate(scene.shapes) if s is inlet.shape)
            w.key("shape", names[k])
        elif isinstance(inlet.radius, (tuple, list, np.ndarray)):
            w.key("radius", [float(x) for x in inlet.radius])
        else:
            w.key("radius", float(inlet.radius))
        w.key("random_orientation", bool(inlet.random_orientation))
        w.key("material", str(inlet.material))
        w.key("start", float(inlet.start))
        w.key("seed", int(inlet.seed))
    return w.text()
