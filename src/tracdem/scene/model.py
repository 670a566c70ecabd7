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
- ``MeshWall(mesh)``: a triangle mesh (``tracdem.walls.mesh``: STL, OBJ or arrays), one-sided (its normals point
  to the particles' side) unless declared two-sided; see ``tracdem.collide.walls`` for its contacts.
Each wall may move (``motion``: ``tracdem.walls.motion``: linear, rotation, sinusoid, time table); its pose is an
exact function of time. Each wall has an id (its index in ``Scene.walls``) that contacts refer to; a mesh wall's
contacts also name the triangle (its index in the cleaned mesh, ``TriangleMesh.triangles``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, Sequence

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
    """One contact parameter set: the default of all particle-particle or all particle-wall contacts, or of the
    pairs a ``ContactPair`` names.

    model: a normal law of ``tracdem.laws.registry`` (``laws_table()`` lists them): for spheres "linear"
    (spring-dashpot, k_n/k_t in N/m) or "hertz" (Hertz-Mindlin from the materials' E and nu); for polyhedra
    "volume" (the paper's overlap-volume law F_n = k_n V, k_n = k_v and k_t = k_t,v in N/m^3, effective
    stiffnesses k_v A and k_t,v A), "depth" (F_n = k_n V / A, k_n and k_t in N/m) or "energy" (after Feng 2021:
    force and torque from the potential W(V) = k_v V^2 / (2 A_ref), see tracdem.laws.polyhedra).
    restitution: e in (0, 1]; damping c_n = 2 zeta sqrt(k m*), zeta = -ln e / sqrt(pi^2 + ln^2 e).
    friction_static, friction_kinetic: Coulomb mu_s >= mu_k >= 0 (mu_k defaults to mu_s).
    rolling_friction: dimensionless mu_r of the constant directional rolling torque.
    tangential_damping: c_t / c_n for the linear law (LIGGGHTS' gammat = gamman / 2 is 0.5).
    area: "geometric" (circle where the sphere surfaces intersect) or "hertz" (a^2 = R* d).
    cohesion: None, or a cohesion law of the registry with its parameters, as a mapping
    (``{"model": "sjkr", "energy_density": 1e5}``) or that law's schema object; validated into the schema object.
    """

    model: str = "linear"
    k_n: float = 0.0
    k_t: float | None = None
    restitution: float = 1.0
    friction_static: float | None = None
    friction_kinetic: float | None = None
    rolling_friction: float = 0.0
    tangential_damping: float = 0.5
    area: Literal["geometric", "hertz"] = "geometric"
    cohesion: Any = None

    def validate(self, where: str) -> None:
        from tracdem.laws.registry import COHESION, NORMAL

        if self.model not in NORMAL:
            names = ", ".join(repr(n) for n in NORMAL)
            raise ScenarioError(f"{where}.model", f"must be one of {names}, got {self.model!r}")
        if self.area not in ("geometric", "hertz"):
            raise ScenarioError(f"{where}.area", f"must be 'geometric' or 'hertz', got {self.area!r}")
        if not self.law.needs_moduli:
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
        if self.cohesion is not None:
            c = self.cohesion
            name = c.get("model") if isinstance(c, dict) else getattr(c, "model", None)
            if name not in COHESION:
                known = ", ".join(repr(n) for n in COHESION) or "none registered"
                raise ScenarioError(f"{where}.cohesion.model", f"must be a cohesion law ({known}), got {name!r}")
            if isinstance(c, dict):
                from pydantic import ValidationError

                try:
                    self.cohesion = COHESION[name].schema.model_validate(c)
                except ValidationError as err:
                    first = err.errors()[0]
                    key = ".".join(str(x) for x in first["loc"])
                    raise ScenarioError(f"{where}.cohesion.{key}", first["msg"]) from None

    @property
    def law(self):
        """The normal law (``tracdem.laws.base.Law``) of this set."""
        from tracdem.laws.registry import NORMAL

        return NORMAL[self.model]

    @property
    def cohesion_law(self):
        """The cohesion law of this set, or None."""
        from tracdem.laws.registry import COHESION

        return None if self.cohesion is None else COHESION[self.cohesion.model]

    @property
    def mu_s(self) -> float:
        v = self.friction_static if self.friction_static is not None else self.friction_kinetic
        return float(v or 0.0)

    @property
    def mu_k(self) -> float:
        return float(self.friction_kinetic if self.friction_kinetic is not None else self.mu_s)

    @property
    def kt(self) -> float:
        return float(self.k_n if self.k_t is None else self.k_t) if not self.law.needs_moduli else 0.0

    @property
    def zeta(self) -> float:
        """Damping ratio from the restitution coefficient (0 for e = 1)."""
        le = math.log(float(self.restitution))
        return -le / math.sqrt(math.pi**2 + le * le)


#: the body kinds a ``ContactPair`` may name
BODY_KINDS = ("sphere", "polyhedron", "wall")


@dataclass
class ContactPair:
    """Contact parameters for the contacts between two materials and/or two body kinds.

    materials: two material names (a wall's material counts: walls may have one), or None for any; shapes: two of
    "sphere", "polyhedron", "wall", or None for any. A contact takes the most specific set that names it
    (materials and shapes > materials > shapes > the defaults ``particle_particle`` / ``particle_wall``) among
    those whose law serves its pair type (``tracdem.laws.registry``); see ``Scene.contact_for``.
    """

    model: ContactModel
    materials: tuple[str, str] | None = None
    shapes: tuple[str, str] | None = None

    def validate(self, where: str, materials: list[str]) -> None:
        if self.materials is None and self.shapes is None:
            raise ScenarioError(f"{where}.materials", "name the materials or the shapes the set is for "
                                "(the defaults are contact.particle_particle and contact.particle_wall)")
        if self.materials is not None:
            if len(self.materials) != 2:
                raise ScenarioError(f"{where}.materials", f"expected two material names, got {self.materials!r}")
            for m in self.materials:
                if m not in materials:
                    raise ScenarioError(f"{where}.materials", f"unknown material {m!r}; known: {materials}")
        if self.shapes is not None:
            if len(self.shapes) != 2 or any(k not in BODY_KINDS for k in self.shapes):
                raise ScenarioError(f"{where}.shapes", f"expected two of {list(BODY_KINDS)}, got {self.shapes!r}")
            if tuple(self.shapes) == ("wall", "wall"):
                raise ScenarioError(f"{where}.shapes", "walls do not touch each other")
        self.model.validate(f"{where}")

    def key(self) -> tuple:
        return (None if self.materials is None else tuple(sorted(self.materials)),
                None if self.shapes is None else tuple(sorted(self.shapes)))


def pair_type(kind_a: str, kind_b: str) -> str:
    """The pair type (``tracdem.laws.base.PAIR_TYPES``) of two body kinds."""
    order = {"sphere": 0, "polyhedron": 1, "wall": 2}
    a, b = sorted((kind_a, kind_b), key=order.__getitem__)
    return f"{a}-{b}"


def torque_point(wall) -> np.ndarray:
    """The point (m) a wall's torque is reported about: its ``torque_point``, else a rotating wall's axis point,
    else the origin."""
    if getattr(wall, "torque_point", None) is not None:
        return np.asarray(wall.torque_point, dtype=np.float64)
    m = getattr(wall, "motion", None)
    if m is not None and hasattr(m, "axis"):
        return np.asarray(m.point, dtype=np.float64)
    return np.zeros(3)


def _check_motion(motion, where: str, *, plane: bool = False) -> None:
    if motion is None:
        return
    from tracdem.walls.motion import MOTIONS, MotionError, Rotation

    if not isinstance(motion, tuple(MOTIONS.values())):
        raise ScenarioError(f"{where}.motion", f"expected one of {sorted(MOTIONS)} (tracdem.walls.motion), got "
                                               f"{type(motion).__name__}")
    try:
        motion.validate(f"{where}.motion")
    except MotionError as e:
        raise ScenarioError(e.field, e.message) from None
    if plane and isinstance(motion, Rotation):
        raise ScenarioError(f"{where}.motion", "an infinite plane cannot rotate (it would sweep the whole space); "
                                               "use a polygon or a mesh wall")


@dataclass
class Plane:
    """Infinite rigid plane through ``point`` (m); ``normal`` points into the particles' side."""

    point: Sequence[float]
    normal: Sequence[float]
    name: str = ""
    material: str | None = None
    motion: Any = None
    #: the point (m) the wall's torque is taken about (default: a rotating wall's axis point, else the origin)
    torque_point: Any = None

    def validate(self, where: str) -> None:
        _vec3(self.point, f"{where}.point")
        n = _vec3(self.normal, f"{where}.normal")
        if np.linalg.norm(n) == 0.0:
            raise ScenarioError(f"{where}.normal", "must not be zero")
        _check_motion(self.motion, where, plane=True)


@dataclass
class MeshWall:
    """A triangle mesh wall (``tracdem.walls.mesh.TriangleMesh``, metres, already scaled and placed); one-sided
    (the solid lies behind the triangles' normals) unless ``mesh.two_sided``."""

    mesh: Any
    name: str = ""
    material: str | None = None
    motion: Any = None
    #: degrees: neighbouring triangles whose normals differ by less form one surface (one contact per particle):
    #: a tessellated curve (a drum, a cone) rather than a crease at every edge (LIGGGHTS' ``curvature``)
    curvature: float = 0.25
    #: the point (m) the wall's torque is taken about (default: a rotating wall's axis point, else the origin)
    torque_point: Any = None

    @property
    def vertices(self) -> np.ndarray:
        return self.mesh.vertices

    def validate(self, where: str) -> None:
        _check_motion(self.motion, where)
        c = float(self.curvature)
        if not (math.isfinite(c) and 0.0 <= c < 90.0):
            raise ScenarioError(f"{where}.curvature", f"must be an angle in degrees, >= 0 and < 90, got "
                                                      f"{self.curvature!r}")


@dataclass
class Polygon:
    """Finite, planar, convex polygon, two-sided; ``vertices`` (k, 3) in m, k >= 3, in order around it."""

    vertices: Sequence[Sequence[float]]
    name: str = ""
    material: str | None = None
    motion: Any = None
    #: the point (m) the wall's torque is taken about (default: a rotating wall's axis point, else the origin)
    torque_point: Any = None

    def validate(self, where: str) -> None:
        _check_motion(self.motion, where)
        field = f"{where}.vertices"
        v = np.asarray(self.vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
            raise ScenarioError(field, "expected at least three finite (x, y, z) vertices")
        c = v - v.mean(axis=0)
        scale = float(np.max(np.linalg.norm(c, axis=1)))
        if not scale > 0.0:
            raise ScenarioError(field, "the vertices all coincide (zero area)")
        if np.linalg.svd(c / scale, compute_uv=False)[1] <= 1e-12:
            raise ScenarioError(field, "the vertices are collinear (zero area)")
        # the vertices span a plane; twice the signed area of the outline (Newell), zero for a symmetric bow-tie
        if np.linalg.norm(np.sum(np.cross(c, np.roll(c, -1, axis=0)), axis=0)) <= 1e-12 * scale * scale:
            raise ScenarioError(field, "the polygon crosses itself (its signed area is zero, as in a bow-tie); "
                                       "list the vertices in order around it")
        n = polygon_normal(v)
        if np.max(np.abs((v - v[0]) @ n)) > 1e-9 * scale:
            raise ScenarioError(field, "the polygon is not planar")
        k = v.shape[0]
        turning = 0.0
        for a in range(k):
            e0 = v[(a + 1) % k] - v[a]
            e1 = v[(a + 2) % k] - v[(a + 1) % k]
            turn = float(np.dot(np.cross(e0, e1), n))
            if turn < -1e-12 * scale * scale:
                raise ScenarioError(field, "the polygon crosses itself; list the vertices in order around it"
                                    if _crosses_itself(v, n) else
                                    "the polygon is not convex (or not ordered around it)")
            turning += float(np.arctan2(turn, float(np.dot(e0, e1))))
        if turning > 3.0 * np.pi:  # every turn one way, but round more than once: a star such as a pentagram
            raise ScenarioError(field, f"the polygon crosses itself (its outline winds "
                                       f"{round(turning / (2.0 * np.pi))} times around); list the vertices in "
                                       f"order around it")


def _crosses_itself(v: np.ndarray, n: np.ndarray) -> bool:
    """Whether two edges of the planar polygon ``v`` (k, 3), normal ``n``, that do not share a vertex cross."""
    u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    p = np.stack([v @ u, v @ np.cross(n, u)], axis=1)
    k = p.shape[0]

    def side(a, b, c) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    for i in range(k):
        a, b = p[i], p[(i + 1) % k]
        for j in range(i + 2, k):
            if (j + 1) % k == i:
                continue  # adjacent through the last vertex
            c, d = p[j], p[(j + 1) % k]
            if side(a, b, c) * side(a, b, d) < 0.0 and side(c, d, a) * side(c, d, b) < 0.0:
                return True
    return False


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
    #: parameter sets for named material pairs and/or body kinds (``ContactPair``), over the two defaults
    contact_pairs: list = field(default_factory=list)
    walls: list[Plane | Polygon | MeshWall] = field(default_factory=list)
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

    def set_contact_pair(self, model: ContactModel, *, materials: Sequence[str] | None = None,
                         shapes: Sequence[str] | None = None) -> int:
        """Parameters for the contacts between two materials (``("glass", "steel")``; a wall's material counts)
        and/or two body kinds (``("sphere", "polyhedron")``, kinds "sphere", "polyhedron", "wall"), over the
        defaults; see ``ContactPair`` for which set a contact takes. Returns the entry's index."""
        pair = ContactPair(model, None if materials is None else tuple(materials),
                           None if shapes is None else tuple(shapes))
        where = f"contact.pairs[{len(self.contact_pairs)}]"
        pair.validate(where, [m.name for m in self.materials])
        for k, other in enumerate(self.contact_pairs):
            if other.key() == pair.key():
                raise ScenarioError(f"{where}.materials", f"names the same pairs as contact.pairs[{k}]")
        self.contact_pairs.append(pair)
        return len(self.contact_pairs) - 1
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

    def _wall_material(self, material: str | None, where: str) -> str | None:
        if material is not None:
            self.material_index(material, f"{where}.material")
        return material

    def add_plane(self, point, normal, *, name: str = "", material: str | None = None, motion=None) -> int:
        """An infinite plane; ``material`` (a material name, optional) selects its contact parameters by material
        pair (``set_contact_pair``; with Hertz-Mindlin its E and nu enter E* and G*); without one the wall is
        rigid and takes ``particle_wall``. ``motion``: ``tracdem.walls.motion`` (Linear, Sinusoid, Table)."""
        where = f"walls[{len(self.walls)}]"
        wall = Plane(tuple(point), tuple(normal), name, self._wall_material(material, where), motion)
        wall.validate(where)
        self.walls.append(wall)
        return len(self.walls) - 1

    def add_polygon(self, vertices, *, name: str = "", material: str | None = None, motion=None) -> int:
        """A finite convex polygon; ``material`` and ``motion`` as for ``add_plane`` (polygons may rotate too)."""
        where = f"walls[{len(self.walls)}]"
        wall = Polygon([tuple(v) for v in vertices], name, self._wall_material(material, where), motion)
        wall.validate(where)
        self.walls.append(wall)
        return len(self.walls) - 1

    def add_mesh(self, mesh, *, triangles=None, scale: float = 1.0, translate=(0.0, 0.0, 0.0),
                 rotate=(0.0, 0.0, 0.0), two_sided: bool = False, name: str = "", material: str | None = None,
                 motion=None, curvature: float = 0.25) -> int:
        """A triangle mesh wall from an STL or OBJ file (``mesh`` a path: scaled, rotated (x, y, z angles in
        degrees) and translated as ``tracdem.walls.mesh.load_mesh``), from arrays (``mesh`` the vertices (n, 3) in
        metres and ``triangles`` (m, 3) indices), or a ``TriangleMesh``. Normals point to the particles' side
        (one-sided) unless ``two_sided``. ``curvature`` (degrees): neighbouring triangles bent by less are one
        surface (``MeshWall.curvature``). A bad mesh raises ``ScenarioError`` naming the file and the fault."""
        from tracdem.walls.mesh import MeshError, TriangleMesh, load_mesh, mesh_from_arrays

        where = f"walls[{len(self.walls)}]"
        try:
            if isinstance(mesh, TriangleMesh):
                tm = mesh
            elif triangles is not None:
                tm = mesh_from_arrays(mesh, triangles, two_sided=two_sided, name=name or where)
            else:
                tm = load_mesh(mesh, scale=scale, translate=translate, rotate=rotate, two_sided=two_sided)
        except MeshError as e:
            raise ScenarioError(f"{where}.file", str(e)) from None
        wall = MeshWall(tm, name, self._wall_material(material, where), motion, curvature=curvature)
        wall.validate(where)
        self.walls.append(wall)
        return len(self.walls) - 1

    def add_box(self, lo, hi, *, open_top: bool = True, up: int = 1, name: str = "box",
                material: str | None = None) -> list[int]:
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
                ids.append(self.add_plane(point, nrm, name=f"{name}.{'xyz'[axis]}{'-+'[side]}",
                                          material=material))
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
        """Check the whole scene; raises ScenarioError naming the field. Every contact the scene can form (each
        material pair of each pair type present, ``present_pairs``) must find a parameter set whose law serves
        it (``contact_for``), and a Hertz-Mindlin set needs E and nu of its materials.

        Then where the particles start (``check_setup``): a shape must fit the contact routines; no initial
        particle centre and no part of an inlet's insertion box may lie behind a plane wall; no two initial
        particles may coincide. Initial overlaps deeper than ``OVERLAP_WARN_FRACTION`` of a radius give an
        ``InitialOverlapWarning``."""
        if not self.materials:
            raise ScenarioError("materials", "at least one material is required")
        _vec3(self.gravity, "gravity")
        if self.capacity == 0:
            raise ScenarioError("particles", "the scene has no particles and no inlet")
        for key in ("particle_particle", "particle_wall"):
            if getattr(self, key) is not None:
                getattr(self, key).validate(f"contact.{key}")
        names = [m.name for m in self.materials]
        for k, cp in enumerate(self.contact_pairs):
            cp.validate(f"contact.pairs[{k}]", names)
        for k, w in enumerate(self.walls):
            w.validate(f"walls[{k}]")
            if w.material is not None:
                self.material_index(w.material, f"walls[{k}].material")
        if self.has_polyhedra and not (self.inertia_factor > 0.0):
            raise ScenarioError("inertia_factor", f"must be > 0, got {self.inertia_factor!r}")
        from tracdem.laws.registry import laws_serving

        for ptype, a, b in self.present_pairs():
            found = self.contact_for(ptype, a, b)
            if found is None:
                self._no_parameters(ptype, a, b, laws_serving(ptype))
            model, where = found
            if model.law.needs_moduli:
                for m in (a, b):
                    if m is None:
                        continue
                    mat = self.materials[self.material_index(m)]
                    if mat.youngs_modulus is None or mat.poisson_ratio is None:
                        raise ScenarioError(f"materials.{m}.youngs_modulus",
                                            f"the Hertz-Mindlin law ({where}) needs youngs_modulus and poisson_ratio")
        check_setup(self)

    def _no_parameters(self, ptype: str, a: str, b: str | None, laws: list[str]) -> None:
        wall = ptype.endswith("-wall")
        default = "particle_wall" if wall else "particle_particle"
        other = (f"walls of material {b!r}" if b is not None else "walls without a material") if wall else repr(b)
        given = getattr(self, default)
        serves = " or ".join(repr(n) for n in laws)
        if given is not None:
            kinds = ptype.split("-")
            raise ScenarioError(f"contact.{default}.model",
                                f"{given.model!r} does not serve {ptype} contacts ({a!r} against {other}); "
                                f"{kinds[0]} contacts take {serves}: add a [[contact.pairs]] entry with "
                                f"shapes = {kinds} and one of those laws")
        if wall:
            raise ScenarioError("contact.particle_wall", f"missing contact parameters (the scene has walls): no set "
                                f"for {ptype} contacts of {a!r} against {other}; add [contact.particle_wall]")
        raise ScenarioError("contact.particle_particle", f"missing contact parameters: no set for {ptype} contacts "
                            f"of {a!r} against {other}; add [contact.particle_particle] or a [[contact.pairs]] "
                            f"entry with materials = [{a!r}, {b!r}] ({serves})")

    def contact_for(self, ptype: str, mat_a: str, mat_b: str | None) -> tuple[ContactModel, str] | None:
        """The parameter set of a contact of pair type ``ptype`` (``tracdem.laws.base.PAIR_TYPES``) between a
        body of material ``mat_a`` and one of ``mat_b`` (for a wall: its material, None for a rigid wall without
        one), with where it comes from (``contact.pairs[k]`` or the default), or None.

        The rule: of the sets that name this contact (``ContactPair``: both materials and/or both body kinds) and
        whose law serves ``ptype``, the most specific (materials and shapes, then materials, then shapes); else
        the default (``particle_wall`` for wall contacts, ``particle_particle`` otherwise) if its law serves
        ``ptype``."""
        kinds = sorted(ptype.split("-"))
        mats = sorted([mat_a, mat_b], key=str) if mat_b is not None else None
        best, best_rank = None, -1
        for k, cp in enumerate(self.contact_pairs):
            if cp.materials is not None and (mats is None or sorted(cp.materials) != mats):
                continue
            if cp.shapes is not None and sorted(cp.shapes) != kinds:
                continue
            if not cp.model.law.serves(ptype):
                continue
            rank = 2 * (cp.materials is not None) + (cp.shapes is not None)
            if rank > best_rank:
                best, best_rank = (cp.model, f"contact.pairs[{k}]"), rank
        if best is not None:
            return best
        key = "particle_wall" if ptype.endswith("-wall") else "particle_particle"
        default = getattr(self, key)
        if default is not None and default.law.serves(ptype):
            return default, f"contact.{key}"
        return None

    def body_materials(self) -> dict[str, tuple[set, int]]:
        """Per particle kind ("sphere", "polyhedron"): the material names present (initial particles and inlets)
        and how many particles of that kind the run can hold."""
        out = {"sphere": (set(), 0), "polyhedron": (set(), 0)}
        for k in range(self.n_initial):
            kind = "sphere" if self.particle_shape[k] < 0 else "polyhedron"
            mats, n = out[kind]
            mats.add(self.materials[int(self.particle_material[k])].name)
            out[kind] = (mats, n + 1)
        for inlet in self.inlets:
            kind = "sphere" if inlet.shape is None else "polyhedron"
            mats, n = out[kind]
            if inlet.total:
                mats.add(inlet.material)
            out[kind] = (mats, n + int(inlet.total))
        return out

    def present_pairs(self) -> list[tuple[str, str, str | None]]:
        """Every (pair type, material a, material b) the scene can form: particle pairs of the kinds and materials
        present (a kind with one particle does not meet itself), and each particle material against each wall
        material (None: a wall without a material)."""
        bodies = self.body_materials()
        out = []
        kinds = [k for k in ("sphere", "polyhedron") if bodies[k][1] > 0]
        for ia, ka in enumerate(kinds):
            for kb in kinds[ia:]:
                if ka == kb and bodies[ka][1] < 2:
                    continue
                ma, mb = sorted(bodies[ka][0]), sorted(bodies[kb][0])
                for a in ma:
                    for b in mb:
                        if ka == kb and b < a:
                            continue
                        out.append((pair_type(ka, kb), a, b))
        wall_mats = sorted({w.material for w in self.walls}, key=lambda m: (m is not None, m or ""))
        for ka in kinds:
            for a in sorted(bodies[ka][0]):
                for b in wall_mats:
                    out.append((pair_type(ka, "wall"), a, b))
        return out

    @property
    def has_spheres(self) -> bool:
        return bool(np.any(self.particle_shape < 0)) or any(i.shape is None and i.total for i in self.inlets)

    @property
    def has_polyhedra(self) -> bool:
        return bool(np.any(self.particle_shape >= 0)) or any(i.shape is not None for i in self.inlets)


# ---- set-up checks of Scene.validate: the shapes, and where the particles start ---------------------------------
#: centres closer than this fraction of the smaller radius count as coincident (refused), and a centre more than
#: this fraction of its radius behind a plane counts as behind it (refused)
COINCIDENT_RTOL = 1e-9
#: initial overlaps deeper than this fraction of the smaller radius give an ``InitialOverlapWarning``
OVERLAP_WARN_FRACTION = 0.05
# initial pairs closer than the overlap threshold (estimated from a sample) beyond which they are estimated, not
# listed one by one (memory: 16 bytes a pair)
_MAX_LISTED_PAIRS = 10_000_000
# work per polyhedron pair (vertices x face normals) above which its overlap stays the bounding spheres'
_MAX_SAT_WORK = 1_000_000


class InitialOverlapWarning(UserWarning):
    """The initial particles overlap each other or a plane wall by more than ``OVERLAP_WARN_FRACTION`` of a radius.
    The first steps turn the stored elastic energy into motion (particles are shot apart, some out of their
    container), so the first frames measure that, not the set-up."""


def check_setup(scene: Scene) -> None:
    """The checks ``Scene.validate`` runs last (see there); raises ``ScenarioError`` naming
    ``particles[id].positions``, ``particles[id].shape``, ``inlets[k]`` or ``inlets[k].shape``.

    A scene that passed is not checked again until its particles, walls, inlets or shapes change (a scenario's
    scene is validated on loading and again by ``Simulation``; a million particles take a few seconds)."""
    key = _setup_key(scene)
    if getattr(scene, "_setup_checked", None) == key:
        return
    _check_shapes(scene)
    _check_domain(scene)
    tree = _check_coincident(scene)
    _warn_overlaps(scene, tree)
    scene._setup_checked = key


def _setup_key(scene: Scene) -> bytes:
    """A digest of what ``check_setup`` looks at."""
    import hashlib

    h = hashlib.blake2b(digest_size=16)
    for a in (scene.positions, scene.radii, scene.orientations, scene.particle_shape):
        h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr(a.shape).encode())
    walls = [(type(w).__name__, w.name, np.asarray(getattr(w, "point", ()), float).tolist(),
              np.asarray(getattr(w, "normal", ()), float).tolist(),
              np.asarray(getattr(w, "vertices", ()), float).tolist()) for w in scene.walls]
    inlets = [(np.asarray(i.lo, float).tolist(), np.asarray(i.hi, float).tolist(), i.radius_range(), int(i.total),
               id(i.shape)) for i in scene.inlets]
    h.update(repr((walls, inlets, [(id(sh), sh.n_vertices, sh.n_faces) for sh in scene.shapes])).encode())
    return h.digest()


def _fmt(v) -> str:
    return "[" + ", ".join(f"{float(x):.6g}" for x in v) + "]"


def _check_shapes(scene: Scene) -> None:
    """Every shape must fit the fixed buffers of the contact routines (``tracdem.shapes.overlap``)."""
    if not scene.shapes:
        return
    from tracdem.shapes.overlap import MAX_FACES, MAX_POLY, MAX_VERTS

    for k, sh in enumerate(scene.shapes):
        big_face = max(len(f) for f in sh.faces)
        if sh.n_vertices <= MAX_VERTS and sh.n_faces <= MAX_FACES and big_face <= MAX_POLY // 2:
            continue
        users = np.flatnonzero(scene.particle_shape == k)
        inlets = [i for i, inlet in enumerate(scene.inlets) if inlet.shape is sh]
        where = (f"particles[{users[0]}].shape" if users.size else f"inlets[{inlets[0]}].shape" if inlets
                 else f"shapes[{k}]")
        raise ScenarioError(where, f"the shape has {sh.n_vertices:,} vertices and {sh.n_faces:,} faces (the "
                                   f"largest of {big_face} vertices); the contact routines take at most "
                                   f"{MAX_VERTS} vertices and {MAX_FACES} faces of at most {MAX_POLY // 2} "
                                   f"vertices: simplify the shape (fewer points, or a decimated mesh)")
    # polyhedra meet a polygon wall through the solid prism over it (tracdem.engine.model.wall_prisms): a k-gon
    # makes a prism of 2k vertices and k + 2 faces, whose caps have k vertices
    limit = min(MAX_VERTS // 2, MAX_FACES - 2, MAX_POLY // 2)
    for k, w in enumerate(scene.walls):
        if isinstance(w, Polygon) and len(w.vertices) > limit:
            raise ScenarioError(f"walls[{k}].vertices",
                                f"a polygon wall of {len(w.vertices)} vertices in a scene with polyhedra: they meet "
                                f"it through the solid prism over it, which the contact routines take for polygons "
                                f"of at most {limit} vertices; split the wall into smaller polygons")


def _plane_arrays(scene: Scene) -> tuple[list[int], np.ndarray, np.ndarray]:
    """The plane walls: their ids, points (m, 3) and unit normals (m, 3)."""
    ids = [j for j, w in enumerate(scene.walls) if isinstance(w, Plane)]
    pts = np.array([scene.walls[j].point for j in ids], dtype=np.float64).reshape(-1, 3)
    nrm = np.array([scene.walls[j].normal for j in ids], dtype=np.float64).reshape(-1, 3)
    if ids:
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return ids, pts, nrm


def _plane_text(scene: Scene, j: int) -> str:
    w = scene.walls[j]
    n = np.asarray(w.normal, float)
    label = w.name or f"walls[{j}]"
    return f"{label} (through {_fmt(w.point)}, normal {_fmt(n / np.linalg.norm(n))})"


def _check_domain(scene: Scene) -> None:
    """No initial centre and no part of an inlet's insertion box behind a plane wall. The solid of a plane is the
    half-space behind its normal, so a particle that starts there is pushed out through the plane at once by a
    force of its whole depth (a blow-up a few steps later); polygons bound no region and are not checked."""
    ids, pts, nrm = _plane_arrays(scene)
    if not ids:
        return
    offsets = np.einsum("ij,ij->i", pts, nrm)
    n = scene.n_initial
    if n:
        for start in range(0, n, 1 << 18):  # bounded memory for large scenes
            pos = scene.positions[start:start + (1 << 18)]
            s = pos @ nrm.T - offsets  # signed distance of each centre from each plane (m)
            behind = s < -COINCIDENT_RTOL * scene.radii[start:start + len(pos), None]
            if not behind.any():
                continue
            rows = np.flatnonzero(behind.any(axis=1))
            i = int(rows[0])
            k = int(np.argmin(s[i]))
            count = int(np.count_nonzero(np.any(scene.positions[start:] @ nrm.T - offsets
                                                < -COINCIDENT_RTOL * scene.radii[start:, None], axis=1)))
            more = (f"; {count - 1:,} more initial particle{'s start' if count > 2 else ' starts'} behind a plane "
                    f"wall" if count > 1 else "")
            i += start
            kind = "centroid" if scene.particle_shape[i] >= 0 else "centre"
            raise ScenarioError(f"particles[{i}].positions",
                                f"particle {i} at {_fmt(scene.positions[i])} starts behind the plane wall "
                                f"{_plane_text(scene, ids[k])}: its {kind} lies {-s[i - start, k]:.4g} m on the "
                                f"solid side (particles start on the side the normal points to){more}")
    for q, inlet in enumerate(scene.inlets):
        if not inlet.total:
            continue
        r = inlet.radius_range()[0]
        lo = np.asarray(inlet.lo, float) + r  # inserted centres lie in [lo + r, hi - r]
        hi = np.asarray(inlet.hi, float) - r
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        lowest = mid @ nrm.T - offsets - np.abs(nrm) @ half  # the box's lowest signed distance from each plane
        k = int(np.argmin(lowest))
        if lowest[k] < -COINCIDENT_RTOL * r:
            raise ScenarioError(f"inlets[{q}]",
                                f"part of the insertion box lies behind the plane wall "
                                f"{_plane_text(scene, ids[k])}: "
                                f"the inserted centres (from lo + r = {_fmt(lo)} to hi - r = {_fmt(hi)}) reach "
                                f"{-lowest[k]:.4g} m into its solid side, and a particle inserted there would be "
                                f"pushed out through the plane at once; keep the box on the side the normal "
                                f"points to")


def _check_coincident(scene: Scene):
    """No two initial particles at one point (centres closer than ``COINCIDENT_RTOL`` of the smaller radius): two
    spheres there have no contact normal and pass through each other. Returns the k-d tree of the centres (None
    below two particles)."""
    n = scene.n_initial
    if n < 2:
        return None
    from scipy.spatial import cKDTree

    pos, r = scene.positions, scene.radii
    tree = cKDTree(pos, balanced_tree=False, compact_nodes=False)  # built 3x faster, queried as fast here
    # each centre's nearest other centre within the tolerance (the first hit is itself, or a twin: then the other)
    d, nb = tree.query(pos, k=2, distance_upper_bound=COINCIDENT_RTOL * float(r.max()))
    me = nb[:, 0] == np.arange(n)
    other = np.where(me, nb[:, 1], nb[:, 0])
    dist = np.where(me, d[:, 1], d[:, 0])  # inf where there is none
    bad = dist < COINCIDENT_RTOL * np.minimum(r, r[np.minimum(other, n - 1)])
    if bad.any():
        ids = np.flatnonzero(bad)
        first = int(ids[np.argmin(np.maximum(ids, other[ids]))])  # the pair whose later particle comes first
        i, j = sorted((first, int(other[first])))
        count = int(bad.sum())
        more = (f"; {count:,} initial particles in all share their position with another" if count > 2 else "")
        raise ScenarioError(f"particles[{j}].positions",
                            f"particle {j} at {_fmt(pos[j])} coincides with particle {i} (centres "
                            f"{float(np.linalg.norm(pos[j] - pos[i])):.3g} m apart, under {COINCIDENT_RTOL:g} of "
                            f"the radius): two particles at one point exert no force on each other and pass "
                            f"through each other{more}")
    return tree


def _rotations(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of unit quaternions (n, 4) (x, y, z, w): world = R @ body."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=1)], axis=1)


def _pair_depths(scene: Scene, a: np.ndarray, b: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Refine the bounding-sphere overlap ``depth`` of pairs (a, b) with a polyhedron: a separating-axis bound
    over the face normals (both shapes' for two polyhedra, the polyhedron's for a sphere), an upper bound of the
    depth that is exact for face contacts and 0 for a face resting on a face. Pairs whose shapes are too large
    (``_MAX_SAT_WORK``) keep the bounding spheres'."""
    shape = scene.particle_shape
    out = depth.copy()
    poly = (shape[a] >= 0) | (shape[b] >= 0)
    if not poly.any():
        return out
    a, b = np.where(shape[a] >= 0, a, b), np.where(shape[a] >= 0, b, a)  # a: a polyhedron
    pos, q = scene.positions, scene.orientations
    keys = np.stack([shape[a], shape[b]], axis=1)
    for sa, sb in {tuple(k) for k in keys[poly].tolist()}:
        A = scene.shapes[sa]
        rows = np.flatnonzero(poly & (keys[:, 0] == sa) & (keys[:, 1] == sb))
        if sb < 0:  # sphere (b) against polyhedron (a): centre against the face planes
            work = A.n_faces
        else:
            B = scene.shapes[sb]
            work = (A.n_vertices + B.n_vertices) * (A.n_faces + B.n_faces)
        if work > _MAX_SAT_WORK:
            continue
        for c0 in range(0, len(rows), max(1, _MAX_SAT_WORK // max(work, 1))):
            rr = rows[c0:c0 + max(1, _MAX_SAT_WORK // max(work, 1))]
            ra = _rotations(q[a[rr]])
            na = np.einsum("pij,fj->pfi", ra, A.face_normals)  # world normals (P, F, 3)
            if sb < 0:
                oa = A.face_offsets[None] + np.einsum("pfi,pi->pf", na, pos[a[rr]])
                s = np.max(np.einsum("pfi,pi->pf", na, pos[b[rr]]) - oa, axis=1)
                out[rr] = scene.radii[b[rr]] - s
                continue
            rb = _rotations(q[b[rr]])
            nb = np.einsum("pij,fj->pfi", rb, B.face_normals)
            va = np.einsum("pij,vj->pvi", ra, A.vertices) + pos[a[rr], None]
            vb = np.einsum("pij,vj->pvi", rb, B.vertices) + pos[b[rr], None]
            axes = np.concatenate([na, nb], axis=1)
            pa = np.einsum("pvi,pni->pvn", va, axes)
            pb = np.einsum("pvi,pni->pvn", vb, axes)
            gap = np.minimum(pa.max(axis=1), pb.max(axis=1)) - np.maximum(pa.min(axis=1), pb.min(axis=1))
            out[rr] = gap.min(axis=1)
    return out


def _wall_depths(scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Initial overlaps with the plane walls beyond ``OVERLAP_WARN_FRACTION`` of the radius: (particle, plane
    index into ``_plane_arrays``, depth m). Spheres: radius minus the centre's distance; polyhedra: the depth of
    their deepest vertex (exact)."""
    ids, pts, nrm = _plane_arrays(scene)
    n = scene.n_initial
    if not ids or not n:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    s = scene.positions @ nrm.T - np.einsum("ij,ij->i", pts, nrm)
    r = scene.radii
    i, k = np.nonzero(r[:, None] - s > OVERLAP_WARN_FRACTION * r[:, None])
    depth = r[i] - s[i, k]
    shape = scene.particle_shape[i]
    for sh in np.unique(shape[shape >= 0]):
        rows = np.flatnonzero(shape == sh)
        verts = scene.shapes[sh].vertices
        for c0 in range(0, len(rows), max(1, _MAX_SAT_WORK // len(verts))):
            rr = rows[c0:c0 + max(1, _MAX_SAT_WORK // len(verts))]
            rot = _rotations(scene.orientations[i[rr]])
            n_body = np.einsum("pji,pj->pi", rot, nrm[k[rr]])  # the plane normal in each body frame
            depth[rr] = -(np.min(verts @ n_body.T, axis=0) + s[i[rr], k[rr]])
    keep = depth > OVERLAP_WARN_FRACTION * r[i]
    return i[keep], k[keep], depth[keep]


def _warn_overlaps(scene: Scene, tree) -> None:
    """``InitialOverlapWarning`` when initial particles overlap each other (bounding spheres first; polyhedra then
    by ``_pair_depths``) or a plane wall (``_wall_depths``) by more than ``OVERLAP_WARN_FRACTION`` of the smaller
    radius."""
    import warnings

    f = OVERLAP_WARN_FRACTION
    pos, r = scene.positions, scene.radii
    parts, poly_note = [], False
    if tree is not None:
        reach = (2.0 - f) * float(r.max())  # no pair farther apart overlaps by more than f of the smaller radius
        n = scene.n_initial
        # the number of close pairs, estimated from a sample first: a dense heap would list billions
        sample = np.random.default_rng(0).choice(n, size=min(n, 2000), replace=False)
        around = tree.query_ball_point(pos[sample], reach, return_length=True) - 1
        n_close = int(round(float(np.mean(around)) * n / 2.0))
        if n_close <= _MAX_LISTED_PAIRS:
            pairs = tree.query_pairs(reach, output_type="ndarray")
            a, b = pairs[:, 0], pairs[:, 1]
            rmin = np.minimum(r[a], r[b])
            depth = r[a] + r[b] - np.linalg.norm(pos[a] - pos[b], axis=1)
            keep = depth > f * rmin
            a, b, depth, rmin = a[keep], b[keep], depth[keep], rmin[keep]
            if a.size and np.any(scene.particle_shape[np.concatenate([a, b])] >= 0):
                poly_note = True
                depth = _pair_depths(scene, a, b, depth)
                keep = depth > f * rmin
                a, b, depth, rmin = a[keep], b[keep], depth[keep], rmin[keep]
            if a.size:
                w = int(np.argmax(depth / rmin))
                i, j = sorted((int(a[w]), int(b[w])))
                parts.append(f"{a.size:,} pair{'s' if a.size > 1 else ''} of initial particles "
                             f"overlap{'' if a.size > 1 else 's'} by more "
                             f"than {f:.0%} of the smaller radius (the largest by {depth[w] / rmin[w]:.0%}: "
                             f"particles {i} and {j} at {_fmt(pos[i])} and {_fmt(pos[j])})")
        else:  # far too dense: estimate, do not list
            poly_note = poly_note or bool(np.any(scene.particle_shape >= 0))
            parts.append(f"about {n_close:,} pairs of initial particles lie closer than {2 - f:g} times the "
                         f"largest radius (bounding spheres for polyhedra): they overlap")
    pi, pk, pd = _wall_depths(scene)
    if pi.size:
        ids = _plane_arrays(scene)[0]
        w = int(np.argmax(pd / r[pi]))
        i = int(pi[w])
        many = pi.size > 1
        parts.append(f"{pi.size:,} initial particle{'s' if many else ''} overlap{'' if many else 's'} a plane wall"
                     f" by more than {f:.0%} of {'their' if pi.size > 1 else 'its'} radius (the "
                     f"largest by {pd[w] / r[i]:.0%}: particle {i} at {_fmt(pos[i])} and the plane "
                     f"{scene.walls[ids[int(pk[w])]].name or f'walls[{ids[int(pk[w])]}]'})")
    if not parts:
        return
    note = (" Polyhedra count by the separating-axis bound over their face normals (bounding spheres where a "
            "shape is too large for it); the radius of a polyhedron is its bounding radius." if poly_note else "")
    message = (f"initial overlaps: {'; '.join(parts)}. Overlapping particles are pushed apart in the first steps, "
               f"some shot out of their container, and the first frames measure that, not the set-up: place them "
               f"apart (a lattice, with jitter, or rejection sampling).{note}")
    # issued from here (stacklevel 1) whoever calls validate: the default filter shows a message once per place
    warnings.warn(message, InitialOverlapWarning, stacklevel=1)
