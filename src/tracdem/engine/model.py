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

from tracdem.core.types import Real, Vec3
from tracdem.laws.params import params_tables
from tracdem.scene.model import MeshWall, Plane, Polygon, Scene
from tracdem.walls.primitives import build_walls

#: the per-particle arrays of the model: name -> device dtype
PARTICLE_ARRAYS = {"radius": Real, "mass": Real, "inv_mass": Real, "inertia": Vec3, "material": wp.int32,
                   "shape": wp.int32, "ref_area": Real}


def _wall_np(scene: Scene) -> list[np.ndarray]:
    """Each wall's reference point and normal on the host (a mesh: its first vertex and triangle normal)."""
    from tracdem.scene.model import polygon_normal

    points, normals = [], []
    for w in scene.walls:
        if isinstance(w, Plane):
            n = np.asarray(w.normal, float)
            points.append(np.asarray(w.point, float))
            normals.append(n / np.linalg.norm(n))
        elif isinstance(w, Polygon):
            v = np.asarray(w.vertices, float)
            points.append(v[0])
            normals.append(polygon_normal(v))
        else:
            v = w.mesh.vertices[w.mesh.triangles[0]]
            n = np.cross(v[1] - v[0], v[2] - v[0])
            points.append(v[0])
            normals.append(n / np.linalg.norm(n))
    return [np.asarray(points, float).reshape(-1, 3), np.asarray(normals, float).reshape(-1, 3)]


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
            # the walls' solid cells (tracdem.walls.primitives), depth 4 R_max: a particle whose centroid lies on
            # one side reaches at most R_max into the other
            depth = 4.0 * max(s.bounding_radius for s in sc.shapes)
            self.wallset, cells = build_walls(sc, d, cell_depth=depth, first_shape=len(sc.shapes))
            self.shape_table = pack_shapes(list(sc.shapes) + cells, device=d)
            self.small_shapes = bool(np.all(self.shape_table.small.numpy() == 1))  # the smaller scratch suffices
        self.capacity = radius.shape[0]
        self.r_max = float(radius.max())
        #: the per-particle arrays in particle-id order
        self.host = {"radius": radius, "mass": mass, "inv_mass": 1.0 / mass, "inertia": inertia,
                     "material": material, "shape": shape, "ref_area": ref_area}
        self.arrange(np.arange(self.capacity))
        self.params = params_tables(sc, d)
        if not self.polyhedra:
            self.wallset, _ = build_walls(sc, d)
        #: the wall primitives (tracdem.collide.walls.Walls) and their motions (tracdem.walls.motion.Motions)
        self.walls, self.motion = self.wallset.walls, self.wallset.motion
        self.n_walls = len(sc.walls)
        self.n_prims = self.wallset.n_prims
        #: some wall moves: its pose is computed each step (move_walls)
        self.moving_walls = self.wallset.moving
        self.wall_np = _wall_np(sc)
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
            if w.motion is not None:  # the region a moving wall sweeps is not known here: a margin of its size
                from tracdem.walls.motion import Rotation

                p = pts[-1]
                if isinstance(w.motion, Rotation):
                    c = np.asarray(w.motion.point, float)
                    r = float(np.max(np.linalg.norm(p - c, axis=1)))
                    pts.append(np.vstack([c - r, c + r]))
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

    def wall_polygons(self, t: float = 0.0) -> list[np.ndarray]:
        """Every wall as a polygon for pictures (infinite planes as squares spanning the domain)."""
        out = []
        c = 0.5 * (self.domain_lo + self.domain_hi)
        size = float(np.max(self.domain_hi - self.domain_lo))
        from tracdem.walls.motion import transform

        for w in self.scene.walls:
            if isinstance(w, Polygon):
                out.append(transform(np.asarray(w.vertices, float), w.motion, t))
                continue
            if isinstance(w, MeshWall):
                out.extend(transform(w.mesh.vertices, w.motion, t)[w.mesh.triangles])
                continue
            n = np.asarray(w.normal, float) / np.linalg.norm(w.normal)
            p = c - np.dot(c - np.asarray(w.point, float), n) * n
            a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
            a /= np.linalg.norm(a)
            b = np.cross(n, a)
            h = 0.5 * size
            sq = np.array([p - h * a - h * b, p + h * a - h * b, p + h * a + h * b, p - h * a + h * b])
            out.append(transform(sq, w.motion, t))
        return out

    def wall_meshes(self, t: float = 0.0) -> list[tuple[np.ndarray, np.ndarray]]:
        """Every wall at time t as (vertices (n, 3), triangles (m, 3)) for pictures and ParaView: planes as squares
        spanning the domain, polygons fanned into triangles, meshes as they are."""
        from tracdem.walls.motion import transform

        out = []
        polys = iter(self.wall_polygons(t))
        for w in self.scene.walls:
            if isinstance(w, MeshWall):
                out.append((transform(w.mesh.vertices, w.motion, t), np.asarray(w.mesh.triangles, np.int64)))
                for _ in range(w.mesh.triangles.shape[0]):
                    next(polys)
                continue
            v = next(polys)
            k = v.shape[0]
            out.append((v, np.array([[0, a, a + 1] for a in range(1, k - 1)], np.int64)))
        return out
