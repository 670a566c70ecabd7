"""Particle shapes: convex polyhedra (hull, faces, mass properties, principal frame) and their overlap geometry.

- :class:`ConvexPolyhedron` (``tracdem.shapes.polyhedron``): host-side shape, built once per shape.
- ``tracdem.shapes.overlap``: the device routines ``overlap_polyhedra_moment_scratch`` /
  ``overlap_polyhedron_halfspace_moment_scratch`` (``@wp.func``, on caller-owned scratch, as the contact kernel
  calls them) and the packed :class:`~tracdem.shapes.overlap.ShapeTable`.
- :func:`polyhedron_overlap`, :func:`polyhedron_halfspace_overlap`: the same routines for one pair, from Python,
  in world coordinates.

``import tracdem.shapes`` stays light: Warp kernels are built and compiled on the first call, scipy is imported
when a hull is built. (No ``from __future__ import annotations`` here: the kernel of :func:`_overlap_kernel` is
defined after its imports, inside the function, and Warp needs its annotations as objects.)
"""

from typing import NamedTuple

import numpy as np

from tracdem.shapes.polyhedron import ConvexPolyhedron, mass_properties

__all__ = [
    "ConvexPolyhedron", "PolyhedronOverlap", "mass_properties", "polyhedron_halfspace_overlap",
    "polyhedron_overlap",
]


class PolyhedronOverlap(NamedTuple):
    """Overlap of two convex bodies a and b (or a body and a wall), world frame, SI units.

    volume (m^3); centroid (3,) m; vector_area (3,) m^2: S, the sum of area * outward normal over the overlap's
    faces on a's surface; area = |S| (m^2); normal = S / |S| (unit, from a towards b; zeros when no contact).
    """

    volume: float
    centroid: np.ndarray
    vector_area: np.ndarray
    area: float
    normal: np.ndarray


def _result(vol: float, cen_body: np.ndarray, s_body: np.ndarray, shape: ConvexPolyhedron) -> PolyhedronOverlap:
    if vol <= 0.0:
        z = np.zeros(3)
        return PolyhedronOverlap(0.0, z, z.copy(), 0.0, z.copy())
    cen = shape.to_input_frame(cen_body[None, :])[0]
    s = s_body @ shape.rotation  # body -> input frame: R^T s
    area = float(np.linalg.norm(s))
    return PolyhedronOverlap(float(vol), cen, s, area, s / area if area > 0.0 else np.zeros(3))


def _rel_pose(a: ConvexPolyhedron, b: ConvexPolyhedron) -> tuple[np.ndarray, np.ndarray]:
    """b's centroid and orientation in a's body frame (position (3,), quaternion (x, y, z, w))."""
    from scipy.spatial.transform import Rotation

    pos = a.rotation @ (b.centroid - a.centroid)
    quat = Rotation.from_matrix(a.rotation @ b.rotation.T).as_quat()
    return pos, quat


_KERNELS: dict = {}


def _overlap_kernel(small: bool):
    """The kernel of the two helpers below (built on first use, one per layout): one thread evaluates the pair
    (shape 0, shape 1) of its table (``wall == 0``) or shape 0 against the half-space ``plane_normal . x <=
    plane_offset`` (``wall == 1``) through the contact kernel's routines, on scratch allocated as
    ``tracdem.collide.polyhedra`` allocates it (``small``: every shape of the table is small)."""
    if small in _KERNELS:
        return _KERNELS[small]
    import warp as wp

    from tracdem.core.types import Quat, Real, Vec3
    from tracdem.shapes.overlap import (
        SCRATCH_REAL,
        SCRATCH_VEC3,
        SMALL_SCRATCH_REAL,
        SMALL_SCRATCH_VEC3,
        ShapeTable,
        overlap_polyhedra_moment_scratch,
        overlap_polyhedron_halfspace_moment_scratch,
        scratch_layout,
    )

    n_vec = SMALL_SCRATCH_VEC3 if small else SCRATCH_VEC3
    n_real = SMALL_SCRATCH_REAL if small else SCRATCH_REAL
    flag = 1 if small else 0

    @wp.kernel(module="unique", module_options={"enable_backward": False, "max_unroll": 1})
    def overlap_one(table: ShapeTable, wall: int, rel_pos: Vec3, rel_rot: Quat, plane_normal: Vec3,
                    plane_offset: Real, volume: wp.array(dtype=Real), centroid: wp.array(dtype=Vec3),
                    vector_area: wp.array(dtype=Vec3)):
        vb = wp.zeros(shape=wp.static(n_vec), dtype=Vec3)
        rb = wp.zeros(shape=wp.static(n_real), dtype=Real)
        lay = scratch_layout(wp.static(flag))
        if wall == 0:
            v, c, s, g = overlap_polyhedra_moment_scratch(table, 0, 1, rel_pos, rel_rot, vb, rb, lay)
            volume[0] = v
            centroid[0] = c
            vector_area[0] = s
        else:
            v, c, s, g = overlap_polyhedron_halfspace_moment_scratch(table, 0, plane_normal, plane_offset, vb, rb,
                                                                     lay)
            volume[0] = v
            centroid[0] = c
            vector_area[0] = s

    _KERNELS[small] = overlap_one
    return overlap_one


def _run_one(shapes: list, wall: int, pos, quat, plane_normal, plane_offset: float, device: str):
    """(V, centroid, S) in the body frame of shapes[0], by :func:`_overlap_kernel`."""
    import warp as wp

    from tracdem.core.types import Quat, Real, Vec3
    from tracdem.shapes.overlap import pack_shapes

    table = pack_shapes(shapes, device=device)
    small = bool(np.all(table.small.numpy() == 1))  # the smaller scratch suffices, as in the simulation
    vol = wp.zeros(1, dtype=Real, device=device)
    cen = wp.zeros(1, dtype=Vec3, device=device)
    svec = wp.zeros(1, dtype=Vec3, device=device)
    wp.launch(_overlap_kernel(small), dim=1, device=device, inputs=[
        table, wall, Vec3(*pos), Quat(*quat), Vec3(*plane_normal), Real(plane_offset),
    ], outputs=[vol, cen, svec])
    return float(vol.numpy()[0]), cen.numpy()[0], svec.numpy()[0]


def polyhedron_overlap(vertices_a, vertices_b, *, device: str = "cpu") -> PolyhedronOverlap:
    """Overlap of the convex hulls of two world-frame vertex sets ``(n, 3)``, by the simulation's own routine.

    Returns :class:`PolyhedronOverlap` (S on a's faces); zero volume and area when they do not overlap.
    """
    a = ConvexPolyhedron.from_vertices(vertices_a)
    b = ConvexPolyhedron.from_vertices(vertices_b)
    pos, quat = _rel_pose(a, b)
    vol, cen, svec = _run_one([a, b], 0, pos, quat, np.zeros(3), 0.0, device)
    return _result(vol, cen, svec, a)


def polyhedron_halfspace_overlap(vertices, plane_normal, plane_offset: float, *,
                                 device: str = "cpu") -> PolyhedronOverlap:
    """Overlap of the convex hull of ``vertices`` (n, 3) with the solid half-space ``n . x <= plane_offset``
    (world frame; ``plane_normal`` points out of the solid, it is normalised here). S sums the body's faces, so
    the normal is ``-n``: from the body into the wall."""
    a = ConvexPolyhedron.from_vertices(vertices)
    n = np.asarray(plane_normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    nb = a.rotation @ n
    db = float(plane_offset) - float(np.dot(n, a.centroid))
    vol, cen, svec = _run_one([a], 1, np.zeros(3), [0.0, 0.0, 0.0, 1.0], nb, db, device)
    return _result(vol, cen, svec, a)
