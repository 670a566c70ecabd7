"""Wall primitives on the device, their sphere geometry, and the broad phase of particle-primitive rows.

A wall is a plane, a convex polygon or a triangle mesh; each is made of *primitives* (a plane and a polygon one
each, a mesh one per triangle), all walls' primitives in one table (``Walls``), each with its wall, its kind
(0 plane, 1 polygon, 2 triangle) and its *patch*: a connected set of triangles of one mesh, coplanar or bent by
less than the mesh's ``curvature`` (a plane or a polygon is a patch of its own). A wall's geometry is stored in its reference frame; its pose at the step's time
comes from ``tracdem.walls.motion`` and a particle's position is taken into that frame, so that a moving wall
never changes its stored geometry.

**Rows.** At each list build every particle gets the primitives within its radius plus the skin (triangles through
a BVH over each mesh, ``wp.Mesh``; planes and polygons directly): a CSR list of (particle, primitive) rows sorted
by primitive, so that the rows of one patch are consecutive. Nothing is sized particles x walls: memory follows
the rows, and there is no limit on walls or triangles. A contact lives on the first row of its patch (the head):
its tangential and rolling histories sit there and are carried to the new list at each build by patch, so the
history follows a sphere across the triangles of a tessellated floor.

**A sphere against a mesh: one contact per patch, and no double counting between patches.** For each patch the
contact is at the closest point of the patch (the smallest distance over its rows whose feature *counts*, below):
on a flat tessellated floor that is the plane's contact to rounding, wherever the sphere is over a triangle, an
edge or a vertex. Between patches the closest point of each triangle is classified as face, edge or vertex
(the Voronoi regions of the triangle, tested with dot products that neighbouring triangles compute bitwise
alike), and a feature on the border of a patch counts for one patch only:
- face: always; an edge inside the patch, or on the mesh's open border: always;
- a sharp edge between two patches: only for the patch that owns it (the lower patch id), and only when the
  sphere's centre is not over the neighbour triangle (``dot(x - a, m') <= 0``, m' the neighbour's in-plane
  inward perpendicular of the edge): at a convex edge the sphere feels one contact, at a concave crease each
  face its own (the edge region of a concave crease cannot be reached from the particles' side);
- a vertex shared by patches: only for the owner patch and only when the centre lies in the vertex's normal
  cone (``dot(x - v, w - v) <= 0`` for every edge v-w at the vertex); a vertex inside one patch: always.
Why this method: the alternatives of the peers (LIGGGHTS' per-edge "active" flags, dropping duplicate contact
points by a distance tolerance, or weighting contacts by the area they cover) all leave a bump or a doubled force
at the edges of a flat tessellation, or depend on a tolerance; the patch rule reproduces a plane exactly, and the
feature rule is the exact Voronoi partition of a convex region of the mesh.

Polyhedra meet primitives by overlap volume (``tracdem.collide.polyhedra``): each triangle has a solid cell behind
it (``tracdem.walls.mesh.triangle_cells``: the cells of a flat or convex region tile the solid without overlap),
and the overlaps of the cells of one patch are summed into one contact.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from tracdem.collide.geometry import closest_point_polygon
from tracdem.collide.neighbors import sort_segment
from tracdem.core.types import Quat, Real, Vec3
from tracdem.walls.motion import Motions, to_wall

wp.set_module_options({"enable_backward": False})

PLANE, POLYGON, TRIANGLE = 0, 1, 2
EDGE_BOUNDARY, EDGE_FLAT, EDGE_SHARP = 0, 1, 2


@wp.struct
class Walls:
    """Walls (per wall) and their primitives (per primitive); see the module docstring."""

    count: int
    # per wall
    material: wp.array(dtype=wp.int32)  # -1: none (a rigid wall with the default particle-wall set)
    prim_start: wp.array(dtype=wp.int32)
    prim_count: wp.array(dtype=wp.int32)
    mesh: wp.array(dtype=wp.uint64)  # the BVH of a mesh wall (wp.Mesh id, float32, reference frame); 0 otherwise
    two_sided: wp.array(dtype=wp.int32)
    # per primitive
    n_prims: int
    kind: wp.array(dtype=wp.int32)
    wall: wp.array(dtype=wp.int32)
    patch: wp.array(dtype=wp.int32)
    local: wp.array(dtype=wp.int32)  # a triangle's index in its cleaned mesh (``TriangleMesh.triangles``: the file's faces less the degenerate ones dropped); -1 for planes and polygons
    point: wp.array(dtype=Vec3)
    normal: wp.array(dtype=Vec3)
    vstart: wp.array(dtype=wp.int32)  # polygons: their vertices in verts
    vcount: wp.array(dtype=wp.int32)
    verts: wp.array(dtype=Vec3)
    # triangles: corner vertex ids (3 per primitive) into mverts, and per edge k (3 per primitive, edge from
    # corner k to k + 1): the anchor (the endpoint of lower vertex id), the inward perpendicular m, the
    # neighbour's m', and kind | own << 2
    tri_vid: wp.array(dtype=wp.int32)
    tri_verts: wp.array(dtype=Vec3)  # the corners themselves (copies of mverts, 3 per primitive: one read each)
    edge_anchor: wp.array(dtype=Vec3)
    edge_m: wp.array(dtype=Vec3)
    edge_mn: wp.array(dtype=Vec3)
    edge_info: wp.array(dtype=wp.int32)
    # mesh vertices (all meshes), the owner patch of each, whether one patch holds all its triangles, and the
    # CSR of the other ends of its edges
    mverts: wp.array(dtype=Vec3)
    vert_own_patch: wp.array(dtype=wp.int32)
    vert_single: wp.array(dtype=wp.int32)
    vert_nbr_start: wp.array(dtype=wp.int32)
    vert_nbr: wp.array(dtype=wp.int32)
    # polyhedron scenes: two solid cells per primitive (2 p: behind, 2 p + 1: in front for two-sided ones) as
    # shapes of the ShapeTable with their reference-frame poses; -1 for planes and in sphere scenes
    prism_shape: wp.array(dtype=wp.int32)
    prism_pos: wp.array(dtype=Vec3)
    prism_quat: wp.array(dtype=Quat)


@wp.func
def closest_point_triangle(walls: Walls, p: int, x: Vec3):
    """The closest point q of triangle primitive p to x (reference frame) and its feature: 0 face, 1 + k edge k
    (corner k to k + 1), 4 + k vertex k. The vertex and edge tests use ``dot(x - v, w - v)`` and the edge's
    stored anchor and perpendicular, so two triangles sharing a feature decide it bitwise alike."""
    a = walls.tri_verts[3 * p]
    b = walls.tri_verts[3 * p + 1]
    c = walls.tri_verts[3 * p + 2]
    e_ab = wp.dot(x - a, b - a)
    e_ac = wp.dot(x - a, c - a)
    if e_ab <= Real(0.0) and e_ac <= Real(0.0):
        return a, 4
    e_ba = wp.dot(x - b, a - b)
    e_bc = wp.dot(x - b, c - b)
    if e_ba <= Real(0.0) and e_bc <= Real(0.0):
        return b, 5
    e_ca = wp.dot(x - c, a - c)
    e_cb = wp.dot(x - c, b - c)
    if e_ca <= Real(0.0) and e_cb <= Real(0.0):
        return c, 6
    s0 = wp.dot(x - walls.edge_anchor[3 * p], walls.edge_m[3 * p])
    if s0 <= Real(0.0) and e_ab > Real(0.0) and e_ba > Real(0.0):
        return a + (e_ab / wp.length_sq(b - a)) * (b - a), 1
    s1 = wp.dot(x - walls.edge_anchor[3 * p + 1], walls.edge_m[3 * p + 1])
    if s1 <= Real(0.0) and e_bc > Real(0.0) and e_cb > Real(0.0):
        return b + (e_bc / wp.length_sq(c - b)) * (c - b), 2
    s2 = wp.dot(x - walls.edge_anchor[3 * p + 2], walls.edge_m[3 * p + 2])
    if s2 <= Real(0.0) and e_ca > Real(0.0) and e_ac > Real(0.0):
        return c + (e_ca / wp.length_sq(a - c)) * (a - c), 3
    n = walls.normal[p]
    return x - wp.dot(x - a, n) * n, 0


@wp.func
def in_face(walls: Walls, p: int, x: Vec3):
    """Whether x lies over the inside of triangle p (its face region: the three edge tests of
    ``closest_point_triangle``, with the edges' stored anchors and perpendiculars)."""
    inside = int(1)
    for e in range(3 * p, 3 * p + 3):
        if wp.dot(x - walls.edge_anchor[e], walls.edge_m[e]) <= Real(0.0):
            inside = 0
            break
    return inside


@wp.func
def feature_counts(walls: Walls, p: int, x: Vec3, feature: int):
    """Whether the contact of x with feature ``feature`` of triangle p counts for p's patch (module docstring)."""
    if feature == 0:
        return 1
    if feature < 4:
        e = 3 * p + feature - 1
        info = walls.edge_info[e]
        if (info & 3) != 2:
            return 1  # inside the patch, or the mesh's open border
        if (info >> 2) & 1 == 0:
            return 0  # a sharp edge owned by the neighbouring patch
        if wp.dot(x - walls.edge_anchor[e], walls.edge_mn[e]) <= Real(0.0):
            return 1
        return 0
    v = walls.tri_vid[3 * p + feature - 4]
    if walls.vert_single[v] != 0:
        return 1
    if walls.vert_own_patch[v] != walls.patch[p]:
        return 0
    xv = walls.mverts[v]
    for k in range(walls.vert_nbr_start[v], walls.vert_nbr_start[v + 1]):
        if wp.dot(x - xv, walls.mverts[walls.vert_nbr[k]] - xv) > Real(0.0):
            return 0
    return 1


@wp.func
def sphere_primitive(walls: Walls, p: int, x: Vec3, reach: Real):
    """Sphere centre x (reference frame) against primitive p: the closest point q, the distance s (signed for
    planes and one-sided faces: negative behind), the unit normal n from the sphere into the wall, and whether
    the feature counts for its patch (1) or belongs to another patch (0). A triangle whose plane lies ``reach``
    or farther from x cannot be touched (the triangle is no nearer than its plane): it returns at once with
    s = that distance and counts = 0 (most rows of a particle near a fine mesh)."""
    zero = Real(0.0)
    k = walls.kind[p]
    nw = walls.normal[p]
    q = x
    s = zero
    n = Vec3(zero, zero, zero)
    counts = int(1)
    if k == 0:
        s = wp.dot(x - walls.point[p], nw)
        q = x - s * nw
        n = -nw
    elif k == 1:
        q = closest_point_polygon(x, walls.point[p], nw, walls.verts, walls.vstart[p], walls.vcount[p])
        s = wp.length(x - q)
        if s > zero:
            n = (q - x) / s
    else:
        s_plane = wp.dot(x - walls.mverts[walls.tri_vid[3 * p]], nw)
        if walls.two_sided[walls.wall[p]] != 0:
            s_plane = wp.abs(s_plane)
        if s_plane >= reach:
            return q, s_plane, n, 0
        feature = int(0)
        q, feature = closest_point_triangle(walls, p, x)
        counts = feature_counts(walls, p, x, feature)
        if feature == 0 and walls.two_sided[walls.wall[p]] == 0:
            s = wp.dot(x - q, nw)
            n = -nw
        else:
            s = wp.length(x - q)
            if s > zero:
                n = (q - x) / s
    return q, s, n, counts


@wp.kernel
def build_wall_rows(
    pos: wp.array(dtype=Vec3),
    radius: wp.array(dtype=Real),
    active: wp.array(dtype=wp.int32),
    walls: Walls,
    motion: Motions,
    skin: Real,
    fill: int,
    old_start: wp.array(dtype=wp.int32),
    old_count: wp.array(dtype=wp.int32),
    old_prim: wp.array(dtype=wp.int32),
    old_hist: wp.array(dtype=Vec3),
    old_rhist: wp.array(dtype=Vec3),
    src: wp.array(dtype=wp.int32),
    row_start: wp.array(dtype=wp.int32),
    row_count: wp.array(dtype=wp.int32),
    row_prim: wp.array(dtype=wp.int32),
    row_hist: wp.array(dtype=Vec3),
    row_rhist: wp.array(dtype=Vec3),
    row_patch: wp.array(dtype=wp.int32),
    row_plane: wp.array(dtype=wp.vec4d),
    offset: int,
):
    """fill == 0: count the primitives within r_i + skin of particle i; fill == 1: write them at row_start[i]
    sorted by primitive, each patch's head row taking the histories of the same patch's head in the old list
    (``src[i]``: i's slot when the old list was built). Particle i = tid + offset (a thread's range)."""
    i = wp.tid() + offset
    if active[i] == 0:
        if fill == 0:
            row_count[i] = 0
        return
    reach = radius[i] + skin
    n = int(0)
    base = int(0)
    if fill == 1:
        base = row_start[i]
    for w in range(walls.count):
        x = to_wall(motion, w, pos[i])
        p0 = walls.prim_start[w]
        mid = walls.mesh[w]
        if mid != wp.uint64(0):
            # float32 BVH: the box is widened by more than the rounding of its corners
            pad = reach + Real(1.0e-6) * (wp.max(wp.abs(x[0]), wp.max(wp.abs(x[1]), wp.abs(x[2]))) + reach)
            lo = wp.vec3(wp.float32(x[0] - pad), wp.float32(x[1] - pad), wp.float32(x[2] - pad))
            hi = wp.vec3(wp.float32(x[0] + pad), wp.float32(x[1] + pad), wp.float32(x[2] + pad))
            query = wp.mesh_query_aabb(mid, lo, hi)
            f = int(0)
            while wp.mesh_query_aabb_next(query, f):
                p = p0 + f
                q, feature = closest_point_triangle(walls, p, x)
                if wp.length_sq(x - q) < reach * reach:
                    if fill == 1:
                        row_prim[base + n] = p
                    n += 1
        else:
            for p in range(p0, p0 + walls.prim_count[w]):
                q, s, nn, c = sphere_primitive(walls, p, x, reach)
                if s < reach:
                    if fill == 1:
                        row_prim[base + n] = p
                    n += 1
    if fill == 0:
        row_count[i] = n
        return
    sort_segment(row_prim, base, n)  # the row by primitive: a patch's rows consecutive
    # histories: per patch, on its head row; each row's patch and plane (n, n . point), read in order by the
    # contact kernel before any triangle's own data (those are scattered in memory)
    zv = Vec3(Real(0.0), Real(0.0), Real(0.0))
    oi = src[i]
    o0 = old_start[oi]
    o1 = o0 + old_count[oi]
    prev = int(-1)
    for a in range(base, base + n):
        pa = row_prim[a]
        patch = walls.patch[pa]
        row_patch[a] = patch
        row_plane[a] = primitive_plane(walls, pa)
        h = zv
        hr = zv
        if patch != prev:
            for m in range(o0, o1):
                if walls.patch[old_prim[m]] == patch:
                    h = old_hist[m]
                    hr = old_rhist[m]
                    break
        row_hist[a] = h
        row_rhist[a] = hr
        prev = patch


@wp.func
def primitive_plane(walls: Walls, p: int):
    """The plane (n, n . point) of primitive p."""
    nw = walls.normal[p]
    anchor = walls.point[p]
    if walls.kind[p] == 2:
        anchor = walls.mverts[walls.tri_vid[3 * p]]
    return wp.vec4d(nw[0], nw[1], nw[2], wp.dot(nw, anchor))


@wp.kernel
def row_planes(walls: Walls, row_prim: wp.array(dtype=wp.int32), row_patch: wp.array(dtype=wp.int32),
               row_plane: wp.array(dtype=wp.vec4d)):
    """Each row's patch and plane from its primitive (after a checkpoint is loaded)."""
    a = wp.tid()
    row_patch[a] = walls.patch[row_prim[a]]
    row_plane[a] = primitive_plane(walls, row_prim[a])


@wp.kernel
def _total_rows(start: wp.array(dtype=wp.int32), count: wp.array(dtype=wp.int32), n: int,
                total: wp.array(dtype=wp.int32)):
    total[0] = start[n - 1] + count[n - 1]


class WallRows:
    """The CSR list of (particle, primitive) rows with their histories, double-buffered for the carry-over.

    Arrays (N particles, R rows): ``start``/``count`` (N,) int32, ``prim`` (R,) int32, ``hist`` (R,) vec3d
    (tangential displacement, m), ``rhist`` (R,) vec3d (rolling torque, N m). Built between steps."""

    def __init__(self, capacity: int, skin: float, device, rows_per_particle: int = 1):
        self.device = device
        self.n = int(capacity)
        self.skin = float(skin)
        z = lambda n, dt=wp.int32: wp.zeros(n, dtype=dt, device=device)  # noqa: E731
        self.start, self.count = z(self.n), z(self.n)
        self.old_start, self.old_count = z(self.n), z(self.n)
        cap = max(16, rows_per_particle * self.n)
        self.prim, self.old_prim = z(cap), z(cap)
        self.hist, self.old_hist = z(cap, Vec3), z(cap, Vec3)
        self.rhist, self.old_rhist = z(cap, Vec3), z(cap, Vec3)
        self.patch = z(cap)
        self.plane = z(cap, wp.vec4d)
        self.total = z(1)
        self.rows = 0
        self.identity = wp.array(np.arange(self.n, dtype=np.int32), dtype=wp.int32, device=device)

    @property
    def row_capacity(self) -> int:
        return int(self.prim.shape[0])

    def build(self, pos, radius, active, walls: Walls, motion: Motions, src=None, launch=None) -> int:
        """Rebuild from the current positions and wall poses; returns the number of rows."""
        d = self.device
        src = self.identity if src is None else src
        self.start, self.old_start = self.old_start, self.start
        self.count, self.old_count = self.old_count, self.count
        self.prim, self.old_prim = self.old_prim, self.prim
        self.hist, self.old_hist = self.old_hist, self.hist
        self.rhist, self.old_rhist = self.old_rhist, self.rhist
        if walls.count == 0:
            self.count.zero_()
            self.start.zero_()
            self.rows = 0
            return 0
        olds = [self.old_start, self.old_count, self.old_prim, self.old_hist, self.old_rhist, src]
        outs = lambda: [self.start, self.count, self.prim, self.hist, self.rhist, self.patch, self.plane]  # noqa
        common = [pos, radius, active, walls, motion, self.skin]

        def run(fill: int) -> None:
            args = common + [fill] + olds + outs()
            if launch is None:
                wp.launch(build_wall_rows, dim=self.n, inputs=args + [0], device=d)
            else:
                launch(build_wall_rows, args)

        run(0)
        wp.utils.array_scan(self.count, self.start, inclusive=False)
        wp.launch(_total_rows, dim=1, inputs=[self.start, self.count, self.n], outputs=[self.total], device=d)
        total = int(self.total.numpy()[0])
        if total > self.row_capacity:
            cap = int(total * 1.5) + 16
            self.prim = wp.zeros(cap, dtype=wp.int32, device=d)
            self.hist = wp.zeros(cap, dtype=Vec3, device=d)
            self.rhist = wp.zeros(cap, dtype=Vec3, device=d)
            self.patch = wp.zeros(cap, dtype=wp.int32, device=d)
            self.plane = wp.zeros(cap, dtype=wp.vec4d, device=d)
        run(1)
        if self.old_prim.shape[0] < self.prim.shape[0]:
            cap = self.prim.shape[0]
            self.old_prim = wp.zeros(cap, dtype=wp.int32, device=d)
            self.old_hist = wp.zeros(cap, dtype=Vec3, device=d)
            self.old_rhist = wp.zeros(cap, dtype=Vec3, device=d)
        self.rows = total
        return total

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {"wall_start": self.start.numpy().copy(), "wall_count": self.count.numpy().copy(),
                "wall_prim": self.prim.numpy().copy(), "wall_hist": self.hist.numpy().copy(),
                "wall_rhist": self.rhist.numpy().copy()}

    def load_state(self, arrays: dict[str, np.ndarray], walls: Walls | None = None) -> None:
        d = self.device
        self.start = wp.array(arrays["wall_start"], dtype=wp.int32, device=d)
        self.count = wp.array(arrays["wall_count"], dtype=wp.int32, device=d)
        self.prim = wp.array(arrays["wall_prim"], dtype=wp.int32, device=d)
        self.hist = wp.array(arrays["wall_hist"], dtype=Vec3, device=d)
        self.rhist = wp.array(arrays["wall_rhist"], dtype=Vec3, device=d)
        cap = self.prim.shape[0]
        self.old_prim = wp.zeros(cap, dtype=wp.int32, device=d)
        self.old_hist = wp.zeros(cap, dtype=Vec3, device=d)
        self.old_rhist = wp.zeros(cap, dtype=Vec3, device=d)
        n = int(self.count.numpy().sum())
        self.rows = n
        self.patch = wp.zeros(cap, dtype=wp.int32, device=d)
        self.plane = wp.zeros(cap, dtype=wp.vec4d, device=d)
        if walls is not None and n:
            wp.launch(row_planes, dim=n, inputs=[walls, self.prim], outputs=[self.patch, self.plane], device=d)
