"""The walls of a scene as device primitives (``tracdem.collide.walls.Walls``) and motions (``Motions``).

Every wall becomes primitives: a plane one (kind 0), a polygon one (kind 1), a mesh one per triangle (kind 2),
with a patch id unique over the scene (a mesh's coplanar patches: ``tracdem.walls.mesh.mesh_topology``; its
triangles are stored patch by patch, ``local`` keeping each one's index in the file). A mesh wall also gets a
BVH over its triangles (``wp.Mesh``, float32, in its reference frame) for the broad phase. Polyhedron scenes get
solid cells per primitive (``cells``): the polygon walls' right prisms on both sides, a one-sided mesh's cells
behind its triangles (``triangle_cells``: the cells of a flat or convex region tile the solid), a two-sided
mesh's prisms on both sides.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import warp as wp

from tracdem.collide.walls import POLYGON, TRIANGLE, Walls
from tracdem.core.types import Quat, Vec3
from tracdem.walls.motion import Motions, motion_arrays


@dataclass
class WallSet:
    """The device walls and what the host keeps of them."""

    walls: Walls
    motion: Motions
    meshes: list = field(default_factory=list)  # the wp.Mesh objects (kept alive: the BVH ids point to them)
    speeds: list = field(default_factory=list)  # per wall: the largest speed of its points (m/s; 0 for tables)
    tables: list = field(default_factory=list)  # the time-table motions (their speed depends on the time)
    moving: bool = False
    n_prims: int = 0
    topologies: dict = field(default_factory=dict)  # wall id -> MeshTopology
    first_prim: list = field(default_factory=list)
    prim_wall: np.ndarray = None  # per primitive: its wall
    prim_patch: np.ndarray = None  # per primitive: its patch
    prim_local: np.ndarray = None  # per primitive: a triangle's index in its cleaned mesh (TriangleMesh.triangles), -1 otherwise


def _plane_poly(w):
    from tracdem.scene.model import Plane, polygon_normal

    if isinstance(w, Plane):
        n = np.asarray(w.normal, float)
        return 0, np.asarray(w.point, float), n / np.linalg.norm(n), None
    v = np.asarray(w.vertices, float)
    return POLYGON, v[0], polygon_normal(v), v


def build_walls(scene, device, *, cell_depth: float | None = None, first_shape: int = 0):
    """The scene's walls on the device; with ``cell_depth`` (polyhedron scenes) also the solid cells: returns
    (WallSet, the cells as ConvexPolyhedron shapes to append to the ShapeTable from ``first_shape``)."""
    from tracdem.scene.model import MeshWall

    kind, wall, patch, local, point, normal, vstart, vcount, verts = ([] for _ in range(9))
    tri_vid, e_anchor, e_m, e_mn, e_info = [], [], [], [], []
    mverts, v_own, v_single, v_nbr_start, v_nbr = [], [], [], [0], []
    w_mat, w_start, w_count, w_mesh, w_two = [], [], [], [], []
    names = [m.name for m in scene.materials]
    cells, slots = [], []
    ws = WallSet(walls=Walls(), motion=None)
    n_patch = 0
    ident = (np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))

    def cell_slot(shape):
        if shape is None:
            slots.append((-1, *ident))
            return
        pos, quat = shape.input_pose()
        slots.append((first_shape + len(cells), pos, quat))
        cells.append(shape)

    for wid, w in enumerate(scene.walls):
        w_mat.append(-1 if w.material is None else names.index(w.material))
        w_start.append(len(kind))
        ws.first_prim.append(len(kind))
        radius = 0.0
        if not isinstance(w, MeshWall):
            k, p0, n, v = _plane_poly(w)
            kind.append(k)
            wall.append(wid)
            patch.append(n_patch)
            n_patch += 1
            local.append(-1)
            point.append(p0)
            normal.append(n)
            vstart.append(len(verts))
            vcount.append(0 if v is None else v.shape[0])
            if v is not None:
                verts.extend(v)
            tri_vid.extend([0, 0, 0])
            e_anchor.extend([np.zeros(3)] * 3)
            e_m.extend([np.zeros(3)] * 3)
            e_mn.extend([np.zeros(3)] * 3)
            e_info.extend([0, 0, 0])
            w_count.append(1)
            w_mesh.append(0)
            w_two.append(1 if k == POLYGON else 0)
            if cell_depth is not None:
                if v is None:
                    cell_slot(None)
                    cell_slot(None)
                else:
                    from tracdem.shapes.polyhedron import ConvexPolyhedron

                    for sign in (-1.0, 1.0):
                        cell_slot(ConvexPolyhedron.extruded(v, sign * cell_depth * n))
            pts = np.asarray(p0 if v is None else v, float).reshape(-1, 3)
        else:
            from tracdem.walls.mesh import mesh_topology, triangle_cells

            tm = w.mesh
            # coplanar within 1e-5 rad: binary STL stores float32, whose flat faces are coplanar to about 1e-7 rad
            topo = mesh_topology(tm, angle_tol=1e-5, curvature=np.radians(float(w.curvature)))
            ws.topologies[wid] = topo
            v0 = len(mverts)
            nt = topo.tri.shape[0]
            mverts.extend(topo.vertices)
            pts = topo.vertices
            for t in range(nt):
                kind.append(TRIANGLE)
                wall.append(wid)
                patch.append(n_patch + int(topo.patch[t]))
                local.append(int(topo.order[t]))
                point.append(topo.vertices[topo.tri[t, 0]])
                normal.append(topo.normal[t])
                vstart.append(0)
                vcount.append(0)
                for kk in range(3):
                    tri_vid.append(v0 + int(topo.tri[t, kk]))
                    e_anchor.append(topo.edge_anchor[t, kk])
                    e_m.append(topo.edge_m[t, kk])
                    e_mn.append(topo.edge_mn[t, kk])
                    e_info.append(int(topo.edge_kind[t, kk]) | (int(bool(topo.edge_own[t, kk])) << 2))
            # per vertex: the owner patch, whether one patch holds every triangle at it, the ends of its edges
            nv = topo.vertices.shape[0]
            pmin = np.full(nv, np.iinfo(np.int64).max)
            pmax = np.full(nv, -1)
            for kk in range(3):
                np.minimum.at(pmin, topo.tri[:, kk], topo.patch)
                np.maximum.at(pmax, topo.tri[:, kk], topo.patch)
            v_own.extend((n_patch + topo.vert_own_patch).tolist())
            v_single.extend((pmin == pmax).astype(np.int32).tolist())
            base = v_nbr_start[-1]
            v_nbr_start.extend((base + topo.vert_nbr_start[1:]).tolist())
            v_nbr.extend((v0 + topo.vert_nbr).tolist())
            n_patch += int(topo.n_patches)
            w_count.append(nt)
            two = bool(tm.two_sided)
            w_two.append(1 if two else 0)
            pf = wp.array(topo.vertices.astype(np.float32), dtype=wp.vec3, device=device)
            ix = wp.array(topo.tri.astype(np.int32).reshape(-1), dtype=wp.int32, device=device)
            m = wp.Mesh(points=pf, indices=ix)
            ws.meshes.append(m)
            w_mesh.append(int(m.id))
            if cell_depth is not None:
                from tracdem.shapes.polyhedron import ConvexPolyhedron

                if two:
                    for t in range(nt):
                        tri = topo.vertices[topo.tri[t]]
                        for sign in (-1.0, 1.0):
                            cell_slot(ConvexPolyhedron.extruded(tri, sign * cell_depth * topo.normal[t]))
                else:
                    for c in triangle_cells(topo, cell_depth):
                        cell_slot(ConvexPolyhedron.from_vertices(c))
                        cell_slot(None)
        if w.motion is not None:
            from tracdem.walls.motion import Rotation, Table

            if isinstance(w.motion, Table):  # its speed counts over the window ahead (MotionSchedule)
                ws.tables.append(w.motion)
                ws.speeds.append(0.0)
            else:
                if isinstance(w.motion, Rotation):
                    a = np.asarray(w.motion.axis, float)
                    a = a / np.linalg.norm(a)
                    r = pts - np.asarray(w.motion.point, float)
                    radius = float(np.max(np.linalg.norm(r - np.outer(r @ a, a), axis=1)))
                ws.speeds.append(w.motion.max_speed(radius))
        else:
            ws.speeds.append(0.0)

    n_prims = len(kind)

    def vec(a):
        return wp.array(np.asarray(a, float).reshape(-1, 3) if len(a) else np.zeros((1, 3)), dtype=Vec3,
                        device=device)

    def ints(a, dtype=np.int32):
        return wp.array(np.asarray(a if len(a) else [0], dtype=dtype), dtype=wp.int32, device=device)

    W = ws.walls
    W.count = len(scene.walls)
    W.material = ints(w_mat or [-1])
    W.prim_start, W.prim_count, W.two_sided = ints(w_start), ints(w_count), ints(w_two)
    W.mesh = wp.array(np.asarray(w_mesh or [0], dtype=np.uint64), dtype=wp.uint64, device=device)
    W.n_prims = n_prims
    W.kind, W.wall, W.patch, W.local = ints(kind), ints(wall), ints(patch), ints(local)
    W.point, W.normal = vec(point), vec(normal)
    W.vstart, W.vcount, W.verts = ints(vstart), ints(vcount), vec(verts)
    W.tri_vid = ints(tri_vid)
    mv = np.asarray(mverts, float).reshape(-1, 3)
    W.tri_verts = vec(mv[np.asarray(tri_vid, np.int64)] if len(mverts) else [])
    W.edge_anchor, W.edge_m, W.edge_mn = vec(e_anchor), vec(e_m), vec(e_mn)
    W.edge_info = ints(e_info)
    W.mverts = vec(mverts)
    W.vert_own_patch, W.vert_single = ints(v_own), ints(v_single)
    W.vert_nbr_start, W.vert_nbr = ints(v_nbr_start), ints(v_nbr)
    if not slots:
        slots = [(-1, *ident)] * max(1, 2 * n_prims)
    W.prism_shape = wp.array(np.array([s[0] for s in slots], np.int32), dtype=wp.int32, device=device)
    W.prism_pos = wp.array(np.array([s[1] for s in slots], float).reshape(-1, 3), dtype=Vec3, device=device)
    W.prism_quat = wp.array(np.array([s[2] for s in slots], float).reshape(-1, 4), dtype=Quat, device=device)
    ws.motion = motion_arrays([w.motion for w in scene.walls], device)
    ws.moving = any(w.motion is not None for w in scene.walls)
    ws.n_prims = n_prims
    ws.prim_wall = np.asarray(wall, np.int64)
    ws.prim_local = np.asarray(local, np.int64)
    ws.prim_patch = np.asarray(patch, np.int64)
    return ws, cells
