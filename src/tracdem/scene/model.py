"""The static model of a simulation, built on the host from Python or from a scenario file.

Nothing here runs a kernel. A ``Scene`` lists materials, the two contact parameter sets (particle-particle and
particle-wall), the initial particles, the walls and the inlets; ``tracdem.Simulation`` turns it into device
arrays once. Every check raises ``ScenarioError`` naming the offending field, so that the scenario loader and the
Python API give the same messages.

Walls
- ``Plane(point, normal)``: an infinite rigid plane; the solid is the half-space behind ``normal`` (``normal``
  points into the region where particles live). A sphere touches it when its centre is closer than its radius
  to the plane on the particle side (a centre behind the plane still gets pushed out along ``normal``).
- ``Polygon(vertices)``: a finite, planar, convex polygon, two-sided: a sphere touches it when the closest point
  of the polygon (interior, edge or corner) is closer than the radius; the contact normal then runs along the
  line from that point to the sphere centre. A polyhedron meets the solid right prism over the polygon on the
  side away from its centroid (``tracdem.collide.polyhedra``): its overlap with that prism is the contact.
Each wall has an id (its index in ``Scene.walls``) that contacts refer to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, Sequence

import numpy as np

from tracdem.core.errors import ScenarioError


def _vec3(value, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ScenarioError(name, f"expected three finite numbers, got {value!r}")
    return a


def _positive(value: float, name: str, *, allow_zero: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
        raise ScenarioError(name, f"must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return v


@dataclass
class Material:
    """Bulk properties of a particle material.

    density: kg/m^3 (> 0). youngs_modulus: Pa, poisson_ratio: - (only the Hertz-Mindlin law uses them).
    """

    name: str
    density: float
    youngs_modulus: float | None = None
    poisson_ratio: float | None = None

    def validate(self, where: str) -> None:
        _positive(self.density, f"{where}.density")
        if self.youngs_modulus is not None:
            _positive(self.youngs_modulus, f"{where}.youngs_modulus")
        if self.poisson_ratio is not None and not (-1.0 < float(self.poisson_ratio) < 0.5):
            raise ScenarioError(f"{where}.poisson_ratio", f"must lie in (-1, 0.5), got {self.poisson_ratio!r}")


@dataclass
class ContactModel:
    """One contact parameter set (used for all particle-particle, or all particle-wall contacts).

    model, for spheres: "linear" (spring-dashpot, k_n/k_t in N/m) or "hertz" (Hertz-Mindlin from the materials'
    E and nu); for polyhedra: "volume" (the paper's overlap-volume law F_n = k_n V, k_n = k_v and k_t = k_t,v in
    N/m^3, effective stiffnesses k_v A and k_t,v A), "depth" (F_n = k_n V / A, k_n and k_t in N/m) or "energy"
    (after Feng 2021: force and torque from the potential W(V) = k_v V^2 / (2 A_ref), see tracdem.laws.polyhedra).
    restitution: e in (0, 1]; damping c_n = 2 zeta sqrt(k m*), zeta = -ln e / sqrt(pi^2 + ln^2 e).
    friction_static, friction_kinetic: Coulomb mu_s >= mu_k >= 0 (mu_k defaults to mu_s).
    rolling_friction: dimensionless mu_r of the constant directional rolling torque.
    tangential_damping: c_t / c_n for the linear law (LIGGGHTS' gammat = gamman / 2 is 0.5).
    area: "geometric" (circle where the sphere surfaces intersect) or "hertz" (a^2 = R* d).
    """

    model: Literal["linear", "hertz", "volume", "depth", "energy"] = "linear"
    k_n: float = 0.0
    k_t: float | None = None
    restitution: float = 1.0
    friction_static: float | None = None
    friction_kinetic: float | None = None
    rolling_friction: float = 0.0
    tangential_damping: float = 0.5
    area: Literal["geometric", "hertz"] = "geometric"

    def validate(self, where: str) -> None:
        if self.model not in ("linear", "hertz", "volume", "depth", "energy"):
            raise ScenarioError(f"{where}.model",
                                f"must be 'linear', 'hertz' (spheres), 'volume', 'depth' or 'energy' (polyhedra), got {self.model!r}")
        if self.area not in ("geometric", "hertz"):
            raise ScenarioError(f"{where}.area", f"must be 'geometric' or 'hertz', got {self.area!r}")
        if self.model != "hertz":
            _positive(self.k_n, f"{where}.k_n")
            if self.k_t is not None:
                _positive(self.k_t, f"{where}.k_t", allow_zero=True)
        e = float(self.restitution)
        if not (0.0 < e <= 1.0):
            raise ScenarioError(f"{where}.restitution", f"must lie in (0, 1], got {self.restitution!r}")
        if self.friction_static is not None:
            _positive(self.friction_static, f"{where}.friction_static", allow_zero=True)
        if self.friction_kinetic is not None:
            _positive(self.friction_kinetic, f"{where}.friction_kinetic", allow_zero=True)
        if self.mu_k > self.mu_s:
            raise ScenarioError(f"{where}.friction_kinetic",
                                f"must not exceed friction_static ({self.mu_s}), got {self.mu_k}")
        _positive(self.rolling_friction, f"{where}.rolling_friction", allow_zero=True)
        _positive(self.tangential_damping, f"{where}.tangential_damping", allow_zero=True)

    @property
    def mu_s(self) -> float:
        v = self.friction_static if self.friction_static is not None else self.friction_kinetic
        return float(v or 0.0)

    @property
    def mu_k(self) -> float:
        return float(self.friction_kinetic if self.friction_kinetic is not None else self.mu_s)

    @property
    def kt(self) -> float:
        return float(self.k_n if self.k_t is None else self.k_t) if self.model != "hertz" else 0.0

    @property
    def zeta(self) -> float:
        """Damping ratio from the restitution coefficient (0 for e = 1)."""
        le = math.log(float(self.restitution))
        return -le / math.sqrt(math.pi**2 + le * le)


@dataclass
class Plane:
    """Infinite rigid plane through ``point`` (m); ``normal`` points into the particles' side."""

    point: Sequence[float]
    normal: Sequence[float]
    name: str = ""

    def validate(self, where: str) -> None:
        _vec3(self.point, f"{where}.point")
        n = _vec3(self.normal, f"{where}.normal")
        if np.linalg.norm(n) == 0.0:
            raise ScenarioError(f"{where}.normal", "must not be zero")


@dataclass
class Polygon:
    """Finite, planar, convex polygon, two-sided; ``vertices`` (k, 3) in m, k >= 3, in order around it."""

    vertices: Sequence[Sequence[float]]
    name: str = ""

    def validate(self, where: str) -> None:
        v = np.asarray(self.vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
            raise ScenarioError(f"{where}.vertices", "expected at least three finite (x, y, z) vertices")
        n = polygon_normal(v)
        if n is None:
            raise ScenarioError(f"{where}.vertices", "the vertices are collinear (zero area)")
        scale = np.max(np.linalg.norm(v - v.mean(axis=0), axis=1))
        if np.max(np.abs((v - v[0]) @ n)) > 1e-9 * max(scale, 1e-300):
            raise ScenarioError(f"{where}.vertices", "the polygon is not planar")
        k = v.shape[0]
        for a in range(k):
            e0 = v[(a + 1) % k] - v[a]
            e1 = v[(a + 2) % k] - v[(a + 1) % k]
            if np.dot(np.cross(e0, e1), n) < -1e-12 * scale * scale:
                raise ScenarioError(f"{where}.vertices", "the polygon is not convex (or not ordered around it)")


def polygon_normal(v: np.ndarray) -> np.ndarray | None:
    """Unit normal of a planar polygon by Newell's method (right-hand rule over the vertex order)."""
    n = np.zeros(3)
    k = v.shape[0]
    for a in range(k):
        n += np.cross(v[a], v[(a + 1) % k])
    norm = np.linalg.norm(n)
    return None if norm == 0.0 else n / norm


@dataclass
class Inlet:
    """A box region that inserts particles at random non-overlapping positions (bounding spheres apart).

    lo, hi: corners of the box (m); velocity: initial velocity (m/s); rate: particles/s; total: how many in all;
    radius: a radius (m) or a (min, max) range drawn uniformly (spheres); start: time of the first insertion (s);
    seed: random generator seed (positions, radii, orientations). shape: a ``ConvexPolyhedron`` to insert instead
    of spheres (radius is then its bounding radius), with uniformly random orientations unless
    ``random_orientation`` is False.
    """

    lo: Sequence[float]
    hi: Sequence[float]
    rate: float
    total: int
    radius: float | tuple[float, float]
    material: str
    velocity: Sequence[float] = (0.0, 0.0, 0.0)
    start: float = 0.0
    seed: int = 0
    shape: object | None = None
    random_orientation: bool = True

    def radius_range(self) -> tuple[float, float]:
        if self.shape is not None:
            r = float(self.shape.bounding_radius)
            return r, r
        if isinstance(self.radius, (tuple, list)):
            return float(self.radius[0]), float(self.radius[1])
        return float(self.radius), float(self.radius)

    def validate(self, where: str, materials: dict[str, int]) -> None:
        lo = _vec3(self.lo, f"{where}.lo")
        hi = _vec3(self.hi, f"{where}.hi")
        _vec3(self.velocity, f"{where}.velocity")
        if np.any(hi <= lo):
            raise ScenarioError(f"{where}.hi", f"must exceed lo {lo.tolist()} in every axis, got {hi.tolist()}")
        _positive(self.rate, f"{where}.rate")
        if int(self.total) < 0 or int(self.total) != self.total:
            raise ScenarioError(f"{where}.total", f"must be a whole number >= 0, got {self.total!r}")
        r0, r1 = self.radius_range()
        _positive(r0, f"{where}.radius")
        _positive(r1, f"{where}.radius")
        if r1 < r0:
            raise ScenarioError(f"{where}.radius", f"range must be (min, max), got {self.radius!r}")
        if np.any(hi - lo < 2.0 * r1):
            raise ScenarioError(f"{where}.hi", f"the box is thinner than a particle diameter ({2 * r1} m)")
        _positive(self.start, f"{where}.start", allow_zero=True)
        if self.material not in materials:
            raise ScenarioError(f"{where}.material", f"unknown material {self.material!r}; known: {sorted(materials)}")


@dataclass
class Scene:
    """Everything static about a simulation. Build it, then hand it to ``tracdem.Simulation``.

    gravity: m/s^2, default -9.81 along y (the paper's frames use y up).
    """

    gravity: Sequence[float] = (0.0, -9.81, 0.0)
    materials: list[Material] = field(default_factory=list)
    particle_particle: ContactModel | None = None
    particle_wall: ContactModel | None = None
    walls: list[Plane | Polygon] = field(default_factory=list)
    inlets: list[Inlet] = field(default_factory=list)
    # initial particles, one row each
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    velocities: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    angular_velocities: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    particle_material: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))
    # polyhedra: shape index per particle (-1 = sphere), body orientation (x, y, z, w) per particle
    shapes: list = field(default_factory=list)
    particle_shape: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))
    orientations: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    #: the paper's "modified inertia tensor": every polyhedron's principal moments are multiplied by this factor
    #: (1 = exact inertia of the shape; see tracdem.shapes.polyhedron for BlazeDEM's bounding-sphere convention)
    inertia_factor: float = 1.0

    # ---- building -------------------------------------------------------------------------------------------
    def add_material(self, name: str, *, density: float, youngs_modulus: float | None = None,
                     poisson_ratio: float | None = None) -> int:
        """Add a material; returns its index."""
        if any(m.name == name for m in self.materials):
            raise ScenarioError(f"materials.{name}", "a material of this name already exists")
        m = Material(name, density, youngs_modulus, poisson_ratio)
        m.validate(f"materials.{name}")
        self.materials.append(m)
        return len(self.materials) - 1

    def material_index(self, name: str, where: str = "material") -> int:
        for k, m in enumerate(self.materials):
            if m.name == name:
                return k
        raise ScenarioError(where, f"unknown material {name!r}; known: {[m.name for m in self.materials]}")

    def set_contact(self, which: Literal["particle-particle", "particle-wall"], model: ContactModel) -> None:
        key = {"particle-particle": "particle_particle", "particle-wall": "particle_wall"}.get(which)
        if key is None:
            raise ScenarioError("contact", f"expected 'particle-particle' or 'particle-wall', got {which!r}")
        model.validate(f"contact.{key}")
        setattr(self, key, model)

    def add_spheres(self, positions, radii, *, material: str, velocities=None, angular_velocities=None) -> np.ndarray:
        """Add spheres; ``positions`` (n, 3) m, ``radii`` scalar or (n,) m. Returns their particle ids."""
        p = np.atleast_2d(np.asarray(positions, dtype=np.float64))
        n = p.shape[0]
        first = self.positions.shape[0]
        if p.shape[1] != 3 or not np.all(np.isfinite(p)):
            raise ScenarioError("particles.positions", "expected (n, 3) finite positions")
        r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (n,)).copy()
        bad = np.flatnonzero(~(np.isfinite(r) & (r > 0.0)))
        if bad.size:
            raise ScenarioError(f"particles[{first + bad[0]}].radius", f"must be > 0, got {r[bad[0]]!r}")
        v = np.zeros((n, 3)) if velocities is None else np.broadcast_to(np.asarray(velocities, float), (n, 3))
        w = np.zeros((n, 3)) if angular_velocities is None else np.broadcast_to(
            np.asarray(angular_velocities, float), (n, 3))
        for name, a in (("velocity", v), ("angular_velocity", w)):
            bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
            if bad.size:
                raise ScenarioError(f"particles[{first + bad[0]}].{name}", "must be finite")
        mat = self.material_index(material, "particles.material")
        self.positions = np.vstack([self.positions, p])
        self.radii = np.concatenate([self.radii, r])
        self.velocities = np.vstack([self.velocities, v])
        self.angular_velocities = np.vstack([self.angular_velocities, w])
        self.particle_material = np.concatenate([self.particle_material, np.full(n, mat, dtype=np.int32)])
        self.particle_shape = np.concatenate([self.particle_shape, np.full(n, -1, dtype=np.int32)])
        self.orientations = np.vstack([self.orientations, np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))])
        return np.arange(first, first + n)

    def add_shape(self, shape) -> int:
        """Register a ``tracdem.shapes.ConvexPolyhedron``; returns its index (the same object is added once)."""
        for k, s in enumerate(self.shapes):
            if s is shape:
                return k
        self.shapes.append(shape)
        return len(self.shapes) - 1

    def add_polyhedra(self, shape, positions, *, material: str, orientations=None, velocities=None,
                      angular_velocities=None) -> np.ndarray:
        """Add convex polyhedra of one shape: ``positions`` (n, 3) are centroids (m); ``orientations`` (n, 4) unit
        quaternions (x, y, z, w) rotating the shape's body (principal) frame into the world (default identity).
        Returns their particle ids."""
        p = np.atleast_2d(np.asarray(positions, dtype=np.float64))
        n = p.shape[0]
        first = self.positions.shape[0]
        q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)) if orientations is None else np.array(
            np.broadcast_to(np.asarray(orientations, float), (n, 4)))
        norm = np.linalg.norm(q, axis=1)
        bad = np.flatnonzero(~(np.isfinite(norm) & (norm > 0.0)))
        if bad.size:
            raise ScenarioError(f"particles[{first + bad[0]}].orientation", "must be a non-zero quaternion (x, y, z, w)")
        ids = self.add_spheres(p, shape.bounding_radius, material=material, velocities=velocities,
                               angular_velocities=angular_velocities)
        self.particle_shape[ids] = self.add_shape(shape)
        self.orientations[ids] = q / norm[:, None]
        return ids

    def add_plane(self, point, normal, *, name: str = "") -> int:
        wall = Plane(tuple(point), tuple(normal), name)
        wall.validate(f"walls[{len(self.walls)}]")
        self.walls.append(wall)
        return len(self.walls) - 1

    def add_polygon(self, vertices, *, name: str = "") -> int:
        wall = Polygon([tuple(v) for v in vertices], name)
        wall.validate(f"walls[{len(self.walls)}]")
        self.walls.append(wall)
        return len(self.walls) - 1

    def add_box(self, lo, hi, *, open_top: bool = True, up: int = 1, name: str = "box") -> list[int]:
        """A rectangular container of infinite planes with inward normals; ``up`` is the axis of the open top."""
        lo = _vec3(lo, f"{name}.lo")
        hi = _vec3(hi, f"{name}.hi")
        if np.any(hi <= lo):
            raise ScenarioError(f"{name}.hi", f"must exceed lo in every axis, got {hi.tolist()}")
        ids = []
        for axis in range(3):
            for side, point in ((0, lo), (1, hi)):
                if open_top and axis == up and side == 1:
                    continue
                nrm = np.zeros(3)
                nrm[axis] = 1.0 if side == 0 else -1.0
                ids.append(self.add_plane(point, nrm, name=f"{name}.{'xyz'[axis]}{'-+'[side]}"))
        return ids

    def add_inlet(self, inlet: Inlet) -> int:
        if inlet.shape is not None:
            self.add_shape(inlet.shape)
        inlet.validate(f"inlets[{len(self.inlets)}]", {m.name: k for k, m in enumerate(self.materials)})
        self.inlets.append(inlet)
        return len(self.inlets) - 1

    # ---- derived ----------------------------------------------------------------------------------------------
    @property
    def n_initial(self) -> int:
        return int(self.positions.shape[0])

    @property
    def capacity(self) -> int:
        """Largest number of particles the run will hold (initial plus every inlet's total)."""
        return self.n_initial + sum(int(i.total) for i in self.inlets)

    def max_radius(self) -> float:
        r = [float(self.radii.max())] if self.n_initial else []
        r += [i.radius_range()[1] for i in self.inlets]
        return max(r) if r else 0.0

    def min_radius(self) -> float:
        r = [float(self.radii.min())] if self.n_initial else []
        r += [i.radius_range()[0] for i in self.inlets]
        return min(r) if r else 0.0

    def validate(self) -> None:
        """Check the whole scene; raises ScenarioError naming the field."""
        if not self.materials:
            raise ScenarioError("materials", "at least one material is required")
        g = _vec3(self.gravity, "gravity")
        del g
        if self.capacity == 0:
            raise ScenarioError("particles", "the scene has no particles and no inlet")
        if self.particle_particle is None:
            raise ScenarioError("contact.particle_particle", "missing contact parameters")
        if self.walls and self.particle_wall is None:
            raise ScenarioError("contact.particle_wall", "missing contact parameters (the scene has walls)")
        needs_e = [c for c in (self.particle_particle, self.particle_wall) if c is not None and c.model == "hertz"]
        if needs_e:
            for k, m in enumerate(self.materials):
                if m.youngs_modulus is None or m.poisson_ratio is None:
                    raise ScenarioError(f"materials.{m.name}.youngs_modulus",
                                        "the Hertz-Mindlin law needs youngs_modulus and poisson_ratio")
        for k, w in enumerate(self.walls):
            w.validate(f"walls[{k}]")
        if self.has_polyhedra:
            if np.any(self.particle_shape < 0) or any(i.shape is None for i in self.inlets):
                raise ScenarioError("particles", "a scene with both spheres and polyhedra (or polyhedra and a sphere "
                                    "inlet) is not supported yet")
            for key, c in (("particle_particle", self.particle_particle), ("particle_wall", self.particle_wall)):
                if c is not None and c.model not in ("volume", "depth", "energy"):
                    raise ScenarioError(f"contact.{key}.model",
                                        f"polyhedra take 'volume', 'depth' or 'energy', got {c.model!r}")
            if not (self.inertia_factor > 0.0):
                raise ScenarioError("inertia_factor", f"must be > 0, got {self.inertia_factor!r}")
        else:
            for key, c in (("particle_particle", self.particle_particle), ("particle_wall", self.particle_wall)):
                if c is not None and c.model not in ("linear", "hertz"):  # volume, depth, energy: polyhedra
                    raise ScenarioError(f"contact.{key}.model", f"spheres take 'linear' or 'hertz', got {c.model!r}")

    @property
    def has_polyhedra(self) -> bool:
        return bool(np.any(self.particle_shape >= 0)) or any(i.shape is not None for i in self.inlets)
