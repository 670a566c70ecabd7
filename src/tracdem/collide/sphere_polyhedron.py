"""Geometry of a sphere against a convex polyhedron (mixed sphere/polyhedron scenes), as a pure ``@wp.func``.

Conventions
- Frame: everything is in the polyhedron's *body frame* (origin at its centroid, principal axes), the frame of
  :class:`~tracdem.shapes.overlap.ShapeTable`. The caller passes the sphere centre there,
  ``c = R_p^T (x_sphere - x_p)``, and rotates the results back (``n_world = R_p n``, ``q_world = x_p + R_p q``).
- Shapes: shape ``s`` of a :class:`~tracdem.shapes.overlap.ShapeTable` (``pack_shapes``): convex, faces with unit
  outward normals ``n_f`` and offsets ``d_f`` (the solid is ``n_f . x <= d_f``), vertex loops through
  ``face_index`` counter-clockwise seen from outside.
- Units: lengths in the table's unit (SI: m); ``dist`` and ``q`` in m, ``n`` dimensionless (unit).
- Results of :func:`sphere_polyhedron_geometry`: ``q`` the point of the polyhedron's surface closest to ``c``;
  ``dist`` the signed distance from ``c`` to the surface (``> 0`` outside, ``<= 0`` inside or on it); ``n`` the
  unit contact normal pointing *from the sphere centre towards the polyhedron* (the convention of
  :mod:`tracdem.collide.geometry` and of ``tracdem.collide.walls.sphere_primitive``: from i, the sphere,
  into j); ``feature`` which feature ``q`` lies on, 0 face, 1 edge, 2 vertex (0 for a centre inside).
- The normal is ``n = (q - c) / dist`` with the *signed* dist in both cases. Outside it is the unit vector from c
  to q. Inside, with f the face of least penetration, it is ``-n_f`` (minus the outward face normal): the same
  direction as just outside that face, so n is continuous across the surface and a centre that has crossed a
  face is still pushed back out along ``+n_f``, exactly as ``sphere_primitive`` keeps ``n = -n_wall`` for a
  centre behind a plane wall. (Taking ``n = +n_f`` inside would flip the force on crossing the surface.)
- A sphere of radius R touches when ``dist < R``; the overlap depth is ``R - dist``, the contact point ``q``, the
  force on the sphere along ``-n``.

Method (exact for a convex polyhedron, no iteration, no allocation: loops over the table's entries only)
1. Signed distances ``s_f = n_f . c - d_f`` to every face plane.
2. All ``s_f <= 0``: the centre is inside (or on the surface). The face of least penetration is the one with the
   largest ``s_f`` (the first of equal ones); ``dist = s_f``, ``n = -n_f``, ``q = c - s_f n_f`` (the projection
   of c onto that plane; for a deep centre this point need not lie on the face polygon itself).
3. Otherwise c is outside. Let q be the closest point of the solid. ``c - q`` lies in the normal cone at q,
   ``c - q = sum_f l_f n_f`` with ``l_f >= 0`` over the faces f through q (``n_f . q = d_f``), so
   ``|c - q|^2 = sum_f l_f (n_f . c - d_f) = sum_f l_f s_f > 0``: some face through q has ``s_f > 0``. Hence q
   lies on a face whose plane has c strictly on its outer side (a face "visible" from c). For each visible face
   the closest point on that convex polygon is computed: the projection ``c - s_f n_f`` when it lies inside the
   polygon (distance s_f), otherwise the closest point on its boundary edges. The nearest of these candidates
   is q, and it is exact: q is among the points compared (it lies on a visible face and is that face's closest
   point), and every candidate is a point of the surface, no nearer than q. A face whose plane is already
   farther than the best candidate is skipped. Edges and vertices shared by several visible faces are simply
   tested more than once; ties give equal distances, and any of the equal candidates is kept.
   ``dist = |q - c|`` and ``n = (q - c) / dist``; when q is a face projection, ``dist = s_f`` and ``n = -n_f``
   exactly (the same values without the rounding of q - c, which matters for a centre very close to a face).
4. Feature (outside only): q is checked against the vertices and edges of the face it was found on (a vertex or
   edge of the polyhedron through q is one of that face's): within ``1e-9 R_b`` (R_b the bounding radius) of a
   vertex -> 2, else within ``1e-9 R_b`` of an edge -> 1, else 0. A centre touching the surface exactly
   (``max s_f == 0``) is handled as inside: ``dist = 0``, ``n = -n_f``.

Contact law: this module gives geometry only. The contact is treated with the sphere law, as against a wall on
the closest feature: the overlap ``R - dist`` along ``n`` at the point ``q``, exactly like the sphere-wall contact
(``sphere_primitive`` with the geometry of :mod:`tracdem.collide.geometry`), the polyhedron locally replaced
by the plane through q normal to n.

CUDA: plain scalar/vector code in loops with run-time bounds over the table's arrays; no ``wp.zeros``, no
CPU-only constructs, so the same func compiles for CPU and CUDA.
"""

from __future__ import annotations

import warp as wp

from tracdem.collide.geometry import closest_point_segment
from tracdem.core.types import Real, Vec3
from tracdem.shapes.overlap import ShapeTable

__all__ = ["FEATURE_EDGE", "FEATURE_FACE", "FEATURE_VERTEX", "sphere_polyhedron_geometry"]

FEATURE_FACE = 0
FEATURE_EDGE = 1
FEATURE_VERTEX = 2

_FEATURE_RTOL = wp.constant(Real(1.0e-9))  # feature tolerance, relative to the bounding radius

wp.set_module_options({"enable_backward": False})


@wp.func
def _classify(table: ShapeTable, s: int, f: int, q: Vec3):
    """Feature of the surface point q found on face f of shape s: 2 at a vertex, 1 on an edge, 0 inside."""
    tol = _FEATURE_RTOL * table.radius[s]
    tol2 = tol * tol
    v0 = table.vert_start[s]
    i0 = table.index_start[f]
    cnt = table.index_count[f]
    dv2 = Real(1.0e300)
    de2 = Real(1.0e300)
    for k in range(cnt):
        va = table.verts[v0 + table.face_index[i0 + k]]
        vb = table.verts[v0 + table.face_index[i0 + (k + 1) % cnt]]
        dv2 = wp.min(dv2, wp.length_sq(q - va))
        de2 = wp.min(de2, wp.length_sq(q - closest_point_segment(q, va, vb)))
    if dv2 <= tol2:
        return 2
    if de2 <= tol2:
        return 1
    return 0


@wp.func
def sphere_polyhedron_geometry(table: ShapeTable, s: int, c: Vec3):
    """Closest surface point, signed distance, contact normal and feature of shape ``s`` for the centre ``c``.

    Body frame of the shape. Returns ``(q, dist, n, feature)``: ``q`` (Vec3) the closest point of the surface;
    ``dist`` (Real) signed distance, ``> 0`` outside, ``<= 0`` inside; ``n`` (Vec3) unit normal from the centre
    towards the polyhedron, ``(q - c) / dist`` (inside: ``-n_f`` of the face f of least penetration, i.e. of the
    largest ``n_f . c - d_f``, with ``q`` the projection of c onto its plane); ``feature`` (int) 0 face, 1 edge,
    2 vertex (inside: 0). See the module docstring for the method."""
    zero = Real(0.0)
    v0 = table.vert_start[s]
    f0 = table.face_start[s]
    nf = table.face_count[s]

    # 1. the face of least penetration (largest signed plane distance)
    smax = Real(-1.0e300)
    fmax = f0
    for k in range(nf):
        sd = wp.dot(table.face_normal[f0 + k], c) - table.face_offset[f0 + k]
        if sd > smax:
            smax = sd
            fmax = f0 + k

    # 2. inside or on the surface
    if smax <= zero:
        nrm = table.face_normal[fmax]
        return c - smax * nrm, smax, -nrm, 0

    # 3. outside: the nearest of the closest points on the faces visible from c
    best_d = Real(1.0e300)
    best_q = c
    best_n = -table.face_normal[fmax]
    best_f = fmax
    for k in range(nf):
        f = f0 + k
        nrm = table.face_normal[f]
        sd = wp.dot(nrm, c) - table.face_offset[f]
        if sd > zero and sd < best_d:  # a face farther than the best candidate cannot hold a nearer point
            i0 = table.index_start[f]
            cnt = table.index_count[f]
            y = c - sd * nrm
            inside = int(1)
            for a in range(cnt):
                va = table.verts[v0 + table.face_index[i0 + a]]
                vb = table.verts[v0 + table.face_index[i0 + (a + 1) % cnt]]
                # n x (vb - va) points into the polygon (counter-clockwise seen from outside)
                if wp.dot(y - va, wp.cross(nrm, vb - va)) < zero:
                    inside = 0
            if inside == 1:
                best_d = sd
                best_q = y
                best_n = -nrm  # exact; (y - c) / sd would carry the rounding of y relative to a small sd
                best_f = f
            else:
                for a in range(cnt):
                    va = table.verts[v0 + table.face_index[i0 + a]]
                    vb = table.verts[v0 + table.face_index[i0 + (a + 1) % cnt]]
                    p = closest_point_segment(c, va, vb)
                    d = wp.length(p - c)
                    if d < best_d:
                        best_d = d
                        best_q = p
                        best_f = f
                        if d > zero:
                            best_n = (p - c) / d
                        else:
                            best_n = -nrm

    return best_q, best_d, best_n, _classify(table, s, best_f, best_q)
