"""Scenario files: TOML, validated in full before anything runs, then turned into a ``Scene`` and a ``RunConfig``.

A scenario file holds everything a run needs: the run settings (``[simulation]``), the materials, the two
contact parameter sets, the polyhedron shapes (``[[shapes]]``), the initial particles (explicit spheres or
polyhedra, or a lattice of them), the walls and the inlets. The
reference of every key, with units, defaults and allowed ranges, is ``docs/scenario-reference.md``; the
pydantic models below are its source (each ``Field`` description ends with the SI unit in brackets).

Loading runs in three stages, each raising ``ScenarioError`` (a ``ScenarioFileError``) naming the field:
1. TOML syntax (``tomllib``): the error names the line and column.
2. Schema (pydantic v2, strict types, unknown keys forbidden everywhere): every problem is collected, the first
   one is ``field``/message and ``problems`` lists them all. Fields are dotted paths with list indices as in
   the file: ``walls[2].normal``, ``contact.particle_wall.restitution``. An unknown key names the nearest
   valid key ("did you mean 'restitution'?"); a range error names the limit and the unit.
3. The ``Scene`` API, which repeats its own checks (polygon planarity and convexity, inlet geometry); its field
   names are mapped back to the file's (the scene numbers walls after expanding boxes into planes).

Conventions (tested in ``tests/io/test_scenario.py``):
- SI units everywhere; gravity defaults to -9.81 m/s^2 along y (y up, as in the paper's frames).
- Plane normals are normalised on loading (any non-zero length is accepted).
- A lattice group is a simple cubic lattice of spheres, spacing ``s`` centre to centre (``s >= 2 r``), filling
  the box ``[lo, hi]`` so that every sphere, jitter included, lies inside it; the lattice is centred in the
  box. ``jitter`` moves each centre by a uniform random amount in ``[-a, a]`` per axis with
  ``a = jitter (s - 2 r) / 2``, so two spheres never overlap. Its generator is seeded with
  ``(simulation.seed, lattice.seed, group index)``; an inlet's generator likewise combines ``simulation.seed``,
  its own ``seed`` and its index (the simulation does that).
- ``friction_static`` and ``friction_kinetic``: where only one is given, the other takes its value (the paper
  gives only kinetic coefficients for particle pairs; docs/physics.md, "Parameters").
- Polyhedra: a particle group with ``shape = "<name>"`` makes convex polyhedra of that ``[[shapes]]`` entry
  (``Scene.add_polyhedra``); ``positions`` are centroids, the bounding radius comes from the shape (``radius`` is
  refused). ``orientations`` (quaternions [x, y, z, w], normalised on loading) rotate the shape *as given in the
  file* about its centroid; the loader composes them with the shape's principal-frame rotation (identity for the
  built-in kinds, which are built in their principal frame). ``random_orientation`` draws uniform rotations
  from a generator seeded with ``(simulation.seed, a fixed stream tag, group index)``. A lattice of a shape uses
  the bounding radius ``r_b`` in place of ``r`` (``s >= 2 r_b``), so any orientation fits without overlap.
  A ``file`` shape's path is relative to the scenario file (to the working directory for text).
- Contact parameters: ``[contact.particle_particle]`` and ``[contact.particle_wall]`` are the defaults;
  ``[[contact.pairs]]`` entries name two materials and/or two body kinds ("sphere", "polyhedron", "wall") and
  take precedence (``Scene.contact_for``: the most specific set whose law serves the pair type). Walls may have
  a ``material``. Spheres and polyhedra mix freely; which laws serve which pair type comes from the law registry
  (``tracdem.laws.registry``). The rules are ``Scene.validate``'s, with its fields mapped to the file's.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import tomllib
import types
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union, get_args, get_origin

import numpy as np
from pydantic import BaseModel, Field, ValidationError, field_validator, model_validator
from pydantic.fields import FieldInfo

from tracdem.core.errors import ScenarioError
from tracdem.core.schema import Section as _Section
from tracdem.core.schema import Vec3, documented
from tracdem.laws.registry import COHESION_LAWS, NORMAL
from tracdem.scene.model import ContactModel, Inlet, Scene

__all__ = [
    "BYTES_PER_PARTICLE",
    "MAX_LISTED",
    "MAX_NESTING",
    "RunConfig",
    "Scenario",
    "ScenarioFile",
    "ScenarioFileError",
    "lattice_counts",
    "lattice_positions",
    "load_scenario",
    "parse_scenario",
    "random_quaternions",
]


# ---- errors -----------------------------------------------------------------------------------------------------
class ScenarioFileError(ScenarioError):
    """A scenario file is invalid. ``field``/message is the first problem; ``problems`` lists every
    ``(field, message)`` found; ``source`` names the file; ``line``/``column`` are set for TOML syntax errors."""

    def __init__(self, problems: list[tuple[str, str]], *, source: str = "<string>",
                 line: int | None = None, column: int | None = None):
        field, message = problems[0]
        super().__init__(field, message)
        self.message = message
        self.problems = list(problems)
        self.source = source
        self.line = line
        self.column = column
        if len(problems) > 1:
            more = "".join(f"\n  also {f}: {m}" for f, m in problems[1:])
            self.args = (f"{field}: {message}{more}",)


class _FieldProblem(ValueError):
    """Raised inside validators: ``field`` is the path below the validated model (a key or a tuple of keys)."""

    def __init__(self, field: str | tuple | None, message: str):
        super().__init__(message)
        self.field = () if field is None else ((field,) if isinstance(field, (str, int)) else tuple(field))
        self.message = message


# ---- schema -----------------------------------------------------------------------------------------------------
_f = documented


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _positive_radius(v: Any, where: tuple) -> float:
    if not _number(v):
        raise _FieldProblem(where, f"expected a number (m), got {_show(v)}")
    if not math.isfinite(v) or v <= 0.0:
        raise _FieldProblem(where, f"must be > 0 m, got {_show(v)}")
    return float(v)


#: seeds are 64-bit (signed, as HDF5 stores them and numpy's generators take them)
SEED_LIMIT = 2**63


def _seed(v: int) -> int:
    if v >= SEED_LIMIT:
        raise _FieldProblem(None, f"must be a whole number 0 <= seed < 2**63 = {SEED_LIMIT} (a 64-bit seed), "
                                  f"got {v}")
    return v


class SimulationSection(_Section):
    """``[simulation]``: how long, how finely and where to run, and what to write."""

    end_time: float = _f(unit="s", doc="simulated time at which the run stops", gt=0)
    dt: float | Literal["auto"] = _f(
        "auto", unit="s", doc="time step, or \"auto\" to let the simulation choose a stable one")
    force_dt: bool = _f(False, unit="-", doc="run with dt even where it exceeds the stability estimate")
    output_interval: float = _f(unit="s", doc="simulated time between output frames", gt=0)
    checkpoint_interval: float | None = _f(
        None, unit="s", doc="simulated time between checkpoints (default: every output frame)", gt=0)
    device: str = _f("cpu", unit="-", doc="Warp device: \"cpu\", \"cuda\" or \"cuda:N\"")
    vtk: bool = _f(True, unit="-", doc="also write VTK/PVD files for ParaView")
    skin: float | None = _f(None, unit="m", doc="neighbour-list skin (default: chosen automatically)", gt=0)
    seed: int = _f(0, unit="-", doc="base seed of every random generator (lattice jitter, inlets)", ge=0)
    sort_every: int | None = _f(
        None, unit="-", doc="steps between reorderings of the particles in memory by grid cell, at a list rebuild "
                            "(0 = never; default: every 1000 steps from 16,384 particles up)", ge=0)
    threads: int | None = _f(
        None, unit="-", doc="CPU threads the step's kernels are split over (default: $TRACDEM_THREADS, else the "
                            "cores this process may use); results do not depend on it", ge=1)
    gravity: Vec3 = _f([0.0, -9.81, 0.0], unit="m/s^2", doc="gravitational acceleration")
    inertia_factor: float = _f(
        1.0, unit="-", doc="factor on every polyhedron's principal moments (the paper's modified inertia tensor; "
                           "1 = exact)", gt=0)

    @field_validator("dt", mode="before")
    @classmethod
    def _dt(cls, v: Any) -> Any:
        if v == "auto" and isinstance(v, str):
            return v
        if not _number(v):
            raise _FieldProblem(None, f"expected a number (s) or \"auto\", got {_show(v)}")
        if not math.isfinite(v) or v <= 0.0:
            raise _FieldProblem(None, f"must be > 0 s or \"auto\", got {_show(v)}")
        return float(v)

    @field_validator("seed", mode="after")
    @classmethod
    def _seed_range(cls, v: int) -> int:
        return _seed(v)

    @field_validator("sort_every", mode="after")
    @classmethod
    def _sort_every_range(cls, v: int | None) -> int | None:
        if v is not None and v >= SEED_LIMIT:
            raise _FieldProblem(None, f"must be < 2**63 steps (0 = never), got {v}")
        return v

    @field_validator("device", mode="after")
    @classmethod
    def _device(cls, v: str) -> str:
        if not re.fullmatch(r"cpu|cuda(:\d+)?", v):
            raise _FieldProblem(None, f"must be \"cpu\", \"cuda\" or \"cuda:N\", got {v!r}")
        return v


class MaterialSection(_Section):
    """``[[materials]]``: one particle material."""

    name: str = _f(unit="-", doc="name that particles and inlets refer to", min_length=1)
    density: float = _f(unit="kg/m^3", doc="density", gt=0)
    youngs_modulus: float | None = _f(None, unit="Pa", doc="Young's modulus E (Hertz-Mindlin only)", gt=0)
    poisson_ratio: float | None = _f(None, unit="-", doc="Poisson's ratio nu (Hertz-Mindlin only)", gt=-1, lt=0.5)


def _cohesion_type() -> Any:
    """The ``cohesion = { model = ... }`` sub-table: a union over the registry's cohesion laws' schemas, told
    apart by ``model``."""
    schemas = tuple(law.schema for law in COHESION_LAWS)
    if not schemas:
        return None
    if len(schemas) == 1:
        return schemas[0]
    return Annotated[Union[schemas], Field(discriminator="model")]


_COHESION = _cohesion_type()


class ContactSection(_Section):
    """``[contact.particle_particle]`` / ``[contact.particle_wall]``: the fields of ``ContactModel``."""

    model: Literal[tuple(NORMAL)] = _f(  # type: ignore[valid-type]
        "linear", unit="-",
        doc="spheres: \"linear\" spring-dashpot (k_n, k_t) or \"hertz\" Hertz-Mindlin (materials' E, nu); "
            "polyhedra: \"volume\" (F_n = k_n V, k_n = k_v in N/m^3), \"depth\" (F_n = k_n V / A, N/m) or "
            "\"energy\" (potential W = k_v V^2 / (2 A_ref), k_n = k_v in N/m^3)")
    k_n: float | None = _f(None, unit="N/m or N/m^3",
                           doc="normal stiffness (required by every model but hertz; N/m^3 for volume)", gt=0)
    k_t: float | None = _f(None, unit="N/m or N/m^3",
                           doc="tangential stiffness (default k_n; N/m^3 for volume)", ge=0)
    restitution: float = _f(1.0, unit="-", doc="coefficient of restitution e in (0, 1]; 1 = undamped", gt=0, le=1)
    friction_static: float | None = _f(
        None, unit="-", doc="static Coulomb coefficient mu_s (default friction_kinetic, else 0)", ge=0)
    friction_kinetic: float | None = _f(
        None, unit="-", doc="kinetic Coulomb coefficient mu_k <= mu_s (default friction_static)", ge=0)
    rolling_friction: float = _f(0.0, unit="-", doc="rolling resistance coefficient mu_r", ge=0)
    tangential_damping: float = _f(0.5, unit="-", doc="c_t / c_n of the linear law", ge=0)
    area: Literal["geometric", "hertz"] = _f(
        "geometric", unit="-", doc="contact area: \"geometric\" (surface intersection) or \"hertz\" (a^2 = R* d)")
    cohesion: Optional[_COHESION] = _f(  # type: ignore[valid-type]
        None, unit="-", doc="a cohesion law and its parameters, e.g. { model = \"sjkr\", ... } (the cohesion "
                            "laws' tables below); none by default")

    @model_validator(mode="after")
    def _consistent(self) -> "ContactSection":
        if self.model != "hertz" and self.k_n is None:
            unit = "k_v in N/m^3" if self.model in ("volume", "energy") else "N/m"
            raise _FieldProblem("k_n", f"required value is missing (normal stiffness, {unit}, "
                                       f"for model = {self.model!r})")
        if self.model == "hertz":
            for key in ("k_n", "k_t"):
                if getattr(self, key) is not None:
                    raise _FieldProblem(key, "is not used by model = 'hertz' (it takes E and nu from the "
                                             "materials); remove it")
        if (self.friction_static is not None and self.friction_kinetic is not None
                and self.friction_kinetic > self.friction_static):
            raise _FieldProblem("friction_kinetic", f"must be <= friction_static = {self.friction_static:g}, "
                                                    f"got {self.friction_kinetic:g}")
        return self

    def to_model(self) -> ContactModel:
        mu_s = self.friction_static if self.friction_static is not None else self.friction_kinetic
        return ContactModel(
            model=self.model,
            k_n=0.0 if self.k_n is None else self.k_n,
            k_t=self.k_t,
            restitution=self.restitution,
            friction_static=0.0 if mu_s is None else mu_s,
            friction_kinetic=self.friction_kinetic,
            rolling_friction=self.rolling_friction,
            tangential_damping=self.tangential_damping,
            area=self.area,
            cohesion=self.cohesion,
        )


class ContactPairSection(ContactSection):
    """``[[contact.pairs]]``: a parameter set (the keys of ``[contact.particle_particle]``) for the contacts of
    two named materials and/or two body kinds, over the defaults (``Scene.contact_for`` gives the rule)."""

    materials: list[str] | None = _f(
        None, unit="-", doc="two material names (a wall's material counts), e.g. [\"glass\", \"steel\"]; "
                            "default: any", min_length=2, max_length=2)
    shapes: list[Literal["sphere", "polyhedron", "wall"]] | None = _f(
        None, unit="-", doc="two body kinds, e.g. [\"sphere\", \"polyhedron\"]; default: any", min_length=2,
        max_length=2)

    @model_validator(mode="after")
    def _names_something(self) -> "ContactPairSection":
        if self.materials is None and self.shapes is None:
            raise _FieldProblem("materials", "name the materials or the shapes the set is for (the defaults "
                                             "are [contact.particle_particle] and [contact.particle_wall])")
        return self


class ContactTables(_Section):
    """``[contact]``: the default parameter set of particle-particle and of particle-wall contacts, and sets for
    named material pairs or body kinds (``[[contact.pairs]]``)."""

    particle_particle: ContactSection | None = _f(
        None, unit="-", doc="default parameters of particle-particle contacts (required unless [[contact.pairs]] "
                            "cover every pair the scene forms)")
    particle_wall: ContactSection | None = _f(
        None, unit="-", doc="default parameters of particle-wall contacts (required when there are walls, unless "
                            "[[contact.pairs]] cover them)")
    pairs: list[ContactPairSection] = _f(
        [], unit="-", doc="parameter sets for named material pairs and/or body kinds, over the defaults")


class LatticeSection(_Section):
    """``lattice = {...}`` of a particle group: a simple cubic lattice filling a box."""

    lo: Vec3 = _f(unit="m", doc="lower corner of the box the spheres fill")
    hi: Vec3 = _f(unit="m", doc="upper corner of the box the spheres fill")
    spacing: float = _f(unit="m", doc="centre-to-centre distance, >= the diameter", gt=0)
    jitter: float = _f(0.0, unit="-", doc="random displacement per axis as a fraction of half the gap", ge=0, le=1)
    seed: int = _f(0, unit="-", doc="jitter seed, combined with simulation.seed and the group index", ge=0)

    @field_validator("seed", mode="after")
    @classmethod
    def _seed_range(cls, v: int) -> int:
        return _seed(v)

    @model_validator(mode="after")
    def _box(self) -> "LatticeSection":
        if any(h <= lo for lo, h in zip(self.lo, self.hi)):
            raise _FieldProblem("hi", f"must exceed lo = {self.lo} in every axis, got {self.hi}")
        return self


class _ShapeBase(_Section):
    name: str = _f(unit="-", doc="name that particles refer to (shape = \"...\"), unique", min_length=1)

    def _positive(self, *keys: str) -> None:
        for key in keys:
            v = getattr(self, key)
            values = v if isinstance(v, list) else [v]
            for k, x in enumerate(values):
                if not x > 0.0:
                    raise _FieldProblem((key, k) if isinstance(v, list) else key, f"must be > 0 m, got {_show(x)}")

    def build(self, base: Path):  # -> ConvexPolyhedron
        raise NotImplementedError


class CubeShape(_ShapeBase):
    """``type = "cube"``: a cube of edge ``side``, faces normal to x, y, z."""

    type: Literal["cube"] = _f(unit="-", doc="shape kind: \"cube\"")
    side: float = _f(unit="m", doc="edge length", gt=0)

    def build(self, base: Path):
        from tracdem.shapes.polyhedron import ConvexPolyhedron
        return ConvexPolyhedron.cube(self.side)


class CuboidShape(_ShapeBase):
    """``type = "cuboid"``: a box with edges ``size = [a, b, c]`` along x, y, z."""

    type: Literal["cuboid"] = _f(unit="-", doc="shape kind: \"cuboid\"")
    size: Vec3 = _f(unit="m", doc="edge lengths [a, b, c] along x, y, z (each > 0)")

    @model_validator(mode="after")
    def _sizes(self) -> "CuboidShape":
        self._positive("size")
        return self

    def build(self, base: Path):
        from tracdem.shapes.polyhedron import ConvexPolyhedron
        return ConvexPolyhedron.cuboid(*self.size)


class TetrahedronShape(_ShapeBase):
    """``type = "tetrahedron"``: a regular tetrahedron of edge ``edge``."""

    type: Literal["tetrahedron"] = _f(unit="-", doc="shape kind: \"tetrahedron\"")
    edge: float = _f(unit="m", doc="edge length", gt=0)

    def build(self, base: Path):
        from tracdem.shapes.polyhedron import ConvexPolyhedron
        return ConvexPolyhedron.tetrahedron(self.edge)


class OctahedronShape(_ShapeBase):
    """``type = "octahedron"``: a regular octahedron of edge ``edge``, vertices on the axes."""

    type: Literal["octahedron"] = _f(unit="-", doc="shape kind: \"octahedron\"")
    edge: float = _f(unit="m", doc="edge length", gt=0)

    def build(self, base: Path):
        from tracdem.shapes.polyhedron import ConvexPolyhedron
        return ConvexPolyhedron.octahedron(self.edge)


class PrismShape(_ShapeBase):
    """``type = "prism"``: a right prism over a regular triangle or hexagon, axis along z."""

    type: Literal["prism"] = _f(unit="-", doc="shape kind: \"prism\"")
    sides: Literal[3, 6] = _f(unit="-", doc="sides of the regular polygon: 3 (triangular) or 6 (hexagonal)")
    circumradius: float = _f(unit="m", doc="circumradius of the polygon (a vertex on +x)", gt=0)
    height: float = _f(unit="m", doc="length along z", gt=0)

    def build(self, base: Path):
        from tracdem.shapes.polyhedron import ConvexPolyhedron
        return ConvexPolyhedron.prism(self.sides, self.circumradius, self.height)


class VerticesShape(_ShapeBase):
    """``type = "vertices"``: the convex hull of a point set."""

    type: Literal["vertices"] = _f(unit="-", doc="shape kind: \"vertices\"")
    vertices: list[Vec3] = _f(unit="m", doc="four or more points [[x, y, z], ...], not all in one plane; the "
                                            "shape is their convex hull", min_length=4)

    def build(self, base: Path):
        from tracdem.shapes.polyhedron import ConvexPolyhedron
        return ConvexPolyhedron.from_vertices(self.vertices)


class FileShape(_ShapeBase):
    """``type = "file"``: the convex hull of the vertices of an OBJ or STL mesh."""

    type: Literal["file"] = _f(unit="-", doc="shape kind: \"file\"")
    path: str = _f(unit="-", doc="OBJ or STL file, relative to the scenario file", min_length=1)
    scale: float = _f(1.0, unit="-", doc="factor from the file's length unit to m (1e-3 for mm)", gt=0)

    @field_validator("path", mode="after")
    @classmethod
    def _suffix(cls, v: str) -> str:
        if Path(v).suffix.lower() not in (".obj", ".stl"):
            raise _FieldProblem(None, f"must name an .obj or .stl file, got {v!r}")
        return v

    def resolve(self, base: Path) -> Path:
        p = Path(self.path)
        return p if p.is_absolute() else base / p

    def build(self, base: Path):
        from tracdem.shapes.polyhedron import ConvexPolyhedron
        path = self.resolve(base)
        if not path.is_file():
            raise _FieldProblem("path", f"no such file: {str(path)!r}")
        return ConvexPolyhedron.load(path, scale=self.scale)


Shape = Annotated[Union[CubeShape, CuboidShape, TetrahedronShape, OctahedronShape, PrismShape, VerticesShape,
                        FileShape], Field(discriminator="type")]
Quat4 = Annotated[list[float], Field(min_length=4, max_length=4)]

# random orientations: a stream of its own, keyed by simulation.seed and the group index
_ORIENTATION_STREAM = 0x6F7269


def random_quaternions(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` unit quaternions (x, y, z, w) uniformly distributed over the rotations (normalised 4-d Gaussians)."""
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


class ParticlesSection(_Section):
    """``[[particles]]``: a group of initial particles, either explicit (``positions``) or a ``lattice``: spheres
    (``radius``) or convex polyhedra of one of the ``[[shapes]]`` (``shape``)."""

    material: str = _f(unit="-", doc="name of one of the [[materials]]")
    shape: str | None = _f(None, unit="-", doc="name of one of the [[shapes]] (polyhedra; default: spheres)")
    radius: float | list[float] | None = _f(
        None, unit="m", doc="radius of every sphere, or one per position (> 0); not with shape")
    positions: list[Vec3] | None = _f(
        None, unit="m", doc="sphere centres or polyhedron centroids [[x, y, z], ...]")
    orientations: list[Quat4] | None = _f(
        None, unit="-", doc="quaternions [x, y, z, w], one per position (shape only; normalised on loading)")
    random_orientation: bool = _f(False, unit="-", doc="uniformly random orientations, seeded by simulation.seed "
                                                       "and the group index (shape only)")
    velocities: list[Vec3] | None = _f(None, unit="m/s", doc="initial velocities, one per position (default 0)")
    angular_velocities: list[Vec3] | None = _f(
        None, unit="rad/s", doc="initial angular velocities, one per position (default 0)")
    lattice: LatticeSection | None = _f(None, unit="-", doc="a simple cubic lattice instead of positions")

    @field_validator("radius", mode="before")
    @classmethod
    def _radius(cls, v: Any) -> Any:
        if v is None:
            return v
        if isinstance(v, list):
            if not v:
                raise _FieldProblem(None, "expected a number or a non-empty array of numbers (m)")
            return [_positive_radius(r, (k,)) for k, r in enumerate(v)]
        return _positive_radius(v, ())

    @field_validator("orientations", mode="after")
    @classmethod
    def _unit(cls, v: list[list[float]] | None) -> list[list[float]] | None:
        if v is None:
            return v
        out = []
        for k, q in enumerate(v):
            norm = math.sqrt(sum(x * x for x in q))
            if not norm > 0.0:
                raise _FieldProblem(k, "must not be zero (a quaternion [x, y, z, w])")
            out.append([x / norm for x in q])
        return out

    @model_validator(mode="after")
    def _layout(self) -> "ParticlesSection":
        if (self.positions is None) == (self.lattice is None):
            raise _FieldProblem(None, "give either positions = [[x, y, z], ...] or lattice = {lo, hi, spacing}")
        if self.shape is not None:
            return self._polyhedra()
        if self.radius is None:
            raise _FieldProblem("radius", "required value is missing (radius of every sphere, m; or give "
                                          "shape = \"<name of a [[shapes]] entry>\" for polyhedra)")
        for key in ("orientations", "random_orientation"):
            if getattr(self, key):
                raise _FieldProblem(key, "is only available for polyhedra (give shape = \"...\"); spheres have no "
                                         "orientation to set")
        if self.lattice is not None:
            if isinstance(self.radius, list):
                raise _FieldProblem("radius", "a lattice takes a single radius (a number, m)")
            for key in ("velocities", "angular_velocities"):
                if getattr(self, key) is not None:
                    raise _FieldProblem(key, "is only available with explicit positions")
            if self.lattice.spacing < 2.0 * self.radius:
                raise _FieldProblem(("lattice", "spacing"),
                                    f"must be >= the diameter 2 r = {2.0 * self.radius:g} m, "
                                    f"got {self.lattice.spacing:g}")
            if _lattice_size(self.lattice.lo, self.lattice.hi, self.radius, self.lattice.spacing,
                             self.lattice.jitter) == 0:
                raise _FieldProblem(("lattice", "hi"), "the box holds no sphere of this radius (lo..hi is "
                                                       "narrower than a diameter in some axis)")
            return self
        n = len(self.positions)
        if n == 0:
            raise _FieldProblem("positions", "must list at least one [x, y, z]")
        if isinstance(self.radius, list) and len(self.radius) != n:
            raise _FieldProblem("radius", f"has {len(self.radius)} entries for {n} positions")
        for key in ("velocities", "angular_velocities"):
            v = getattr(self, key)
            if v is not None and len(v) != n:
                raise _FieldProblem(key, f"has {len(v)} entries for {n} positions")
        return self

    def _polyhedra(self) -> "ParticlesSection":
        """The checks of a polyhedron group that need no shape (the lattice spacing is checked on building)."""
        if self.radius is not None:
            raise _FieldProblem("radius", f"is not allowed with shape = {self.shape!r} (the bounding radius comes "
                                          f"from the shape); remove it")
        if self.orientations is not None and self.random_orientation:
            raise _FieldProblem("random_orientation", "give either orientations or random_orientation = true")
        if self.lattice is not None:
            for key in ("velocities", "angular_velocities", "orientations"):
                if getattr(self, key) is not None:
                    raise _FieldProblem(key, "is only available with explicit positions")
            return self
        n = len(self.positions)
        if n == 0:
            raise _FieldProblem("positions", "must list at least one [x, y, z]")
        for key in ("orientations", "velocities", "angular_velocities"):
            v = getattr(self, key)
            if v is not None and len(v) != n:
                raise _FieldProblem(key, f"has {len(v)} entries for {n} positions")
        return self

    def polyhedron_arrays(self, shape, base_seed: int, index: int) -> tuple[np.ndarray, np.ndarray | None]:
        """Centroids (n, 3) m and orientations (n, 4) (x, y, z, w) or None (identity) of a polyhedron group of
        ``shape`` (a ``ConvexPolyhedron``; ``index`` in the file seeds the jitter and the random orientations).

        Orientations rotate the shape as it was given (its input frame, about its centroid) into the world; they
        are composed here with the shape's principal-frame rotation, which ``Scene.add_polyhedra`` expects.
        """
        r_b = float(shape.bounding_radius)
        if self.lattice is None:
            p = np.asarray(self.positions, dtype=np.float64).reshape(-1, 3)
        else:
            lat = self.lattice
            if lat.spacing < 2.0 * r_b:
                raise _FieldProblem(("lattice", "spacing"),
                                    f"must be >= the bounding diameter of shape {self.shape!r}, "
                                    f"2 r_b = {2.0 * r_b:g} m, got {lat.spacing:g}")
            if _lattice_size(lat.lo, lat.hi, r_b, lat.spacing, lat.jitter) == 0:
                raise _FieldProblem(("lattice", "hi"), f"the box holds no particle of shape {self.shape!r} "
                                                       f"(lo..hi is narrower than its bounding diameter "
                                                       f"{2.0 * r_b:g} m in some axis)")
            rng = np.random.default_rng([base_seed, lat.seed, index])
            p = lattice_positions(lat.lo, lat.hi, radius=r_b, spacing=lat.spacing, jitter=lat.jitter, rng=rng)
        if self.random_orientation:
            q = random_quaternions(p.shape[0], np.random.default_rng([base_seed, _ORIENTATION_STREAM, index]))
        elif self.orientations is not None:
            q = np.asarray(self.orientations, dtype=np.float64)
        else:
            q = None
        if not np.array_equal(shape.rotation, np.eye(3)):
            from scipy.spatial.transform import Rotation

            body_to_input = Rotation.from_matrix(np.asarray(shape.rotation).T)
            q = ((Rotation.from_quat(q) if q is not None else Rotation.identity(p.shape[0]))
                 * body_to_input).as_quat()
        return p, q

    def sphere_arrays(self, base_seed: int, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Centres (n, 3) m and radii (n,) m of this group (``index`` in the file; seeds the jitter)."""
        if self.lattice is None:
            p = np.asarray(self.positions, dtype=np.float64).reshape(-1, 3)
            return p, np.broadcast_to(np.asarray(self.radius, dtype=np.float64), (p.shape[0],)).copy()
        lat = self.lattice
        rng = np.random.default_rng([base_seed, lat.seed, index])
        p = lattice_positions(lat.lo, lat.hi, radius=self.radius, spacing=lat.spacing, jitter=lat.jitter, rng=rng)
        return p, np.full(p.shape[0], float(self.radius))


_WALL_MATERIAL = ("a material name: the wall's contacts take the parameters of that material pair "
                  "([[contact.pairs]]; Hertz-Mindlin: its E and nu); default: none, a rigid wall with "
                  "[contact.particle_wall]")


class LinearMotion(_Section):
    """``type = "linear"``: translation at a constant velocity (a conveyor, a piston)."""

    type: Literal["linear"] = _f(unit="-", doc="motion kind: \"linear\"")
    velocity: Vec3 = _f(unit="m/s", doc="velocity of the wall")

    def build(self):
        from tracdem.walls.motion import Linear
        return Linear(self.velocity)


class RotationMotion(_Section):
    """``type = "rotation"``: rotation at a constant angular velocity about a fixed axis (a drum)."""

    type: Literal["rotation"] = _f(unit="-", doc="motion kind: \"rotation\"")
    point: Vec3 = _f(unit="m", doc="a point of the axis")
    axis: Vec3 = _f(unit="-", doc="direction of the axis (right-handed rotation about it)")
    omega: float = _f(unit="rad/s", doc="angular velocity (rpm x 2 pi / 60)")

    def build(self):
        from tracdem.walls.motion import Rotation
        return Rotation(self.point, self.axis, self.omega)


class SinusoidMotion(_Section):
    """``type = "sinusoid"``: u(t) = amplitude (sin(2 pi frequency t + phase) - sin(phase)) (a vibrating plate)."""

    type: Literal["sinusoid"] = _f(unit="-", doc="motion kind: \"sinusoid\"")
    amplitude: Vec3 = _f(unit="m", doc="amplitude vector of the displacement")
    frequency: float = _f(unit="Hz", doc="frequency", gt=0)
    phase: float = _f(0.0, unit="rad", doc="phase at t = 0")

    def build(self):
        from tracdem.walls.motion import Sinusoid
        return Sinusoid(self.amplitude, self.frequency, self.phase)


class TableMotion(_Section):
    """``type = "table"``: displacement linear between the rows of a time table (a gate that opens at t = 1 s)."""

    type: Literal["table"] = _f(unit="-", doc="motion kind: \"table\"")
    times: list[float] = _f(unit="s", doc="increasing times", min_length=1)
    displacements: list[Vec3] = _f(unit="m", doc="the displacement at each time (before the first: the first; "
                                                 "after the last: the last)", min_length=1)

    def build(self):
        from tracdem.walls.motion import Table
        return Table(self.times, self.displacements)


WallMotion = Annotated[Union[LinearMotion, RotationMotion, SinusoidMotion, TableMotion], Field(discriminator="type")]
_MOTION_DOC = "prescribed motion ([walls.motion], type linear / rotation / sinusoid / table); default: fixed"


class PlaneWall(_Section):
    """``type = "plane"``: an infinite rigid plane; particles live on the side ``normal`` points to."""

    type: Literal["plane"] = _f(unit="-", doc="wall kind: \"plane\"")
    point: Vec3 = _f(unit="m", doc="a point of the plane")
    normal: Vec3 = _f(unit="-", doc="normal pointing into the particles' side (normalised on loading)")
    name: str = _f("", unit="-", doc="label in the results (default walls[k])")
    material: str | None = _f(None, unit="-", doc=_WALL_MATERIAL)
    motion: WallMotion | None = _f(None, unit="-", doc=_MOTION_DOC + " (a plane cannot rotate)")

    @model_validator(mode="after")
    def _nonzero(self) -> "PlaneWall":
        if math.hypot(*self.normal) == 0.0:
            raise _FieldProblem("normal", "must not be zero")
        return self


class PolygonWall(_Section):
    """``type = "polygon"``: a finite, planar, convex, two-sided polygon."""

    type: Literal["polygon"] = _f(unit="-", doc="wall kind: \"polygon\"")
    vertices: list[Vec3] = _f(unit="m", doc="three or more vertices in order around the polygon", min_length=3)
    name: str = _f("", unit="-", doc="label in the results (default walls[k])")
    material: str | None = _f(None, unit="-", doc=_WALL_MATERIAL)
    motion: WallMotion | None = _f(None, unit="-", doc=_MOTION_DOC)


class MeshWallSection(_Section):
    """``type = "mesh"``: a triangle mesh from an STL (binary or ASCII) or OBJ file; one-sided (the triangles'
    normals point to the particles' side) unless ``two_sided``."""

    type: Literal["mesh"] = _f(unit="-", doc="wall kind: \"mesh\"")
    file: str = _f(unit="-", doc="STL or OBJ file, relative to the scenario file", min_length=1)
    scale: float = _f(1.0, unit="-", doc="factor from the file's length unit to m (0.001 for mm)", gt=0)
    rotate: Vec3 = _f([0.0, 0.0, 0.0], unit="deg", doc="rotation about x, then y, then z (after scaling)")
    translate: Vec3 = _f([0.0, 0.0, 0.0], unit="m", doc="translation (after scaling and rotating)")
    two_sided: bool = _f(False, unit="-", doc="particles may touch both sides (a thin plate); else the solid lies "
                                              "behind the normals")
    curvature: float = _f(0.25, unit="deg", doc="neighbouring triangles bent by less than this are one smooth "
                                                "surface (one contact per particle), as LIGGGHTS' curvature",
                          ge=0, lt=90)
    name: str = _f("", unit="-", doc="label in the results (default walls[k])")
    material: str | None = _f(None, unit="-", doc=_WALL_MATERIAL)
    motion: WallMotion | None = _f(None, unit="-", doc=_MOTION_DOC)


class BoxWall(_Section):
    """``type = "box"``: a rectangular container of infinite planes with inward normals."""

    type: Literal["box"] = _f(unit="-", doc="wall kind: \"box\"")
    lo: Vec3 = _f(unit="m", doc="lower corner")
    hi: Vec3 = _f(unit="m", doc="upper corner")
    open_top: bool = _f(True, unit="-", doc="leave out the plane at hi along the up axis")
    up: Literal["x", "y", "z"] = _f("y", unit="-", doc="axis of the open top")
    name: str = _f("box", unit="-", doc="label prefix of its planes in the results")
    material: str | None = _f(None, unit="-", doc=_WALL_MATERIAL)

    @model_validator(mode="after")
    def _box(self) -> "BoxWall":
        if any(h <= lo for lo, h in zip(self.lo, self.hi)):
            raise _FieldProblem("hi", f"must exceed lo = {self.lo} in every axis, got {self.hi}")
        return self


Wall = Annotated[Union[PlaneWall, PolygonWall, BoxWall, MeshWallSection], Field(discriminator="type")]


class InletSection(_Section):
    """``[[inlets]]``: a box that inserts particles at random non-overlapping positions at a steady rate
    (spheres of ``radius``, or polyhedra of ``shape`` with random orientations)."""

    lo: Vec3 = _f(unit="m", doc="lower corner of the insertion box")
    hi: Vec3 = _f(unit="m", doc="upper corner of the insertion box")
    velocity: Vec3 = _f([0.0, 0.0, 0.0], unit="m/s", doc="initial velocity of inserted spheres")
    rate: float = _f(unit="1/s", doc="spheres inserted per second", gt=0)
    total: int = _f(unit="-", doc="how many spheres in all", ge=0)
    radius: float | list[float] | None = _f(None, unit="m", doc="sphere radius, or [min, max] drawn uniformly "
                                            "(spheres only: required without shape)")
    shape: str | None = _f(None, unit="-", doc="name of one of the [[shapes]]: the inlet inserts polyhedra")
    random_orientation: bool = _f(True, unit="-", doc="polyhedra get uniformly random orientations (seeded)")
    material: str = _f(unit="-", doc="name of one of the [[materials]]")
    start: float = _f(0.0, unit="s", doc="time of the first insertion", ge=0)
    seed: int = _f(0, unit="-", doc="generator seed, combined with simulation.seed and the inlet index", ge=0)

    @field_validator("seed", mode="after")
    @classmethod
    def _seed_range(cls, v: int) -> int:
        return _seed(v)

    @field_validator("radius", mode="before")
    @classmethod
    def _radius(cls, v: Any) -> Any:
        if v is None:
            return v
        if isinstance(v, list):
            if len(v) != 2:
                raise _FieldProblem(None, f"expected a number or [min, max] (m), got {len(v)} entries")
            r = [_positive_radius(x, (k,)) for k, x in enumerate(v)]
            if r[1] < r[0]:
                raise _FieldProblem(None, f"range must be [min, max] with min <= max, got {v}")
            return r
        return _positive_radius(v, ())

    @model_validator(mode="after")
    def _box(self) -> "InletSection":
        if self.shape is None and self.radius is None:
            raise _FieldProblem("radius", "required value is missing (or give shape = a [[shapes]] name)")
        if self.shape is not None and self.radius is not None:
            raise _FieldProblem("radius", "not allowed with shape (the bounding radius comes from the shape)")
        if any(h <= lo for lo, h in zip(self.lo, self.hi)):
            raise _FieldProblem("hi", f"must exceed lo = {self.lo} in every axis, got {self.hi}")
        return self


class ScenarioFile(_Section):
    """The whole file. Only ``simulation``, ``materials`` and ``contact.particle_particle`` are required."""

    title: str = _f("", unit="-", doc="one-line title")
    description: str = _f("", unit="-", doc="free text")
    simulation: SimulationSection = _f(unit="-", doc="run settings")
    materials: list[MaterialSection] = _f(unit="-", doc="particle materials", min_length=1)
    contact: ContactTables = _f(unit="-", doc="contact parameter sets")
    shapes: list[Shape] = _f([], unit="-", doc="convex polyhedron shapes that particle groups refer to")
    particles: list[ParticlesSection] = _f([], unit="-", doc="initial particle groups (spheres or polyhedra)")
    walls: list[Wall] = _f([], unit="-", doc="rigid walls")
    inlets: list[InletSection] = _f([], unit="-", doc="particle inlets (spheres or polyhedra)")

    @model_validator(mode="after")
    def _cross(self) -> "ScenarioFile":
        names = [m.name for m in self.materials]
        for k, name in enumerate(names):
            if name in names[:k]:
                raise _FieldProblem(("materials", k, "name"), f"duplicate material name {name!r}")
        for table in ("particles", "inlets"):
            for k, entry in enumerate(getattr(self, table)):
                if entry.material not in names:
                    raise _FieldProblem((table, k, "material"),
                                        f"unknown material {entry.material!r}{_suggest(entry.material, names)}")
        shapes = [sh.name for sh in self.shapes]
        for k, name in enumerate(shapes):
            if name in shapes[:k]:  # the union's tag in the loc, as pydantic puts it
                raise _FieldProblem(("shapes", k, self.shapes[k].type, "name"), f"duplicate shape name {name!r}")
        for k, p in enumerate(self.particles):
            if p.shape is not None and p.shape not in shapes:
                known = (f"known: {', '.join(repr(n) for n in shapes)}" if shapes
                         else "the file defines no [[shapes]]")
                close = difflib.get_close_matches(p.shape, shapes, n=1, cutoff=0.6)
                raise _FieldProblem(("particles", k, "shape"), f"unknown shape {p.shape!r} ({known})"
                                    + (f"; did you mean {close[0]!r}?" if close else ""))
        if not self.particles and not any(i.total for i in self.inlets):
            raise _FieldProblem("particles", "the scenario has no particles and no inlet that inserts any")
        for k, w in enumerate(self.walls):
            if w.material is not None and w.material not in names:
                raise _FieldProblem(("walls", k, w.type, "material"),
                                    f"unknown material {w.material!r}{_suggest(w.material, names)}")
        for k, pair in enumerate(self.contact.pairs):
            for m in pair.materials or []:
                if m not in names:
                    raise _FieldProblem(("contact", "pairs", k, "materials"),
                                        f"unknown material {m!r}{_suggest(m, names)}")
        return self


def _lattice_axes(lo, hi, radius: float, spacing: float, jitter: float = 0.0) -> np.ndarray:
    """Spheres per axis of the lattice filling ``[lo, hi]``, as floats (any size, no integer overflow)."""
    with np.errstate(over="ignore", invalid="ignore"):  # a box of 1e308 m: inf spheres, refused as such
        room = np.asarray(hi, float) - np.asarray(lo, float) - 2.0 * radius - jitter * (spacing - 2.0 * radius)
        return np.where(room >= -1e-12 * spacing, np.floor(room / spacing + 1e-9) + 1.0, 0.0)


def _lattice_size(lo, hi, radius: float, spacing: float, jitter: float = 0.0) -> float:
    """Spheres in the lattice filling ``[lo, hi]``, as a float (a box of 1e7 spacings a side holds 1e21)."""
    return float(np.prod(_lattice_axes(lo, hi, radius, spacing, jitter)))


def lattice_counts(lo, hi, radius: float, spacing: float, jitter: float = 0.0) -> np.ndarray:
    """Spheres per axis of the lattice filling ``[lo, hi]`` (see the module docstring); int64, each at most 2**62
    (the loader refuses any lattice that large, naming the memory it would need, before asking)."""
    return np.minimum(_lattice_axes(lo, hi, radius, spacing, jitter), 2.0**62).astype(np.int64)


def lattice_positions(lo, hi, *, radius: float, spacing: float, jitter: float = 0.0,
                      rng: np.random.Generator | None = None) -> np.ndarray:
    """Centres (n, 3) m of a simple cubic lattice of spheres filling the box ``[lo, hi]``, x fastest.

    The lattice is centred in the box; ``jitter`` in [0, 1] displaces each centre per axis uniformly in
    ``[-a, a]``, ``a = jitter (spacing - 2 radius) / 2``, which keeps every sphere inside the box and apart
    from its neighbours.
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    counts = lattice_counts(lo, hi, radius, spacing, jitter)
    if counts.prod() == 0:
        return np.zeros((0, 3))
    span = (counts - 1) * spacing
    first = 0.5 * (lo + hi) - 0.5 * span
    axes = [first[a] + spacing * np.arange(counts[a]) for a in range(3)]
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    p = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    a = 0.5 * jitter * (spacing - 2.0 * radius)
    if a > 0.0:
        rng = np.random.default_rng(0) if rng is None else rng
        p = p + rng.uniform(-a, a, size=p.shape)
    return p


# ---- run settings and the loaded scenario -----------------------------------------------------------------------
@dataclass
class RunConfig:
    """Run settings of a scenario (``[simulation]``), SI units.

    end_time: s; dt: s or "auto"; force_dt: run above the stability estimate; output_interval: s;
    checkpoint_interval: s, None = every output frame; device: Warp device; vtk: write VTK/PVD too;
    skin: neighbour-list skin in m, None = automatic; seed: base random seed; sort_every: steps between
    reorderings in memory, None = automatic (``Simulation``); threads: CPU threads, None = the default
    (``tracdem.engine.threads``).
    """

    end_time: float
    dt: float | Literal["auto"] = "auto"
    force_dt: bool = False
    output_interval: float = 0.0
    checkpoint_interval: float | None = None
    device: str = "cpu"
    vtk: bool = True
    skin: float | None = None
    seed: int = 0
    sort_every: int | None = None
    threads: int | None = None

    @property
    def checkpoint_every(self) -> float:
        """The checkpoint interval in s, with the default (every output frame) resolved."""
        return self.output_interval if self.checkpoint_interval is None else self.checkpoint_interval

    def replace(self, **changes) -> "RunConfig":
        return dataclasses.replace(self, **changes)


@dataclass
class Scenario:
    """A loaded scenario: the ``Scene`` to simulate, the run settings, and the file's text and path."""

    scene: Scene
    run: RunConfig
    text: str
    path: Path | None = None
    title: str = ""
    description: str = ""
    data: ScenarioFile | None = None  # the validated file, for introspection
    shapes: dict[str, Any] = dataclasses.field(default_factory=dict)  # [[shapes]] by name: ConvexPolyhedron


# ---- checked on the text, before tomllib parses it ------------------------------------------------------------
#: arrays and inline tables may nest at most this deep, and a dotted key or a table name have at most this many
#: parts: tomllib recurses once per level (a RecursionError far down) and takes time quadratic in a key's parts
MAX_NESTING = 64
#: entries one array of a scenario file may list (positions, radii, velocities, ...): tomllib takes ~45 us per
#: [x, y, z] (over a minute for a million), so a longer array is refused on the text, before parsing
MAX_LISTED = 1_000_000
#: keys of a particle group that list one entry per particle
_PER_PARTICLE = ("positions", "radius", "velocities", "angular_velocities", "orientations")

_BASIC_BODY = re.compile(r'(?:[^"\\\n]|\\.)*')
_KEY_BEFORE = re.compile(rb"([A-Za-z0-9_-]+)[ \t]*=[ \t]*$")
_HEADER = re.compile(rb"^[ \t]*(\[\[?)[ \t]*([A-Za-z0-9_\-. \t]*?)[ \t]*\]", re.M)


def _code_only(text: str) -> str:
    """``text`` without its strings and comments (their newlines kept, so that lines keep their numbers)."""
    out: list[str] = []
    pos, n = 0, len(text)
    nxt = {c: -1 for c in "\"'#"}  # the next of each character at or after pos (-1: not searched yet)
    while True:
        for c, at in nxt.items():
            if 0 <= at < pos or at == -1:
                at = text.find(c, pos)
                nxt[c] = n if at < 0 else at
        i = min(nxt.values())
        if i >= n:
            out.append(text[pos:])
            return "".join(out)
        out.append(text[pos:i])
        tok = text[i:i + 3] if text[i:i + 3] in ('"""', "'''") else text[i]
        if tok == "#":
            j = text.find("\n", i)
            j = n if j < 0 else j
        elif tok == "'":
            j, nl = text.find("'", i + 1), text.find("\n", i + 1)
            j = (nl if nl >= 0 else n) if j < 0 or 0 <= nl < j else j + 1
        elif tok == '"':
            j = _BASIC_BODY.match(text, i + 1).end()
            j = j + 1 if j < n and text[j] == '"' else j
        else:  # a multi-line string: its closing quotes may follow up to two quotes of its content
            k = i + 3
            while True:
                j = text.find(tok, k)
                if j < 0:
                    j = n
                    break
                back = j
                while tok == '"""' and back > k and text[back - 1] == "\\":
                    back -= 1
                if (j - back) % 2 == 0:  # not escaped
                    j += 3
                    for _ in range(2):
                        if j < n and text[j] == tok[0]:
                            j += 1
                    break
                k = j + 1
        out.append("\n" * text.count("\n", i, j))
        pos = j


def _dotted_run(b: np.ndarray) -> int | None:
    """Byte position in code ``b`` (uint8) of the first dotted key or table name of more than ``MAX_NESTING``
    parts (that many dots in a row with only key characters and blanks between them), or None."""
    dots = np.flatnonzero(b == 0x2E)
    if dots.size < MAX_NESTING:
        return None
    bad = np.logical_or.reduceat(~_KEY_CHARS[b], dots)[:-1]  # something else between two dots
    edges = np.diff(np.concatenate(([1], bad.view(np.int8), [1])))
    starts, ends = np.flatnonzero(edges == -1), np.flatnonzero(edges == 1)
    hit = np.flatnonzero(ends - starts >= MAX_NESTING - 1)
    return int(dots[starts[hit[0]]]) if hit.size else None


_KEY_CHARS = np.zeros(256, bool)
_KEY_CHARS[np.frombuffer(b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_- \t.", np.uint8)] = True


_STEP = np.full(256, 2, np.int8)  # 2: neither a bracket nor a comma
_STEP[[0x5B, 0x7B]], _STEP[[0x5D, 0x7D]], _STEP[0x2C] = 1, -1, 0


@dataclass
class _TextScan:
    """What ``_scan_text`` found: ``deep``, (line, what) of the first nesting beyond ``MAX_NESTING`` or None;
    ``long``, the arrays of more than ``max_listed`` entries as (line, field, entries)."""

    deep: tuple[int, str] | None
    long: list[tuple[int, str, int]]


def _scan_text(text: str, max_listed: int | None = MAX_LISTED) -> _TextScan:
    """The nesting depth and the array lengths of a TOML text from its brackets and commas alone, vectorised: a
    second for a hundred megabytes, where tomllib takes minutes (or recurses until it fails)."""
    raw = _code_only(text).encode("utf-8", "surrogatepass")
    b = np.frombuffer(raw, np.uint8)

    def line(pos: int) -> int:
        return raw.count(b"\n", 0, int(pos)) + 1

    deep = None
    at = _dotted_run(b)
    if at is not None:
        deep = (line(at), f"a dotted key or table name of more than {MAX_NESTING} parts")
    events = np.flatnonzero(_STEP[b] != 2)  # brackets and commas
    step = _STEP[b[events]].astype(np.int32)  # +1 [ {, -1 ] }, 0 a comma
    depth = np.cumsum(step, dtype=np.int32)  # after each bracket; a comma's is the depth it is at
    if depth.size and depth.max() > MAX_NESTING:
        pos = int(events[int(np.argmax(depth > MAX_NESTING))])
        if deep is None or line(pos) < deep[0]:
            deep = (line(pos), f"arrays or inline tables nested more than {MAX_NESTING} deep")
    if max_listed is None or not depth.size or depth[-1] != 0 or depth.min() < 0:
        return _TextScan(deep, [])  # unbalanced brackets: tomllib says where
    opens, closes, commas = events[step == 1], events[step == -1], events[step == 0]
    open_level, close_level, comma_level = depth[step == 1], depth[step == -1] + 1, depth[step == 0]
    # at each level the opening and closing brackets alternate, so sorting by level pairs them up
    o_order, c_order = np.argsort(open_level, kind="stable"), np.argsort(close_level, kind="stable")
    span = closes[c_order] - opens[o_order]
    long: list[tuple[int, str, int]] = []
    for k in np.flatnonzero(span >= 2 * max_listed):  # an entry takes two bytes at the least ("1,")
        o, c, d = int(opens[o_order[k]]), int(closes[c_order[k]]), int(open_level[o_order[k]])
        if b[o] != 0x5B:  # an inline table of a million keys: pydantic refuses its keys, fast
            continue
        lo, hi = np.searchsorted(commas, [o, c])
        entries = int(np.count_nonzero(comma_level[lo:hi] == d))
        entries += 0 if raw[o + 1:c].rstrip().endswith(b",") else 1
        if entries > max_listed:
            long.append((line(o), _array_field(raw, o, d, opens, open_level, commas, comma_level, events, depth),
                         entries))
    return _TextScan(deep, sorted(long))


def _array_field(raw: bytes, o: int, d: int, opens, open_level, commas, comma_level, events, depth) -> str:
    """The field of the array opened at byte ``o`` (its level ``d``) as the file's dotted path, where the text
    tells it: ``particles[2].positions`` in the third ``[[particles]]`` table, or in the third inline table of
    ``particles = [{...}, ...]``."""
    def key_before(pos: int) -> str | None:
        m = _KEY_BEFORE.search(raw, max(0, pos - 200), pos)
        return m.group(1).decode() if m else None

    key = key_before(o)
    if key is None:  # an array in an array: name it after the innermost keyed array around it
        for level in range(d - 1, 0, -1):
            parent = opens[(open_level == level) & (opens < o)]
            if parent.size and key_before(int(parent[-1])):
                return key_before(int(parent[-1])) or "scenario"
        return "scenario"
    # the table the key belongs to: the last header before it at depth 0 (arrays of tables are numbered)
    headers = []
    for h in _HEADER.finditer(raw, 0, o):
        k = int(np.searchsorted(events, h.start(1)))
        if k == 0 or depth[k - 1] == 0:
            headers.append((h.group(1), re.sub(rb"[ \t]", b"", h.group(2)).decode()))
    prefix = ""
    if headers:
        kind, name = headers[-1]
        if kind == b"[[":
            prefix = f"{name}[{sum(1 for h in headers if h == (kind, name)) - 1}]."
        elif name:
            prefix = f"{name}."
    if d == 3:  # in an array of inline tables: particles = [{...}, {..., positions = [...]}]
        outer = opens[(open_level == 1) & (opens < o)]
        name = key_before(int(outer[-1])) if outer.size else None
        if name:
            index = int(np.count_nonzero((comma_level == 1) & (commas > outer[-1]) & (commas < o)))
            return f"{prefix}{name}[{index}].{key}"
    return f"{prefix}{key}"


def load_scenario(path_or_text: str | Path) -> Scenario:
    """Load a scenario from a file path or from TOML text.

    A ``Path``, or a one-line string that names an existing file or ends in ``.toml``, is read as a file;
    any other string is parsed as TOML text. Raises ``ScenarioError`` naming the field.
    """
    if isinstance(path_or_text, Path) or (
            isinstance(path_or_text, str) and "\n" not in path_or_text
            and (path_or_text.endswith(".toml") or Path(path_or_text).is_file())):
        path = Path(path_or_text)
        try:
            text = path.read_text(encoding="utf-8-sig")  # without a byte-order mark (Windows editors write one)
        except OSError as e:
            raise ScenarioFileError([("scenario", f"cannot read {str(path)!r}: {e.strerror or e}")],
                                    source=str(path)) from None
        except UnicodeDecodeError as e:
            raise ScenarioFileError([("scenario", f"{str(path)!r} is not UTF-8 text: {e.reason}")],
                                    source=str(path)) from None
        return parse_scenario(text, source=str(path), path=path)
    return parse_scenario(str(path_or_text))


def load_toml(text: str, source: str, error: type, *, max_listed: int | None = None) -> dict:
    """``tomllib.loads`` whose syntax errors become ``error([(source, message)], line=, column=)``, the message
    saying where (shared by scenario and sweep files).

    Before parsing: a UTF-8 byte-order mark is dropped; nesting deeper than ``MAX_NESTING`` is refused naming the
    line (``error([(source, ...)])``), and with ``max_listed`` so is an array of more entries (its field named
    as in the file where the text tells it, else ``source``), both from a scan of the brackets and commas that
    takes a second where tomllib would take minutes or recurse until it fails.
    """
    text = text.removeprefix("\ufeff")
    scan = _scan_text(text, max_listed)
    if scan.deep is not None:
        line, what = scan.deep
        raise error([(source, f"line {line}: {what} (a scenario nests three or four levels deep; more than "
                              f"{MAX_NESTING} are refused before parsing)")], source=source, line=line)
    if scan.long:
        problems = []
        for line, field, entries in scan.long:
            key = field.rsplit(".", 1)[-1]
            hint = (" (for more particles use lattice = { lo, hi, spacing }, or an [[inlets]] entry that inserts "
                    "them during the run)") if key in _PER_PARTICLE else ""
            problems.append((field if field != "scenario" else source,
                             f"lists {entries:,} entries (line {line}); a scenario file may list at most "
                             f"{max_listed:,} in one array{hint}"))
        raise error(problems, source=source, line=scan.long[0][0])
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise error([(source, f"nested too deeply to read (more than {MAX_NESTING} levels of arrays, inline "
                              f"tables or dotted keys)")], source=source) from None
    except tomllib.TOMLDecodeError as e:
        msg = str(e)
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        line, col = (int(m.group(1)), int(m.group(2))) if m else (None, None)
        msg = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", msg)
        where = f"line {line}, column {col}" if m else "at the end of the document"
        raise error([(source, f"invalid TOML, {where}: {msg}")], source=source, line=line, column=col) from None


def parse_scenario(text: str, *, source: str = "<string>", path: Path | None = None) -> Scenario:
    """Parse, validate and build a scenario from TOML text. Raises ``ScenarioError`` naming the field."""
    text = text.removeprefix("\ufeff")
    raw = load_toml(text, source, ScenarioFileError, max_listed=MAX_LISTED)
    try:
        data = ScenarioFile.model_validate(raw)
    except ValidationError as e:
        raise ScenarioFileError(_problems(e), source=source) from None
    except RecursionError:
        raise ScenarioFileError([(source, "nested too deeply to validate")], source=source) from None
    base = path.parent if path is not None else Path.cwd()
    try:
        scene, run, shapes = _build(data, base)
    except MemoryError:  # the budget below estimates the run's memory; this is the building's own
        raise ScenarioFileError([(source, "this machine ran out of memory building the scenario (its particle "
                                          "groups, walls and shapes)")], source=source) from None
    return Scenario(scene=scene, run=run, text=text, path=path, title=data.title, description=data.description,
                    data=data, shapes=shapes)


# ---- building ---------------------------------------------------------------------------------------------------
def _message(e: ScenarioError) -> str:
    text = str(e)
    return text[len(e.field) + 2:] if text.startswith(f"{e.field}: ") else text


@contextmanager
def _scene_fields(rules: list[tuple[str, str]], fallback: str | None = None):
    """Map the field of a ``ScenarioError`` raised by the Scene API to the file's field.

    The first rule ``(regex, replacement)`` that matches the start of the field replaces that start; without a
    match the field becomes ``fallback`` (None: it is kept). The scene numbers walls after expanding boxes into
    planes and names materials by name; the file numbers its own entries.
    """
    try:
        yield
    except ScenarioFileError:
        raise
    except ScenarioError as e:
        field = e.field if fallback is None else fallback
        for pattern, replacement in rules:
            m = re.match(pattern, e.field)
            if m:
                field = replacement + e.field[m.end():]
                break
        raise ScenarioFileError([(field, _message(e))]) from None


@contextmanager
def _at(prefix: str, fallback: str):
    """Turn a ``_FieldProblem`` (its field below ``prefix``) or a ``ValueError``/``OSError`` of a shape constructor
    (field ``fallback``) raised while building into a ``ScenarioFileError``."""
    try:
        yield
    except ScenarioError:
        raise
    except _FieldProblem as e:
        field = prefix + "".join(f"[{x}]" if isinstance(x, int) else f".{x}" for x in e.field)
        raise ScenarioFileError([(field, e.message)]) from None
    except (ValueError, OSError) as e:
        text = str(e)
        if text.startswith("the points span no volume"):  # Qhull's report runs over dozens of lines
            text = "the points span no volume (they lie in one plane or on a line)"
        raise ScenarioFileError([(fallback, text.splitlines()[0] if text else type(e).__name__)]) from None


@contextmanager
def _particle_ids(groups: list[tuple[int, int, bool]]):
    """Map a ``Scene`` error about one particle (field ``particles[ID]...``, ``ID`` a particle id: the scene numbers
    the particles of all groups in turn) to the file's group, ``groups[k] = (first id, count, is a lattice)``:
    ``particles[k].positions[j]`` for the j-th entry of group k's positions (``particles[k].lattice`` for a
    lattice group), ``particles[k].<key>`` for another key; "particle ID" in the message likewise."""
    try:
        yield
    except ScenarioFileError:
        raise
    except ScenarioError as e:
        m = re.match(r"particles\[(\d+)\]", e.field)
        if m is None:
            raise

        def where(pid: int, rest: str) -> str:
            for k, (first, n, lattice) in enumerate(groups):
                if first <= pid < first + n:
                    if rest != ".positions":
                        return f"particles[{k}]{rest}"
                    return f"particles[{k}].lattice" if lattice else f"particles[{k}].positions[{pid - first}]"
            return f"particles[{pid}]{rest}"

        def name(x: re.Match) -> str:
            pid = int(x.group(1))
            for k, (first, n, lattice) in enumerate(groups):
                if first <= pid < first + n:
                    return (f"particles[{k}] (lattice site {pid - first})" if lattice
                            else f"particles[{k}].positions[{pid - first}]")
            return x.group(0)

        field = where(int(m.group(1)), e.field[m.end():])
        raise ScenarioFileError([(field, re.sub(r"\bparticle (\d+)\b", name, _message(e)))]) from None


def _shape_field(sh: "_ShapeBase") -> str:
    """The key a shape's construction error belongs to."""
    return {"vertices": "vertices", "file": "path"}.get(sh.type, "type")


#: estimated memory of one particle in a run, bytes: about 3.2 KB measured (resident memory of a CPU run of simple
#: cubic lattices of touching spheres, 216,000 and 512,000 of them, less that of 64,000: the state, the model's
#: host and device copies, the neighbour list and contact records, a frame's copy), rounded up for denser
#: packings whose neighbour lists hold more pairs (~30 pairs of ~60 bytes)
BYTES_PER_PARTICLE = 4096
#: the engine numbers particles with 32-bit integers
MAX_PARTICLES = 2**31 - 1


def machine_memory() -> int | None:
    """Bytes of memory this process may use: the physical memory (``SC_PHYS_PAGES * SC_PAGE_SIZE``), or a
    container's lower limit (cgroup v2 ``memory.max``, v1 ``memory.limit_in_bytes``); None where unknown."""
    try:
        total: int | None = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        total = None
    for limit in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(limit).read_text().strip()
        except OSError:
            continue
        if text.isdigit() and int(text) > 0:
            total = int(text) if total is None else min(total, int(text))
        break
    return total if total is not None and total > 0 else None


def _many(n: float) -> str:
    return f"{n:,.0f}" if math.isfinite(n) else "countless"


def _bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB", "ZiB"):
        if n < 1024.0 or unit == "ZiB":
            return f"{n:.3g} {unit}"
        n /= 1024.0
    raise AssertionError("unreachable")


def _check_capacity(data: ScenarioFile, shapes: dict[str, Any], memory: int | None) -> None:
    """Refuse a particle group or an inlet, and the whole scenario, that would not fit in ``memory`` bytes at
    ``BYTES_PER_PARTICLE`` each (or beyond ``MAX_PARTICLES``), before any array is allocated: the field is the
    group's ``particles[k].lattice`` / ``.positions`` or the inlet's ``inlets[k].total``."""
    groups: list[tuple[str, float, str]] = []
    for k, p in enumerate(data.particles):
        what = "spheres" if p.shape is None else f"particles of shape {p.shape!r}"
        if p.lattice is None:
            groups.append((f"particles[{k}].positions", float(len(p.positions or ())), what))
            continue
        lat = p.lattice
        r = float(p.radius) if p.shape is None else float(shapes[p.shape].bounding_radius)
        axes = _lattice_axes(lat.lo, lat.hi, r, lat.spacing, lat.jitter)
        size = " x ".join(map(_many, axes))
        groups.append((f"particles[{k}].lattice", float(np.prod(axes)), f"{what} ({size})"))
    for k, i in enumerate(data.inlets):
        groups.append((f"inlets[{k}].total", float(i.total), "particles inserted"))
    room = None if memory is None else memory // BYTES_PER_PARTICLE
    fix = {"lattice": "use a larger spacing or a smaller box", "total": "insert fewer", "positions": "list fewer"}
    total = 0.0
    for field, n, what in groups:
        total += n
        for count, head in ((n, f"{_many(n)} {what}"),
                            (total, f"with this group the scenario holds {_many(total)} particles (initial and "
                                    f"inserted)")):
            advice = fix[field.rsplit(".", 1)[-1]]
            if room is not None and count > room:
                need = count * BYTES_PER_PARTICLE
                need = f"about {_bytes(need)} of" if math.isfinite(need) else "more than any machine has in"
                raise ScenarioFileError([(field, f"{head} would need {need} memory (about {BYTES_PER_PARTICLE:,} "
                                                 f"bytes a particle); this machine has {_bytes(memory)}, room for "
                                                 f"about {room:,} particles: {advice}")])
            if count > MAX_PARTICLES:
                raise ScenarioFileError([(field, f"{head}: more than the {MAX_PARTICLES:,} particles a run can "
                                                 f"hold (32-bit particle numbers); {advice}")])
            if total == n:  # the first group (or all before it empty): the scenario's total is this group's
                break


def _build(data: ScenarioFile, base: Path) -> tuple[Scene, RunConfig, dict[str, Any]]:
    s = data.simulation
    scene = Scene(gravity=tuple(s.gravity), inertia_factor=s.inertia_factor)
    shapes: dict[str, Any] = {}
    for k, sh in enumerate(data.shapes):
        with _at(f"shapes[{k}]", f"shapes[{k}].{_shape_field(sh)}"):
            shapes[sh.name] = sh.build(base)
    _check_capacity(data, shapes, machine_memory())  # before any group's arrays are made
    by_name = [(re.escape(f"materials.{m.name}"), f"materials[{k}]") for k, m in enumerate(data.materials)]
    for k, m in enumerate(data.materials):
        with _scene_fields(by_name, fallback=f"materials[{k}]"):
            scene.add_material(m.name, density=m.density, youngs_modulus=m.youngs_modulus,
                               poisson_ratio=m.poisson_ratio)
    for key, which in (("particle_particle", "particle-particle"), ("particle_wall", "particle-wall")):
        model = getattr(data.contact, key)
        if model is not None:
            with _scene_fields([], fallback=None):
                scene.set_contact(which, model.to_model())
    for k, pair in enumerate(data.contact.pairs):
        with _scene_fields([], fallback=None):
            scene.set_contact_pair(pair.to_model(), materials=pair.materials, shapes=pair.shapes)
    groups: list[tuple[int, int, bool]] = []  # per [[particles]] group: first particle id, count, lattice?
    for k, p in enumerate(data.particles):
        first = scene.n_initial
        if p.shape is not None:
            shape = shapes[p.shape]
            with _at(f"particles[{k}]", f"particles[{k}]"):
                positions, quats = p.polyhedron_arrays(shape, s.seed, k)
            with _scene_fields([(r"particles(\[\d+\])?", f"particles[{k}]")], fallback=f"particles[{k}]"):
                scene.add_polyhedra(shape, positions, material=p.material, orientations=quats,
                                    velocities=p.velocities, angular_velocities=p.angular_velocities)
        else:
            positions, radii = p.sphere_arrays(s.seed, k)
            with _scene_fields([(r"particles(\[\d+\])?", f"particles[{k}]")], fallback=f"particles[{k}]"):
                scene.add_spheres(positions, radii, material=p.material, velocities=p.velocities,
                                  angular_velocities=p.angular_velocities)
        groups.append((first, scene.n_initial - first, p.lattice is not None))
    for k, w in enumerate(data.walls):
        rules = [(r"walls\[\d+\]", f"walls[{k}]")] + ([(re.escape(w.name), f"walls[{k}]")]
                                                      if isinstance(w, BoxWall) else [])
        with _scene_fields(rules, fallback=f"walls[{k}]"):
            motion = w.motion.build() if getattr(w, "motion", None) is not None else None
            if isinstance(w, PlaneWall):
                n = np.asarray(w.normal, float)
                scene.add_plane(w.point, (n / np.linalg.norm(n)).tolist(), name=w.name or f"walls[{k}]",
                                material=w.material, motion=motion)
            elif isinstance(w, PolygonWall):
                scene.add_polygon(w.vertices, name=w.name or f"walls[{k}]", material=w.material, motion=motion)
            elif isinstance(w, MeshWallSection):
                f = Path(w.file)
                scene.add_mesh(f if f.is_absolute() else base / f, scale=w.scale, translate=w.translate,
                               rotate=w.rotate, two_sided=w.two_sided, name=w.name or f"walls[{k}]",
                               material=w.material, motion=motion, curvature=w.curvature)
            else:
                scene.add_box(w.lo, w.hi, open_top=w.open_top, up="xyz".index(w.up), name=w.name,
                              material=w.material)
    for k, i in enumerate(data.inlets):
        radius = tuple(i.radius) if isinstance(i.radius, list) else (i.radius if i.radius is not None else 0.0)
        shape = None
        if i.shape is not None:
            if i.shape not in shapes:
                raise ScenarioError(f"inlets[{k}].shape", f"unknown shape {i.shape!r}; known: {sorted(shapes)}")
            shape = shapes[i.shape]
        with _scene_fields([(r"inlets\[\d+\]", f"inlets[{k}]")], fallback=f"inlets[{k}]"):
            scene.add_inlet(Inlet(lo=tuple(i.lo), hi=tuple(i.hi), rate=i.rate, total=i.total, radius=radius,
                                  material=i.material, velocity=tuple(i.velocity), start=i.start, seed=i.seed,
                                  shape=shape, random_orientation=i.random_orientation))
    with _scene_fields(by_name + [("inertia_factor", "simulation.inertia_factor")]), _particle_ids(groups):
        scene.validate()
    run = RunConfig(end_time=s.end_time, dt=s.dt, force_dt=s.force_dt, output_interval=s.output_interval,
                    checkpoint_interval=s.checkpoint_interval, device=s.device, vtk=s.vtk, skin=s.skin,
                    seed=s.seed, sort_every=s.sort_every, threads=s.threads)
    return scene, run, shapes


# ---- pydantic errors -> ScenarioError ---------------------------------------------------------------------------
def _strip(tp: Any) -> Any:
    """Remove ``Annotated`` and ``Optional`` around a type."""
    while True:
        origin = get_origin(tp)
        if origin is Annotated:
            tp = get_args(tp)[0]
            continue
        if origin in (Union, types.UnionType):
            args = [a for a in get_args(tp) if a is not type(None)]
            if len(args) == 1:
                tp = args[0]
                continue
        return tp


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _tagged(tp: Any) -> dict[str, type[BaseModel]]:
    """The members of a discriminated union of models by their ``type`` tag (empty for anything else)."""
    if get_origin(tp) not in (Union, types.UnionType):
        return {}
    out = {}
    for m in get_args(tp):
        if _is_model(m) and "type" in m.model_fields:
            for tag in get_args(m.model_fields["type"].annotation):
                out[tag] = m
    return out


def _walk(loc: tuple) -> tuple[str, Any, FieldInfo | None]:
    """Dotted path of a pydantic ``loc`` (union tags dropped), the type found there, and its field."""
    tp: Any = ScenarioFile
    info: FieldInfo | None = None
    path = ""
    for item in loc:
        tp = _strip(tp)
        if isinstance(item, int):
            path += f"[{item}]"
            tp = get_args(tp)[0] if get_origin(tp) is list else None
            continue
        tags = _tagged(tp)
        if tags or get_origin(tp) in (Union, types.UnionType):
            if item in tags:
                tp = tags[item]
            continue  # a union member label, not a key of the file
        path += ("." if path else "") + str(item)
        f = tp.model_fields.get(item) if _is_model(tp) else None
        tp, info = (f.annotation, f) if f is not None else (None, None)
    return path, _strip(tp), info


def _show(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, float):
        return f"{v:g}"
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _suggest(key: str, valid: list[str]) -> str:
    close = difflib.get_close_matches(key, valid, n=1, cutoff=0.6)
    if close:
        return f"; did you mean {close[0]!r}?"
    return f"; valid: {', '.join(repr(v) for v in valid)}" if valid else ""


def _extra(info: FieldInfo | None, key: str, default: str = "") -> str:
    extra = info.json_schema_extra if info is not None and isinstance(info.json_schema_extra, dict) else {}
    return str(extra.get(key, default))


def _problems(error: ValidationError) -> list[tuple[str, str]]:
    """Every pydantic error as ``(dotted field, message)``, in the file's terms."""
    out = []
    for err in error.errors(include_url=False):
        loc, kind, ctx, inp = tuple(err["loc"]), err["type"], err.get("ctx") or {}, err.get("input")
        if kind == "value_error" and isinstance(ctx.get("error"), _FieldProblem):
            loc += ctx["error"].field
        path, tp, info = _walk(loc)
        unit_name = _extra(info, "unit", "-")
        unit, in_unit = ("", "") if unit_name == "-" else (f" {unit_name}", f" ({unit_name})")
        if kind == "extra_forbidden":
            _, parent_tp, _ = _walk(loc[:-1])
            valid = list(parent_tp.model_fields) if _is_model(parent_tp) else []
            msg = f"unknown key {str(loc[-1])!r}{_suggest(str(loc[-1]), valid)}"
        elif kind == "value_error":
            e = ctx.get("error")
            msg = e.message if isinstance(e, _FieldProblem) else str(e if e is not None else err["msg"])
        elif kind == "missing":
            what = "table" if _is_model(tp) else "value"
            doc = _extra(info, "doc") + ("" if unit_name == "-" else f", {unit_name}")
            msg = f"required {what} is missing" + (f" ({doc})" if doc else "")
        elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
            op, key = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"),
                       "less_than": ("<", "lt"), "less_than_equal": ("<=", "le")}[kind]
            msg = f"must be {op} {ctx[key]:g}{unit}, got {_show(inp)}"
        elif kind == "finite_number":
            msg = f"must be a finite number, got {_show(inp)}"
        elif kind in ("float_type", "float_parsing"):
            msg = f"expected a number{in_unit}, got {_show(inp)}"
        elif kind in ("int_type", "int_parsing", "int_from_float"):
            msg = f"expected a whole number, got {_show(inp)}"
        elif kind in ("bool_type", "bool_parsing"):
            msg = f"expected true or false, got {_show(inp)}"
        elif kind == "string_type":
            msg = f"expected a string, got {_show(inp)}"
        elif kind in ("list_type", "tuple_type"):
            msg = f"expected an array, got {_show(inp)}"
        elif kind in ("model_type", "model_attributes_type", "dict_type"):
            msg = f"expected a table, got {_show(inp)}"
        elif kind in ("too_short", "too_long"):
            n = ctx.get("actual_length")
            if get_args(tp) == (float,) and 3 == ctx.get("min_length", ctx.get("max_length")):
                msg = f"expected three numbers [x, y, z]{in_unit}, got {n}"
            elif get_args(tp) == (float,) and 4 == ctx.get("min_length", ctx.get("max_length")):
                msg = f"expected a quaternion of four numbers [x, y, z, w], got {n}"
            elif kind == "too_short":
                msg = f"expected at least {ctx.get('min_length')} entries, got {n}"
            else:
                msg = f"expected at most {ctx.get('max_length')} entries, got {n}"
        elif kind == "string_too_short":
            msg = "must not be empty"
        elif kind == "literal_error":
            msg = f"must be one of {ctx.get('expected')}, got {_show(inp)}"
        elif kind == "union_tag_invalid":
            path += ".type"
            tag, tags = str(ctx.get("tag")), list(_tagged(tp))
            msg = f"unknown type {tag!r}{_suggest(tag, tags)}"
        elif kind == "union_tag_not_found":
            path += ".type"
            msg = f"required value is missing (one of {', '.join(repr(t) for t in _tagged(tp))})"
        else:
            msg = err["msg"]
        out.append((path or "scenario", msg))
    # an unknown key is usually the cause of a missing one (a misspelt table or key): report it first
    return sorted(out, key=lambda p: "unknown key" not in p[1])
