"""Overlap geometry of convex polyhedra (pair, and polyhedron against a wall half-space), as ``@wp.func``.

Quantities (docs/physics.md, "Polyhedra: the overlap polyhedron"): the overlap polyhedron ``P = i ∩ j``, its
volume V (m^3), its centroid (m) and the vector area ``S = sum over the faces f of P lying on the surface of i of
area_f n_f`` (m^2, n_f the outward unit normal of i). ``A = |S|`` is the contact area and ``S / |S|`` the contact
normal, from i towards j. The surface of P is closed, so ``S = -(the same sum over the faces of P lying on j)``;
and ``S = -dV/dt_j = +dV/dt_i``: S is the gradient of V with respect to a translation of *i* (a translation of j
by dt along S reduces V by |S| |dt|).

Frames: everything is computed in the body frame of i. The caller passes j's centroid and orientation relative to
i (``rel_pos = R_i^T (x_j - x_i)``, ``rel_rot = q_i^* q_j``) and gets the centroid and S in i's frame.

Algorithm (no hull is built per contact):
1. bounding spheres: ``|rel_pos| >= R_i + R_j`` -> no contact (before the scratch is touched);
2. j's vertices and face planes into i's frame, once;
3. separating axes over the face normals of both bodies (the other body's vertices projected). A face plane
   that the other body does not pass by more than ``eps`` separates them: no contact. The axis of least
   penetration m gives a slab ``a <= m . x <= b`` holding P (i lies in ``m . x <= b``, j in ``m . x >= a``).
   Vertex loops are skipped where a cheap bound (the inscribed ball of the other body) shows that the face can
   neither separate nor be the least (edge-edge axes are not tested: such pairs go on and come out with V = 0);
4. a box B (axis-aligned in i's frame) holding P: the bounding box of the part of the body that does not own m
   beyond the owner's face plane (j below b when m is i's, i above a when it is j's: its vertices there and the
   points where its edges cross the plane), cut to the owner's bounding box. An empty B, or B outside a face
   plane, means no contact;
5. culling against B: a plane that leaves B inside cannot cut P (P lies in B) and is dropped; a face is clipped
   only if its plane passes through B, its bounding circle meets B and the other body reaches its plane;
6. Sutherland-Hodgman with fixed-size stack buffers: each remaining face of i is clipped by the remaining planes
   of j, each remaining face of j by those of i; a result that sticks out of B is clipped by B's sides too (exact:
   ``f ∩ j = f ∩ (kept planes) ∩ B``). The clipped polygons of both bodies are exactly the faces of P;
7. divergence theorem from o = the centre of B: each clipped polygon of area A_f on the plane ``n_f . x = d_f``
   closes a pyramid of volume ``A_f (d_f - n_f . o) / 3`` and centroid ``o + 3/4 (c_f - o)``; V and the centroid
   are their sums, S sums ``A_f n_f`` over i's polygons only.

Faces of P on both surfaces (coplanar faces with the same outward normal, e.g. the sides of two aligned stacked
cubes) are counted once, as faces of i: i's face counts when j reaches its plane within eps, j's face only when
i crosses its plane by more than eps, and a polygon is never clipped by a plane that coincides with its own.
So S includes such faces (they lie on i), the j-side sum excludes them, and S = -(j-side sum) still holds.
Touching without overlap (zero thickness, e.g. face on face at distance 0) is rejected by the separating-axis
test, and a result with ``V <= eps min(R_i, R_j)^2`` is returned as no contact (all zeros).
``eps = 1e-12 (R_i + R_j)``.

Limits: at most ``MAX_VERTS`` vertices and ``MAX_FACES`` faces per shape (checked by :func:`pack_shapes`). A
clipped polygon holds at most ``MAX_POLY - 1`` vertices (in practice far fewer: a face's vertices plus one per
cutting plane); beyond that the result is NaN, never a silent error.

API: one routine per kind of contact, both on caller-owned scratch:
:func:`overlap_polyhedra_moment_scratch` (a pair) and :func:`overlap_polyhedron_halfspace_moment_scratch` (a
shape against a wall half-space), each returning ``(V, centroid, S, G)`` (G: the moment of the vector area, for
the torques of the energy-conserving law; a caller that needs no torque ignores it). This is the form the contact
kernel (``tracdem.collide.polyhedra``) needs: one thread evaluates a particle's whole Verlet row and its walls, and
zeroing the stack scratch is a visible part of a small pair's cost, so the scratch is allocated once per thread
and reused over every call. It is the only form: the tests (``tests/shapes/test_overlap.py``), the benchmark
(``benchmarks/overlap_bench.py``) and the Python helpers (``tracdem.shapes.polyhedron_overlap``,
``polyhedron_halfspace_overlap``) call these routines through kernels that allocate the scratch as the contact
kernel does, so what is checked and timed is the code the simulation runs, and there is no second path to keep
in step. A kernel allocates, for ``small = 1`` when every shape of its table is small (``ShapeTable.small``) and
0 otherwise::

    vb = wp.zeros(shape=wp.static(SMALL_SCRATCH_VEC3 if small else SCRATCH_VEC3), dtype=Vec3)
    rb = wp.zeros(shape=wp.static(SMALL_SCRATCH_REAL if small else SCRATCH_REAL), dtype=Real)
    lay = scratch_layout(wp.static(small))

and passes ``vb, rb, lay`` to every call. The content of the scratch on entry does not matter (each call writes
what it reads), so calls of both routines can share one scratch in any order.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import warp as wp

from tracdem.core.types import Quat, Real, Vec3

MAX_VERTS = 64
MAX_FACES = 64  # also the width of the face bit masks (uint64)
MAX_POLY = 64
# a smaller scratch for pairs of small shapes (cubes, prisms, tetrahedra...): zeroing the scratch is a visible
# part of a cube pair's cost
SMALL_VERTS = 12
SMALL_FACES = 12
SMALL_POLY = 26  # a face of <= 6 vertices, cut by <= 12 planes and 6 box sides, stays below 26
# scratch layout for capacities (MV, MF, MP). Vec3: j's vertices [0, MV), j's normals [MV, MV + MF), two polygon
# buffers [MV + MF, + 2 MP). Real: j's offsets [0, MF), vertex projections [MF, MF + MV), distances [.., + MP).
SCRATCH_VEC3 = MAX_VERTS + MAX_FACES + 2 * MAX_POLY
SCRATCH_REAL = MAX_FACES + MAX_VERTS + MAX_POLY
SMALL_SCRATCH_VEC3 = SMALL_VERTS + SMALL_FACES + 2 * SMALL_POLY
SMALL_SCRATCH_REAL = SMALL_FACES + SMALL_VERTS + SMALL_POLY
_MV = wp.constant(MAX_VERTS)
_MF = wp.constant(MAX_FACES)
_MPL = wp.constant(MAX_POLY)
_MVS = wp.constant(SMALL_VERTS)
_MFS = wp.constant(SMALL_FACES)
_MPS = wp.constant(SMALL_POLY)

_EPS_REL = wp.constant(Real(1.0e-12))
_ONE64 = wp.constant(wp.uint64(1))
_ZERO64 = wp.constant(wp.uint64(0))

wp.set_module_options({"enable_backward": False, "max_unroll": 1})


@wp.struct
class _Layout:
    """Offsets into the scratch arrays (see SCRATCH_VEC3)."""

    jn: int  # j's normals (Vec3)
    p0: int  # polygon buffers (Vec3)
    p1: int
    mp: int  # capacity of a polygon buffer
    pr: int  # vertex projections (Real)
    dr: int  # polygon distances (Real)


@wp.func
def _layout(mv: int, mf: int, mp: int):
    lay = _Layout()
    lay.jn = mv
    lay.p0 = mv + mf
    lay.p1 = mv + mf + mp
    lay.mp = mp
    lay.pr = mf
    lay.dr = mf + mv
    return lay


@wp.func
def scratch_layout(small: int):
    """The scratch layout for ``small == 1`` (arrays of ``SMALL_SCRATCH_VEC3`` / ``SMALL_SCRATCH_REAL``, every
    shape of the table small) or for the full size (``SCRATCH_VEC3`` / ``SCRATCH_REAL``)."""
    if small == 1:
        return _layout(_MVS, _MFS, _MPS)
    return _layout(_MV, _MF, _MPL)


__all__ = [
    "MAX_FACES", "MAX_POLY", "MAX_VERTS", "SCRATCH_REAL", "SCRATCH_VEC3", "SMALL_SCRATCH_REAL",
    "SMALL_SCRATCH_VEC3", "ShapeTable", "overlap_polyhedra_moment_scratch",
    "overlap_polyhedron_halfspace_moment_scratch", "pack_shapes", "scratch_layout",
]


@wp.struct
class ShapeTable:
    """Convex shapes packed for the device, body frames (centroid origin, principal axes).

    Per shape s: ``vert_start[s]``, ``vert_count[s]`` into ``verts``; ``face_start[s]``, ``face_count[s]`` into
    the per-face arrays; ``edge_start[s]``, ``edge_count[s]`` into ``edge_a``, ``edge_b`` (local vertex indices of
    each edge, once); ``radius[s]`` the bounding radius and ``inradius[s]`` the radius of the largest ball about
    the centroid inside the shape (m), ``box_lo[s]``, ``box_hi[s]`` its bounding box, ``small[s]`` 1 when it fits
    the small scratch (``SMALL_VERTS``, ``SMALL_FACES``, faces of at most 6 vertices). Per face f: ``face_normal[f]`` (unit, outward), ``face_offset[f]`` (m; the
    solid is ``n . x <= d``), ``face_center[f]`` and ``face_radius[f]`` a circle holding the polygon,
    ``index_start[f]``, ``index_count[f]`` into ``face_index``: vertex indices local to the shape
    (0 .. vert_count - 1), counter-clockwise seen from outside.
    """

    vert_start: wp.array(dtype=wp.int32)
    vert_count: wp.array(dtype=wp.int32)
    face_start: wp.array(dtype=wp.int32)
    face_count: wp.array(dtype=wp.int32)
    edge_start: wp.array(dtype=wp.int32)
    edge_count: wp.array(dtype=wp.int32)
    radius: wp.array(dtype=Real)
    inradius: wp.array(dtype=Real)
    box_lo: wp.array(dtype=Vec3)
    box_hi: wp.array(dtype=Vec3)
    small: wp.array(dtype=wp.int32)
    verts: wp.array(dtype=Vec3)
    face_normal: wp.array(dtype=Vec3)
    face_offset: wp.array(dtype=Real)
    face_center: wp.array(dtype=Vec3)
    face_radius: wp.array(dtype=Real)
    index_start: wp.array(dtype=wp.int32)
    index_count: wp.array(dtype=wp.int32)
    face_index: wp.array(dtype=wp.int32)
    edge_a: wp.array(dtype=wp.int32)
    edge_b: wp.array(dtype=wp.int32)


def pack_shapes(shapes: Sequence, device=None) -> ShapeTable:
    """Pack :class:`~tracdem.shapes.polyhedron.ConvexPolyhedron` objects into a :class:`ShapeTable` on ``device``.

    Shape k of the sequence is index k of the table. Raises ``ValueError`` when a shape exceeds the fixed buffer
    sizes of the overlap routines (``MAX_VERTS``, ``MAX_FACES``, faces of at most ``MAX_POLY // 2`` vertices).
    """
    shapes = list(shapes)
    if not shapes:
        raise ValueError("need at least one shape")
    cols: dict[str, list] = {k: [] for k in (
        "vs", "vc", "fs", "fc", "es", "ec", "rad", "inr", "blo", "bhi", "small", "verts", "fn", "fo", "fcen", "frad",
        "ist", "icn", "fidx", "ea", "eb")}
    for k, s in enumerate(shapes):
        if s.n_vertices > MAX_VERTS or s.n_faces > MAX_FACES:
            raise ValueError(f"shape {k}: {s.n_vertices} vertices / {s.n_faces} faces, the overlap routines take at "
                             f"most {MAX_VERTS} / {MAX_FACES}")
        if max(len(f) for f in s.faces) > MAX_POLY // 2:
            raise ValueError(f"shape {k}: a face has more than {MAX_POLY // 2} vertices")
        verts = np.asarray(s.vertices, dtype=np.float64)
        cols["vs"].append(len(cols["verts"]))
        cols["vc"].append(len(verts))
        cols["fs"].append(len(cols["fo"]))
        cols["fc"].append(s.n_faces)
        cols["rad"].append(float(s.bounding_radius))
        cols["inr"].append(float(np.min(s.face_offsets)))
        cols["blo"].append(verts.min(axis=0))
        cols["bhi"].append(verts.max(axis=0))
        cols["small"].append(int(len(verts) <= SMALL_VERTS and s.n_faces <= SMALL_FACES
                                 and max(len(f) for f in s.faces) <= 6))
        cols["verts"].extend(verts)
        edges = sorted({(min(int(f[q]), int(f[(q + 1) % len(f)])), max(int(f[q]), int(f[(q + 1) % len(f)])))
                        for f in s.faces for q in range(len(f))})
        cols["es"].append(len(cols["ea"]))
        cols["ec"].append(len(edges))
        cols["ea"].extend(e[0] for e in edges)
        cols["eb"].extend(e[1] for e in edges)
        for f, n, d in zip(s.faces, s.face_normals, s.face_offsets):
            poly = verts[f]
            cen = poly.mean(axis=0)
            cols["fn"].append(n)
            cols["fo"].append(float(d))
            cols["fcen"].append(cen)
            cols["frad"].append(float(np.max(np.linalg.norm(poly - cen, axis=1))))
            cols["ist"].append(len(cols["fidx"]))
            cols["icn"].append(len(f))
            cols["fidx"].extend(int(x) for x in f)
    t = ShapeTable()

    def ints(key):
        return wp.array(np.asarray(cols[key], dtype=np.int32), dtype=wp.int32, device=device)

    def reals(key):
        return wp.array(np.asarray(cols[key], dtype=np.float64), dtype=Real, device=device)

    def vecs(key):
        return wp.array(np.asarray(cols[key], dtype=np.float64).reshape(-1, 3), dtype=Vec3, device=device)

    t.vert_start, t.vert_count, t.face_start, t.face_count = ints("vs"), ints("vc"), ints("fs"), ints("fc")
    t.edge_start, t.edge_count = ints("es"), ints("ec")
    t.radius, t.inradius = reals("rad"), reals("inr")
    t.box_lo, t.box_hi, t.small = vecs("blo"), vecs("bhi"), ints("small")
    t.verts, t.face_normal, t.face_offset = vecs("verts"), vecs("fn"), reals("fo")
    t.face_center, t.face_radius = vecs("fcen"), reals("frad")
    t.index_start, t.index_count, t.face_index = ints("ist"), ints("icn"), ints("fidx")
    t.edge_a, t.edge_b = ints("ea"), ints("eb")
    return t


# ---------------------------------------------------------------------------------------------------------------
# polygon helpers (on the scratch arrays of the caller, passed by reference)


@wp.func
def _clip(vb: wp.array(dtype=Vec3), rb: wp.array(dtype=Real), dr: int, src: int, cnt: int, dst: int, n: Vec3,
          d: Real):
    """Clip the convex polygon ``vb[src : src + cnt]`` to ``n . x <= d`` (Sutherland-Hodgman, branch-free body;
    ``rb[dr : dr + cnt]`` holds the distances).

    Returns -1 when no vertex is outside (polygon unchanged, nothing written), 0 when all are, else the vertex
    count of the result written to ``vb[dst : ...]`` (at most ``cnt + 1``, order kept)."""
    zero = Real(0.0)
    n_out = int(0)
    for k in range(cnt):
        s = wp.dot(n, vb[src + k]) - d
        rb[dr + k] = s
        n_out += wp.where(s > zero, 1, 0)
    if n_out == 0:
        return -1
    if n_out == cnt:
        return 0
    m = int(0)
    s0 = rb[dr + cnt - 1]
    p0 = vb[src + cnt - 1]
    for k in range(cnt):
        s1 = rb[dr + k]
        p1 = vb[src + k]
        in1 = s1 <= zero
        cross = (s0 <= zero) != in1
        t = wp.where(cross, s0 / (s0 - s1), zero)
        vb[dst + m] = p0 + t * (p1 - p0)  # the crossing point, kept if the edge crosses
        m += wp.where(cross, 1, 0)
        vb[dst + m] = p1  # the end point, kept if inside
        m += wp.where(in1, 1, 0)
        s0 = s1
        p0 = p1
    return m


@wp.func
def _clip_step(vb: wp.array(dtype=Vec3), rb: wp.array(dtype=Real), lay: _Layout, src: int, cnt: int, n: Vec3,
               d: Real):
    """One clip of the polygon at ``src`` (one of the two polygon buffers); returns its new ``(src, cnt)``.
    ``cnt`` becomes -1 (overflow) when the result could outgrow a buffer."""
    if cnt < 3:
        return src, cnt
    if cnt >= lay.mp - 1:
        return src, -1
    dst = lay.p0
    if src == lay.p0:
        dst = lay.p1
    r = _clip(vb, rb, lay.dr, src, cnt, dst, n, d)
    if r < 0:
        return src, cnt
    return dst, r


@wp.func
def _polygon_moments(vb: wp.array(dtype=Vec3), src: int, cnt: int, n: Vec3, o: Vec3):
    """Area (on the unit normal n) and first area moment about o of the polygon ``vb[src : src + cnt]``.

    Returns ``(area, sum over fan triangles of area_t (centroid_t - o))``."""
    q0 = vb[src] - o
    area2 = Real(0.0)
    mom = Vec3(Real(0.0), Real(0.0), Real(0.0))
    for k in range(1, cnt - 1):
        q1 = vb[src + k] - o
        q2 = vb[src + k + 1] - o
        t = wp.dot(n, wp.cross(q1 - q0, q2 - q0))
        area2 += t
        mom += t * (q0 + q1 + q2)
    return Real(0.5) * area2, mom * (Real(1.0) / Real(6.0))


@wp.func
def _range(verts: wp.array(dtype=Vec3), v0: int, nv: int, n: Vec3):
    """(min, max) of ``n . v`` over ``verts[v0 : v0 + nv]``."""
    lo = Real(1.0e300)
    hi = Real(-1.0e300)
    for k in range(nv):
        p = wp.dot(n, verts[v0 + k])
        lo = wp.min(lo, p)
        hi = wp.max(hi, p)
    return lo, hi


@wp.func
def _cap_box(verts: wp.array(dtype=Vec3), v0: int, nv: int, rb: wp.array(dtype=Real), pr: int,
             edge_a: wp.array(dtype=wp.int32), edge_b: wp.array(dtype=wp.int32), e0: int, ne: int,
             side: Real, level: Real):
    """Bounding box of the part ``side (m . x - level) <= 0`` of a convex body (``rb[pr + k] = m . verts[v0+k]``):
    of its vertices there and of the points where its edges cross the plane. (Scalar code: vector selects
    compile to stack round trips.)"""
    big = Real(1.0e300)
    zero = Real(0.0)
    lx = big
    ly = big
    lz = big
    hx = -big
    hy = -big
    hz = -big
    for k in range(nv):
        v = verts[v0 + k]
        if side * (rb[pr + k] - level) <= zero:
            lx = wp.min(lx, v[0])
            ly = wp.min(ly, v[1])
            lz = wp.min(lz, v[2])
            hx = wp.max(hx, v[0])
            hy = wp.max(hy, v[1])
            hz = wp.max(hz, v[2])
    for e in range(ne):
        a = edge_a[e0 + e]
        b = edge_b[e0 + e]
        sa = side * (rb[pr + a] - level)
        sb = side * (rb[pr + b] - level)
        if (sa <= zero) != (sb <= zero):
            va = verts[v0 + a]
            p = va + (sa / (sa - sb)) * (verts[v0 + b] - va)
            lx = wp.min(lx, p[0])
            ly = wp.min(ly, p[1])
            lz = wp.min(lz, p[2])
            hx = wp.max(hx, p[0])
            hy = wp.max(hy, p[1])
            hz = wp.max(hz, p[2])
    return Vec3(lx, ly, lz), Vec3(hx, hy, hz)


@wp.func
def _sphere_meets_box(c: Vec3, r: Real, lo: Vec3, hi: Vec3):
    dx = c[0] - wp.clamp(c[0], lo[0], hi[0])
    dy = c[1] - wp.clamp(c[1], lo[1], hi[1])
    dz = c[2] - wp.clamp(c[2], lo[2], hi[2])
    return dx * dx + dy * dy + dz * dz <= r * r


@wp.func
def _box_extent(n: Vec3, h: Vec3):
    return wp.abs(n[0]) * h[0] + wp.abs(n[1]) * h[1] + wp.abs(n[2]) * h[2]


@wp.func
def _has(mask: wp.uint64, k: int):
    return ((mask >> wp.uint64(k)) & _ONE64) != _ZERO64


@wp.func
def _clip_to_box(vb: wp.array(dtype=Vec3), rb: wp.array(dtype=Real), lay: _Layout, src: int, cnt: int, lo: Vec3,
                 hi: Vec3):
    """Clip the polygon at ``src`` by the sides of the box that it sticks out of; returns ``(src, cnt)``."""
    big = Real(1.0e300)
    lx = big
    ly = big
    lz = big
    hx = -big
    hy = -big
    hz = -big
    for k in range(cnt):
        p = vb[src + k]
        lx = wp.min(lx, p[0])
        ly = wp.min(ly, p[1])
        lz = wp.min(lz, p[2])
        hx = wp.max(hx, p[0])
        hy = wp.max(hy, p[1])
        hz = wp.max(hz, p[2])
    s = src
    c = cnt
    zero = Real(0.0)
    one = Real(1.0)
    if lx < lo[0]:
        s, c = _clip_step(vb, rb, lay, s, c, Vec3(-one, zero, zero), -lo[0])
    if hx > hi[0]:
        s, c = _clip_step(vb, rb, lay, s, c, Vec3(one, zero, zero), hi[0])
    if ly < lo[1]:
        s, c = _clip_step(vb, rb, lay, s, c, Vec3(zero, -one, zero), -lo[1])
    if hy > hi[1]:
        s, c = _clip_step(vb, rb, lay, s, c, Vec3(zero, one, zero), hi[1])
    if lz < lo[2]:
        s, c = _clip_step(vb, rb, lay, s, c, Vec3(zero, zero, -one), -lo[2])
    if hz > hi[2]:
        s, c = _clip_step(vb, rb, lay, s, c, Vec3(zero, zero, one), hi[2])
    return s, c


@wp.func
def _clip_face(vb: wp.array(dtype=Vec3), rb: wp.array(dtype=Real), lay: _Layout, cnt0: int, nf: Vec3, df: Real,
               pn: wp.array(dtype=Vec3), pd: wp.array(dtype=Real), nbase: int, dbase: int, pmask: wp.uint64,
               n_pl: int, box_lo: Vec3, box_hi: Vec3, eps: Real):
    """Clip the face polygon at ``lay.p0`` (``cnt0`` vertices, on the plane ``nf . x = df``) by the planes
    ``(pn[nbase + g], pd[dbase + g])`` for the set bits g of ``pmask``, then by the sides of the box it sticks out
    of. A plane that coincides with the polygon's own (same normal, offset within eps) is skipped: the polygon
    lies on it, and rounding must not cut it away. Returns ``(start, count)``; count -1 on overflow."""
    same = Real(1.0) - Real(1.0e-12)
    src = lay.p0
    cnt = cnt0
    for g in range(n_pl):
        if cnt < 3:
            break
        if _has(pmask, g):
            n = pn[nbase + g]
            d = pd[dbase + g]
            if wp.dot(n, nf) < same or wp.abs(d - df) > eps:
                src, cnt = _clip_step(vb, rb, lay, src, cnt, n, d)
    if cnt >= 3:
        src, cnt = _clip_to_box(vb, rb, lay, src, cnt, box_lo, box_hi)
    return src, cnt


# ---------------------------------------------------------------------------------------------------------------
# polyhedron - polyhedron


@wp.func
def overlap_polyhedra_moment_scratch(table: ShapeTable, shape_i: int, shape_j: int, rel_pos: Vec3, rel_rot: Quat,
                                     vb: wp.array(dtype=Vec3), rb: wp.array(dtype=Real), lay: _Layout):
    """Overlap of the convex shapes ``shape_i`` and ``shape_j`` of ``table``, in the body frame of i.

    ``rel_pos``: j's centroid in i's frame (m); ``rel_rot``: j's orientation relative to i (``q_i^* q_j``);
    ``vb``, ``rb``, ``lay``: the caller's scratch (module docstring, :func:`scratch_layout`). Returns
    ``(volume m^3, centroid (i frame, m), S (i frame, m^2), G (i frame, m^3))``, all zero when they do not
    overlap (a NaN volume if a clipped polygon outgrew the scratch). The contact area is ``|S|``, the normal
    ``S / |S|`` (from i towards j). ``G = sum over the overlap's faces on i of A_f c_f x n_f`` (origin at i's
    centroid) is the moment of the vector area, which gives the torques of a potential W(V):
    ``M_i = -W'(V) G`` and ``M_j = W'(V) (G - rel_pos x S)`` about the centroids (``G_j = -G`` on a closed
    surface). See the module docstring for the algorithm."""
    zero = Real(0.0)
    zv = Vec3(zero, zero, zero)
    big = Real(1.0e300)
    ri = table.radius[shape_i]
    rj = table.radius[shape_j]
    if wp.length_sq(rel_pos) >= (ri + rj) * (ri + rj):
        return zero, zv, zv, zv
    eps = _EPS_REL * (ri + rj)
    jn = lay.jn
    pr = lay.pr

    vi0 = table.vert_start[shape_i]
    nvi = table.vert_count[shape_i]
    vj0 = table.vert_start[shape_j]
    nvj = table.vert_count[shape_j]
    fi0 = table.face_start[shape_i]
    nfi = table.face_count[shape_i]
    fj0 = table.face_start[shape_j]
    nfj = table.face_count[shape_j]
    verts = table.verts
    fnorm = table.face_normal
    foff = table.face_offset
    index_start = table.index_start
    index_count = table.index_count
    face_index = table.face_index
    ini = table.inradius[shape_i]
    inj = table.inradius[shape_j]

    rot = wp.quat_to_matrix(rel_rot)
    for k in range(nvj):  # j's vertices in i's frame: vb[0 : nvj]
        vb[k] = rot * verts[vj0 + k] + rel_pos

    # --- 3. separating axes, least penetration ----------------------------------------------------------------
    # pen_f = d_f - min_j n_f . x, and min_j <= n_f . t - inradius_j gives pen_f >= d_f - n_f . t + inradius_j;
    # a face whose bound is not below the best so far can neither separate (pen > 0) nor be the least. The
    # faces most nearly facing the other body go first, so that the best is small early.
    ufi = int(0)
    ufv = -big
    for f in range(nfi):
        sv = wp.dot(fnorm[fi0 + f], rel_pos) - foff[fi0 + f]
        if sv > ufv:
            ufv = sv
            ufi = f
    ugi = int(0)
    ugv = -big
    for g in range(nfj):  # j's planes in i's frame: vb[jn + g], rb[g]
        n = rot * fnorm[fj0 + g]
        d = foff[fj0 + g] + wp.dot(n, rel_pos)
        vb[jn + g] = n
        rb[g] = d
        if -d > ugv:
            ugv = -d
            ugi = g
    best = big
    m_ax = zv
    a_lo = zero
    b_hi = zero
    from_i = int(1)
    sep = int(0)
    for pas in range(2):
        for f in range(nfi):
            if (pas == 0) != (f == ufi):
                continue
            n = fnorm[fi0 + f]
            d = foff[fi0 + f]
            if d - wp.dot(n, rel_pos) + inj < best:
                lo, hi = _range(vb, 0, nvj, n)
                if lo >= d - eps:
                    sep = 1
                    break
                if d - lo < best:
                    best = d - lo
                    m_ax = n
                    a_lo = lo
                    b_hi = d
                    from_i = 1
        if sep == 1:
            break
        for g in range(nfj):
            if (pas == 0) != (g == ugi):
                continue
            n = vb[jn + g]
            d = rb[g]
            if d + ini < best:
                lo, hi = _range(verts, vi0, nvi, n)
                if lo >= d - eps:
                    sep = 1
                    break
                if d - lo < best:
                    best = d - lo
                    m_ax = -n
                    a_lo = -d
                    b_hi = -lo
                    from_i = 0
        if sep == 1:
            break
    if sep == 1:
        return zero, zv, zv, zv

    # --- 4. the box B holding P: the box of the part of one body inside the other's face plane m (j below b, or
    # i above a), cut to the other body's own box -------------------------------------------------------------
    box_lo = zv
    box_hi = zv
    if from_i == 1:
        for k in range(nvj):
            rb[pr + k] = wp.dot(m_ax, vb[k])
        box_lo, box_hi = _cap_box(vb, 0, nvj, rb, pr, table.edge_a, table.edge_b, table.edge_start[shape_j],
                                  table.edge_count[shape_j], Real(1.0), b_hi)
        box_lo = wp.max(box_lo, table.box_lo[shape_i])
        box_hi = wp.min(box_hi, table.box_hi[shape_i])
    else:
        for k in range(nvi):
            rb[pr + k] = wp.dot(m_ax, verts[vi0 + k])
        box_lo, box_hi = _cap_box(verts, vi0, nvi, rb, pr, table.edge_a, table.edge_b, table.edge_start[shape_i],
                                  table.edge_count[shape_i], Real(-1.0), a_lo)
        jlo = Vec3(big, big, big)
        jhi = Vec3(-big, -big, -big)
        for k in range(nvj):
            jlo = wp.min(jlo, vb[k])
            jhi = wp.max(jhi, vb[k])
        box_lo = wp.max(box_lo, jlo)
        box_hi = wp.min(box_hi, jhi)
    epsv = Vec3(eps, eps, eps)
    box_lo = box_lo - epsv
    box_hi = box_hi + epsv
    if box_lo[0] > box_hi[0] or box_lo[1] > box_hi[1] or box_lo[2] > box_hi[2]:
        return zero, zv, zv, zv
    bc = Real(0.5) * (box_lo + box_hi)
    bh = Real(0.5) * (box_hi - box_lo)

    # --- 5. cull against B (bit k of a mask: face k). "j reaches the plane" is first decided from the inscribed
    # balls (max_j n . x >= n . t + inradius_j), the vertex loop only runs where that does not settle it ----------
    pl_i = _ZERO64  # i's planes that cut B: they clip j's faces
    act_i = _ZERO64  # i's faces to clip
    for f in range(nfi):
        n = fnorm[fi0 + f]
        d = foff[fi0 + f]
        pc = wp.dot(n, bc)
        pe = _box_extent(n, bh)
        if pc - pe > d:  # B lies outside i
            sep = 1
            break
        if pc + pe > d:
            pl_i = pl_i | (_ONE64 << wp.uint64(f))
            if _sphere_meets_box(table.face_center[fi0 + f], table.face_radius[fi0 + f], box_lo, box_hi):
                reach = wp.dot(n, rel_pos) + inj >= d - eps
                if not reach:
                    lo, hi = _range(vb, 0, nvj, n)
                    reach = hi >= d - eps  # j reaches the plane (coplanar faces count for i)
                if reach:
                    act_i = act_i | (_ONE64 << wp.uint64(f))
    if sep == 1:
        return zero, zv, zv, zv
    pl_j = _ZERO64
    act_j = _ZERO64
    for g in range(nfj):
        n = vb[jn + g]
        d = rb[g]
        pc = wp.dot(n, bc)
        pe = _box_extent(n, bh)
        if pc - pe > d:
            sep = 1
            break
        if pc + pe > d:
            pl_j = pl_j | (_ONE64 << wp.uint64(g))
            if _sphere_meets_box(rot * table.face_center[fj0 + g] + rel_pos, table.face_radius[fj0 + g], box_lo,
                                 box_hi):
                cross = ini > d + eps
                if not cross:
                    lo, hi = _range(verts, vi0, nvi, n)
                    cross = hi > d + eps  # i crosses the plane (coplanar faces were counted for i)
                if cross:
                    act_j = act_j | (_ONE64 << wp.uint64(g))
    if sep == 1:
        return zero, zv, zv, zv

    # --- 6., 7. clip and sum from o = the centre of B ---------------------------------------------------------
    # (two loops, i's faces and j's faces, rather than one with branches: vectors merged across branches cost
    # store-forwarding stalls in the generated code)
    o = bc
    vol = zero
    mom = zv
    s_vec = zv
    g_vec = zv
    bad = int(0)
    for f in range(nfi):
        if _has(act_i, f):
            s0 = index_start[fi0 + f]
            cnt = index_count[fi0 + f]
            for k in range(cnt):
                vb[lay.p0 + k] = verts[vi0 + face_index[s0 + k]]
            nf = fnorm[fi0 + f]
            df = foff[fi0 + f]
            src, c = _clip_face(vb, rb, lay, cnt, nf, df, vb, rb, jn, 0, pl_j, nfj, box_lo, box_hi, eps)
            if c < 0:
                bad = 1
            if c >= 3:
                area, pm = _polygon_moments(vb, src, c, nf, o)
                h = df - wp.dot(nf, o)
                vol += area * h
                mom += h * pm
                s_vec += area * nf
                g_vec += wp.cross(pm + area * o, nf)
    for g in range(nfj):
        if _has(act_j, g):
            s0 = index_start[fj0 + g]
            cnt = index_count[fj0 + g]
            for k in range(cnt):
                vb[lay.p0 + k] = vb[face_index[s0 + k]]
            ng = vb[jn + g]
            dg = rb[g]
            src, c = _clip_face(vb, rb, lay, cnt, ng, dg, fnorm, foff, fi0, fi0, pl_i, nfi, box_lo, box_hi, eps)
            if c < 0:
                bad = 1
            if c >= 3:
                area, pm = _polygon_moments(vb, src, c, ng, o)
                h = dg - wp.dot(ng, o)
                vol += area * h
                mom += h * pm

    if bad == 1:
        return Real(wp.nan), zv, zv, zv
    vol = vol / Real(3.0)
    if vol <= eps * wp.min(ri, rj) * wp.min(ri, rj):
        return zero, zv, zv, zv
    # pyramid centroids: o + 3/4 (c_f - o); mom holds sum h_f A_f (c_f - o)
    return vol, o + mom * (Real(0.25) / vol), s_vec, g_vec



# ---------------------------------------------------------------------------------------------------------------
# polyhedron - half-space (walls)


@wp.func
def overlap_polyhedron_halfspace_moment_scratch(table: ShapeTable, shape_i: int, plane_normal: Vec3,
                                                plane_offset: Real, vb: wp.array(dtype=Vec3),
                                                rb: wp.array(dtype=Real), lay: _Layout):
    """Overlap of shape ``shape_i`` with the solid half-space ``plane_normal . x <= plane_offset`` (i's frame).

    ``plane_normal``: the wall's unit normal, out of the solid (into the particles' side); ``vb``, ``rb``,
    ``lay``: the caller's scratch, as for :func:`overlap_polyhedra_moment_scratch`. Returns
    ``(volume, centroid, S, G)`` in i's frame (G as there). S sums i's faces inside the wall, so ``S = -A n``
    with A the area of i's section by the plane, and the normal ``S / |S|`` points from i into the wall.
    """
    zero = Real(0.0)
    zv = Vec3(zero, zero, zero)
    ri = table.radius[shape_i]
    if plane_offset <= -ri:  # the centre is at least R_i above the plane
        return zero, zv, zv, zv
    eps = _EPS_REL * ri
    vi0 = table.vert_start[shape_i]
    nvi = table.vert_count[shape_i]
    fi0 = table.face_start[shape_i]
    nfi = table.face_count[shape_i]
    lo = Real(1.0e300)
    for k in range(nvi):
        p = wp.dot(plane_normal, table.verts[vi0 + k]) - plane_offset
        rb[lay.pr + k] = p
        lo = wp.min(lo, p)
    if lo >= -eps:
        return zero, zv, zv, zv
    o = plane_offset * plane_normal  # on the wall plane: the wall's own face of P adds nothing to the sums
    vol = zero
    mom = zv
    s_vec = zv
    g_vec = zv
    bad = int(0)
    for f in range(nfi):
        s0 = table.index_start[fi0 + f]
        cnt = table.index_count[fi0 + f]
        reach = Real(1.0e300)
        for k in range(cnt):
            reach = wp.min(reach, rb[lay.pr + table.face_index[s0 + k]])
        if reach < eps:
            nf = table.face_normal[fi0 + f]
            df = table.face_offset[fi0 + f]
            for k in range(cnt):
                vb[lay.p0 + k] = table.verts[vi0 + table.face_index[s0 + k]]
            src = lay.p0
            c = cnt
            # a face on the wall's surface (same normal) is a face of P on i: kept whole, never cut by rounding
            if wp.dot(nf, plane_normal) < Real(1.0) - Real(1.0e-12) or wp.abs(df - plane_offset) > eps:
                src, c = _clip_step(vb, rb, lay, lay.p0, cnt, plane_normal, plane_offset)
            if c < 0:
                bad = 1
            if c >= 3:
                area, pm = _polygon_moments(vb, src, c, nf, o)
                h = df - wp.dot(nf, o)
                vol += area * h
                mom += h * pm
                s_vec += area * nf
                g_vec += wp.cross(pm + area * o, nf)
    if bad == 1:
        return Real(wp.nan), zv, zv, zv
    vol = vol / Real(3.0)
    if vol <= eps * ri * ri:
        return zero, zv, zv, zv
    return vol, o + mom * (Real(0.25) / vol), s_vec, g_vec
