"""The static model of a run, built once from a ``Scene``: what no step writes.

Per particle (in id order on the host, ``host``; in slot order on the device, the attributes named in
``PARTICLE_ARRAYS``): radius (m; a polyhedron's bounding radius), mass (kg), inverse mass, principal moments of
inertia (kg m^2, body frame), material index, shape index (-1: a sphere) and the reference area of the
energy-conserving law (m^2). The slots of the inlets' particles are reserved at set-up, their radii drawn then
from the inlets' generators. The device arrays follow the particles when the runner reorders them in memory
(``arrange``): a change of layout between steps, not of data.

Scene-wide: the parameter tables per pair type (``tracdem.laws.params``) and the kernels' variants they imply,
the walls (``tracdem.collide.spheres.Walls``) with, for polyhedron scenes, the polygon walls' solid prisms
(``wall_prisms``) in the shape table, gravity, the domain box of the cell grid and the box beyond which a
particle counts as blown up.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from tracdem.collide.spheres import Walls
from tracdem.core.types import Quat, Real, Vec3
from tracdem.laws.params import params_tables
from tracdem.scene.model import Plane, Polygon, Scene, polygon_normal

#: the per-particle arrays of the model: name -> device dtype
PARTICLE_ARRAYS = {"radius": Real, "mass": Real, "inv_mass": Real, "inertia": Vec3, "material": wp.int32,
                   "shape": wp.int32, "ref_area": Real}


def wall_prisms(scene: Scene, first_shape: int):
    """The solid prisms of the polygon walls for polyhedra (``tracdem.collide.polyhedra``): for each polygon two
    right prisms of depth 4 R_max (R_max the largest bounding radius of the scene's shapes; a particle whose centroid
    lies on one side reaches at most R_max into the other), one behind it (on -normal) and one in front, so that the
    two-sided polygon is solid on the side away from the particle. A particle pushed so deep that its centroid
    crosses the polygon's plane meets the other prism and is pushed on through (as a sphere is by a thin plate).
    Returns the shapes (to append to the ShapeTable from index ``first_shape``) and, per wall, two (shape index,
    position, quaternion) slots (-1 for planes)."""
    from tracdem.shapes.polyhedron import ConvexPolyhedron

    depth = 4.0 * max(s.bounding_radius for s in scene.shapes)
    shapes, slots = [], []
    for w in scene.walls:
        if isinstance(w, Plane):
            slots += [(-1, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))] * 2
            continue
        v = np.asarray(w.vertices, float)
        n = polygon_normal(v)
        for sign in (-1.0, 1.0):
            prism = ConvexPolyhedron.extruded(v, sign * depth * n)
            pos, quat = prism.input_pose()
            slots.append((first_shape + len(shapes), pos, quat))
            shapes.append(prism)
    return shapes, slots


def wall_arrays(scene: Scene, device, prism_slots=None) -> tuple[Walls, list[np.ndarray]]:
    """The walls on the device, and their points and normals on the host."""
    kinds, points, normals, vstart, vcount, verts = [], [], [], [], [], []
    names = [m.name for m in scene.materials]
    wall_mat = [-1 if w.material is None else names.index(w.material) for w in scene.walls]
    for w in scene.walls:
        if isinstance(w, Plane):
            n = np.asarray(w.normal, float)
            kinds.append(0)
            points.append(np.asarray(w.point, float))
            normals.append(n / np.linalg.norm(n))
            vstart.append(len(verts))
            vcount.append(0)
        else:
            v = np.asarray(w.vertices, float)
            kinds.append(1)
            points.append(v[0])
            normals.append(polygon_normal(v))
            vstart.append(len(verts))
            vcount.append(v.shape[0])
            verts.extend(v)
    walls = Walls()
    walls.count = len(kinds)
    walls.kind = wp.array(np.asarray(kinds, np.int32), dtype=wp.int32, device=device)
    walls.point = wp.array(np.asarray(points, float).reshape(-1, 3), dtype=Vec3, device=device)
    walls.normal = wp.array(np.asarray(normals, float).reshape(-1, 3), dtype=Vec3, device=device)
    walls.vstart = wp.array(np.asarray(vstart, np.int32), dtype=wp.int32, device=device)
    walls.vcount = wp.array(np.asarray(vcount, np.int32), dtype=wp.int32, device=device)
    walls.verts = wp.array(np.asarray(verts, float).reshape(-1, 3), dtype=Vec3, device=device)
    walls.material = wp.array(np.asarray(wall_mat or [-1], np.int32), dtype=wp.int32, device=device)
    slots = prism_slots or [(-1, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))] * max(1, 2 * len(kinds))
    walls.prism_shape = wp.array(np.array([s[0] for s in slots], np.int32), dtype=wp.int32, device=device)
    walls.prism_pos = wp.array(np.array([s[1] for s in slots], float).reshape(-1, 3), dtype=Vec3, device=device)
    walls.prism_quat = wp.array(np.array([s[2] for s in slots], float).reshape(-1, 4), dtype=Quat, device=device)
    return walls, [np.asarray(points, float).reshape(-1, 3), np.asarray(normals, float).reshape(-1, 3)]


class Model:
    """Static data of a run (see the module docstring). ``seed`` offsets the inlets' radius draws."""

    def __init__(self, scene: Scene, device, *, seed: int = 0):
        sc, d = scene, device
        self.scene = scene
        self.device = device
        radii = [sc.radii]
        mats = [sc.particle_material]
        #: the first reserved slot of each inlet
        self.inlet_slots: list[int] = []
        first = sc.n_initial
        for k, inlet in enumerate(sc.inlets):
            r0, r1 = inlet.radius_range()
            rng = np.random.default_rng([int(seed), int(inlet.seed), k, 0])
            radii.append(rng.uniform(r0, r1, int(inlet.total)) if r1 > r0 else np.full(int(inlet.total), r0))
            mats.append(np.full(int(inlet.total), sc.material_index(inlet.material), np.int32))
            self.inlet_slots.append(first)
            first += int(inlet.total)
        radius = np.concatenate(radii).astype(np.float64)
        material = np.concatenate(mats).astype(np.int32)
        shape = np.concatenate([sc.particle_shape] + [
            np.full(int(i.total), sc.shapes.index(i.shape) if i.shape is not None else -1, np.int32)
            for i in sc.inlets]).astype(np.int32)
        density = np.array([m.density for m in sc.materials])[material]
        mass = 4.0 / 3.0 * math.pi * radius**3 * density
        inertia = np.repeat((0.4 * mass * radius**2)[:, None], 3, axis=1)
        ref_area = np.pi * radius**2  # the energy law's reference area; spheres: unused
        self.polyhedra = sc.has_polyhedra
        #: spheres and polyhedra in one scene: the polyhedron kernel dispatches each pair on its two shapes
        self.mixed = bool(self.polyhedra and sc.has_spheres)
        prism_slots = None
        self.shape_table = None
        self.small_shapes = False
        if self.polyhedra:
            from tracdem.shapes.overlap import pack_shapes

            poly = shape >= 0  # a mixed scene keeps its spheres' mass and inertia
            mass[poly] = np.array([s.volume for s in sc.shapes])[shape[poly]] * density[poly]
            inertia[poly] = (np.array([s.inertia for s in sc.shapes])[shape[poly]] * density[poly][:, None]
                             * float(sc.inertia_factor))
            # reference area of the energy-conserving law: each polyhedron's largest face area (m^2)
            ref_area[poly] = np.array([float(np.max(s.face_areas())) for s in sc.shapes])[shape[poly]]
            prisms, prism_slots = wall_prisms(sc, len(sc.shapes))
            self.shape_table = pack_shapes(list(sc.shapes) + prisms, device=d)
            self.small_shapes = bool(np.all(self.shape_table.small.numpy() == 1))  # the smaller scratch suffices
        self.capacity = radius.shape[0]
        self.r_max = float(radius.max())
        #: the per-particle arrays in particle-id order
        self.host = {"radius": radius, "mass": mass, "inv_mass": 1.0 / mass, "inertia": inertia,
                     "material": material, "shape": shape, "ref_area": ref_area}
        self.arrange(np.arange(self.capacity))
        self.params = params_tables(sc, d)
        self.walls, self.wall_np = wall_arrays(sc, d, prism_slots)
        self.n_walls = len(sc.walls)
        self.n_materials = len(sc.materials)
        self.gravity = wp.vec3d(*np.asarray(sc.gravity, float))
        # the kernels' variants, from the parameter tables of the pairs the scene forms
        self.rolling = bool(self.params.rolling)
        self.cohesive = bool(self.params.cohesive)
        fast = not self.rolling and not self.cohesive
        #: the sphere kernel's fast variant: every sphere pair of one linear set, no rolling resistance anywhere
        self.linear_pairs = bool(fast and self.params.uniform_linear("sphere-sphere"))
        #: and of the sphere-wall kernel: linear wall contacts, no rolling resistance or cohesion anywhere
        self.linear_walls = bool(fast and self.params.linear_walls("sphere-wall"))
        # domain box for the cell grid: initial particles, inlets, finite walls and plane anchors
        pts = [sc.positions - sc.radii[:, None], sc.positions + sc.radii[:, None]] if sc.n_initial else []
        for inlet in sc.inlets:
            pts += [np.asarray(inlet.lo, float)[None], np.asarray(inlet.hi, float)[None]]
        for w in sc.walls:
            pts.append(np.asarray(w.point if isinstance(w, Plane) else w.vertices, float).reshape(-1, 3))
        allp = np.vstack(pts)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        pad = 2.0 * self.r_max
        self.domain_lo, self.domain_hi = lo - pad, hi + pad
        span = float(np.max(self.domain_hi - self.domain_lo))
        self.sanity_lo = wp.vec3d(*(self.domain_lo - 100.0 * span))
        self.sanity_hi = wp.vec3d(*(self.domain_hi + 100.0 * span))

    def arrange(self, slot_id: np.ndarray) -> None:
        """Put the per-particle device arrays in slot order: slot s holds particle ``slot_id[s]`` (between steps)."""
        for name, dtype in PARTICLE_ARRAYS.items():
            setattr(self, name, wp.array(np.ascontiguousarray(self.host[name][slot_id]), dtype=dtype,
                                         device=self.device))

    def wall_polygons(self) -> list[np.ndarray]:
        """Every wall as a polygon for pictures (infinite planes as squares spanning the domain)."""
        out = []
        c = 0.5 * (self.domain_lo + self.domain_hi)
        size = float(np.max(self.domain_hi - self.domain_lo))
        for w in self.scene.walls:
            if isinstance(w, Polygon):
                out.append(np.asarray(w.vertices, float))
                continue
            n = np.asarray(w.normal, float) / np.linalg.norm(w.normal)
            p = c - np.dot(c - np.asarray(w.point, float), n) * n
            a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
            a /= np.linalg.norm(a)
            b = np.cross(n, a)
            h = 0.5 * size
            out.append(np.array([p - h * a - h * b, p + h * a - h * b, p + h * a + h * b, p - h * a + h * b]))
        return out
