"""Convex polyhedra on the host: hull, polygonal faces, exact mass properties, the principal (body) frame.

A :class:`ConvexPolyhedron` is built once per shape from a point set (its convex hull, scipy's Qhull), with the
hull's coplanar triangles merged into polygonal faces. Everything it stores is in the *body frame*: the origin is
the centroid and the axes are the principal axes of inertia, so the inertia tensor is diagonal there (this is the
frame the rigid-body integrator expects). ``rotation`` and ``centroid`` say where that frame sits in the frame of
the input points: ``x_body = rotation @ (x_input - centroid)``, ``x_input = rotation.T @ x_body + centroid``.

Conventions
- Faces are lists of vertex indices, counter-clockwise seen from outside (right hand: the outward normal).
- Face planes: unit outward normal ``n_f`` and offset ``d_f``; the solid is ``n_f . x <= d_f`` for every face.
- Units: the input's length unit (SI: m). ``volume`` m^3; ``inertia`` the principal moments per unit density
  (m^5), so ``density * inertia`` is in kg m^2; ``mass(density)`` and ``principal_inertia(density)`` scale them.

Mass properties (exact for the polyhedron, no sampling): each face is fanned into triangles and each triangle
(a, b, c) closes a tetrahedron with a reference point p. With ``D = (a-p) . ((b-p) x (c-p))`` (six times its signed
volume) the tetrahedron's volume is ``D / 6``, its first moment ``D / 24 (a + b + c - 3p)`` and its second moment
(covariance about p) ``C = D / 120 (A A^T + B B^T + C C^T + (A + B + C)(A + B + C)^T)`` with A, B, C the vertices
relative to p. Summed over the surface this is the divergence theorem (Mirtich 1996; Eberly, "Polyhedral mass
properties"; Tonon 2004 for the covariance form). About the centroid c: ``C_c = C - V (c - p)(c - p)^T`` and the
inertia tensor per unit density is ``J = tr(C_c) 1 - C_c``; its eigenvectors are the principal axes.

When two or three principal moments coincide (cube, regular tetrahedron, regular prisms about their axis) the
principal axes are not unique; the body frame then keeps the input axes wherever it can (a cube given axis-aligned
keeps its faces normal to x, y, z; ``cuboid(a, b, c)`` keeps a along x). For distinct moments the axes are ordered
to match the input axes as closely as possible, not by size.

Modified inertia tensor (the paper's 2000-cube slide-box run "is conducted with a modified inertia tensor", no
factor given): :meth:`ConvexPolyhedron.modified_inertia` returns ``factor *`` the exact principal moments. The
default factor is 1 (exact). BlazeDEM-GPU, the code of the paper, reads each particle's tensor from its shape file
in units of the *bounding sphere's* moment ``(2/5) m R_b^2`` (``V4.0/src/main.cpp`` of the public BlazeDEM-GPU
sources: ``InertiaT[g] = InertiaT_file[g]^-1 / (0.4 R^2 m)``, R the bounding radius); its unit-test cube file gives
the identity there, i.e. moments ``(2/5) m R_b^2 = 0.3 m L^2`` for a cube instead of the exact ``m L^2 / 6``: a factor
of 1.8. :meth:`ConvexPolyhedron.bounding_sphere_inertia_factor` returns that factor for any shape, so
``shape.modified_inertia(shape.bounding_sphere_inertia_factor(), density=rho)`` reproduces the BlazeDEM
convention. Larger moments slow rotations and damp the rattling of flat faces; the exact value stays the default
because the paper states no number.
"""

from __future__ import annotations

import itertools
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["MAX_SHAPE_VERTICES", "ConvexPolyhedron", "mass_properties"]

#: most points a shape is built from (the input of the hull: ``from_vertices``' points, a mesh file's distinct
#: vertices). The hull and the face merging run in Python over the hull's triangles, so a scanned mesh of millions
#: of vertices would take hours; at the cap the hull takes about a second (points on a sphere, every one a hull
#: vertex). The contact routines take far smaller shapes (``tracdem.shapes.overlap.MAX_VERTS``/``MAX_FACES``),
#: checked by ``Scene.validate`` for the shapes a scene uses.
MAX_SHAPE_VERTICES = 10_000
# a binary or ASCII STL with more triangles than this is refused before its vertices are read: a closed mesh of
# V distinct vertices has 2 V - 4 (+ 4 per handle) triangles, so this many means about twice the cap
_MAX_STL_TRIANGLES = 4 * MAX_SHAPE_VERTICES
_SIMPLIFY = "decimate the mesh first (e.g. MeshLab's quadric edge collapse, or Blender's Decimate modifier)"

# relative tolerance for merging coplanar hull triangles into one face (normals and offsets, in units of the
# shape's size); Qhull's own merging works at about 1e-13 for double input
_COPLANAR_RTOL = 1e-9
# relative tolerance below which two principal moments count as equal (axes then kept as given)
_MOMENT_RTOL = 1e-9


def mass_properties(vertices: np.ndarray, faces) -> tuple[float, np.ndarray, np.ndarray]:
    """Volume, centroid and inertia tensor per unit density about the centroid of a closed polyhedron.

    ``vertices`` (n, 3); ``faces`` a sequence of index lists, counter-clockwise seen from outside (any closed,
    consistently oriented surface works, convex or not). Returns ``(V, c, J)`` with V in m^3, c (3,) in m and
    J (3, 3) in m^5 (multiply by the density for kg m^2). Exact up to rounding: the divergence theorem over the
    fan-triangulated faces (see the module docstring for the tetrahedron formulas).
    """
    v = np.asarray(vertices, dtype=np.float64)
    tris = np.array([(f[0], f[k], f[k + 1]) for f in faces for k in range(1, len(f) - 1)], dtype=np.int64)
    p = v.mean(axis=0)  # reference point inside (or near) the body: keeps the sums well conditioned
    a, b, c = v[tris[:, 0]] - p, v[tris[:, 1]] - p, v[tris[:, 2]] - p
    d = np.einsum("ij,ij->i", a, np.cross(b, c))  # 6 x signed tetrahedron volume
    vol = d.sum() / 6.0
    if not vol > 0.0:
        raise ValueError(f"the surface encloses no positive volume (V = {vol!r}); faces must be outward-oriented")
    first = (d[:, None] * (a + b + c)).sum(axis=0) / 24.0
    cen_rel = first / vol
    s = a + b + c
    cov = (np.einsum("i,ij,ik->jk", d, a, a) + np.einsum("i,ij,ik->jk", d, b, b)
           + np.einsum("i,ij,ik->jk", d, c, c) + np.einsum("i,ij,ik->jk", d, s, s)) / 120.0
    cov_c = cov - vol * np.outer(cen_rel, cen_rel)
    inertia = np.trace(cov_c) * np.eye(3) - cov_c
    return float(vol), p + cen_rel, 0.5 * (inertia + inertia.T)


def _principal_axes(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R (rows: principal axes, det +1) and the moments, with the axes matched to the input axes.

    ``R @ J @ R.T`` is diagonal. Degenerate moments keep the input axes (see the module docstring).
    """
    scale = float(np.max(np.abs(np.diag(inertia))))
    off = inertia - np.diag(np.diag(inertia))
    if np.max(np.abs(off)) <= _MOMENT_RTOL * scale:
        return np.eye(3), np.diag(inertia).copy()
    w, vec = np.linalg.eigh(inertia)  # columns are eigenvectors
    axes = [vec[:, k] for k in range(3)]
    close = [abs(w[k] - w[(k + 1) % 3]) <= _MOMENT_RTOL * scale for k in range(3)]
    if sum(close) >= 2:  # all three equal (cannot happen here: off-diagonals would be ~0), keep the input axes
        return np.eye(3), np.diag(inertia).copy()
    if any(close):  # one pair equal: unique axis u, choose the pair's axes from the input axes
        k = close.index(True)
        pair = (k, (k + 1) % 3)
        u_idx = 3 - sum(pair)
        u = axes[u_idx]
        e = np.eye(3)[int(np.argmin(np.abs(u)))]  # the input axis most nearly in the plane of the pair
        a1 = e - np.dot(e, u) * u
        a1 /= np.linalg.norm(a1)
        axes[pair[0]], axes[pair[1]] = a1, np.cross(u, a1)
    m = np.array(axes)  # rows
    best, best_score = None, -1.0
    for perm in itertools.permutations(range(3)):  # row k of the result ~ input axis k
        score = sum(abs(m[perm[k], k]) for k in range(3))
        if score > best_score:
            best, best_score = perm, score
    rot = np.array([m[best[k]] * (1.0 if m[best[k], k] >= 0.0 else -1.0) for k in range(3)])
    if np.linalg.det(rot) < 0.0:
        k = int(np.argmin([abs(rot[i, i]) for i in range(3)]))
        rot[k] = -rot[k]
    moments = np.einsum("ij,jk,ik->i", rot, inertia, rot)
    return rot, moments


# hull triangles above which the hull's faces are found by vectorised code (a few seconds at MAX_SHAPE_VERTICES
# instead of a minute); below it, which includes every shape the contact routines take, by the loop over faces
_FAST_HULL = 256


def _polygon(points: np.ndarray, idx: np.ndarray, n0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The points ``idx`` of one planar face (outward normal about ``n0``) ordered counter-clockwise about the
    normal, with the face's Newell normal and offset."""
    pts = points[idx]
    c = pts.mean(axis=0)
    u = pts[0] - c
    u -= np.dot(u, n0) * n0
    u /= np.linalg.norm(u)
    w = np.cross(n0, u)
    ang = np.arctan2((pts - c) @ w, (pts - c) @ u)
    order = idx[np.argsort(ang)]  # counter-clockwise about the outward normal
    poly = points[order]
    # Newell's normal of the ordered polygon (exact for exactly planar input), offset the mean
    nn = np.cross(poly, np.roll(poly, -1, axis=0)).sum(axis=0)
    nn /= np.linalg.norm(nn)
    return order, nn, float(np.mean(poly @ nn))


def _hull_faces(points: np.ndarray, *, fast: bool | None = None
                ) -> tuple[np.ndarray, list[list[int]], np.ndarray, np.ndarray]:
    """Convex hull of ``points`` with coplanar triangles merged: (vertices, faces, normals, offsets).

    ``fast``: find the faces with vectorised code (default: above ``_FAST_HULL`` hull triangles); both ways give
    the same faces in the same order (``tests/shapes/test_shape_limits.py``)."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(points)
    scale = float(np.max(np.linalg.norm(points - points.mean(axis=0), axis=1)))
    eq = hull.equations  # n . x + e <= 0 inside, |n| = 1
    if fast is None:
        fast = len(hull.simplices) > _FAST_HULL
    groups = _coplanar_groups_fast(hull, scale) if fast else _coplanar_groups(hull, scale)

    used = np.unique(hull.simplices)
    remap = -np.ones(len(points), dtype=np.int64)
    remap[used] = np.arange(len(used))
    verts = points[used]
    faces, normals, offsets = [], [], []
    if fast:  # every single-triangle face at once, in the loop's arithmetic
        single = np.array([len(t) == 1 for t in groups])
        tri = np.array([t[0] for t in groups])[single]
        if len(tri):
            order, nn, off = _triangles(points, np.sort(hull.simplices[tri], axis=1), eq[tri, :3])
            s_faces = iter(remap[order].tolist())
            s_normals, s_offsets = iter(nn), iter(off.tolist())
    for k, tris in enumerate(groups):
        if fast and single[k]:
            faces.append(next(s_faces))
            normals.append(next(s_normals))
            offsets.append(next(s_offsets))
            continue
        order, nn, off = _polygon(points, np.unique(hull.simplices[tris]), eq[tris[0], :3])
        faces.append([int(remap[q]) for q in order])
        normals.append(nn)
        offsets.append(off)
    return verts, faces, np.array(normals), np.array(offsets)


def _coplanar_groups(hull, scale: float) -> list[list[int]]:
    """The hull's triangles grouped into planar faces (union-find over neighbours with equal planes), each group
    in ascending order, the groups in the order of their first triangle."""
    eq = hull.equations
    parent = list(range(len(hull.simplices)))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for t, nbrs in enumerate(hull.neighbors):
        for u in nbrs:
            if (np.dot(eq[t, :3], eq[u, :3]) > 1.0 - _COPLANAR_RTOL
                    and abs(eq[t, 3] - eq[u, 3]) <= _COPLANAR_RTOL * scale):
                ra, rb = find(t), find(int(u))
                if ra != rb:
                    parent[rb] = ra
    groups: dict[int, list[int]] = {}
    for t in range(len(hull.simplices)):
        groups.setdefault(find(t), []).append(t)
    return list(groups.values())


def _coplanar_groups_fast(hull, scale: float) -> list[list[int]]:
    """``_coplanar_groups`` with the neighbour tests vectorised and the union-find done by scipy."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    eq = hull.equations
    nt = len(hull.simplices)
    t = np.repeat(np.arange(nt), hull.neighbors.shape[1])
    u = hull.neighbors.ravel()
    same = ((np.einsum("ij,ij->i", eq[t, :3], eq[u, :3]) > 1.0 - _COPLANAR_RTOL)
            & (np.abs(eq[t, 3] - eq[u, 3]) <= _COPLANAR_RTOL * scale))
    graph = coo_matrix((np.ones(int(same.sum())), (t[same], u[same])), shape=(nt, nt))
    _, label = connected_components(graph, directed=False)
    by_label = np.argsort(label, kind="stable")  # triangles of each label, ascending
    bounds = np.searchsorted(label[by_label], np.arange(label.max() + 2))
    groups = [by_label[bounds[g]:bounds[g + 1]].tolist() for g in range(len(bounds) - 1)]
    return sorted(groups, key=lambda g: g[0])


def _triangles(points: np.ndarray, idx: np.ndarray, n0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``_polygon`` for many triangles at once: ``idx`` (m, 3) sorted vertex indices, ``n0`` (m, 3)."""
    pts = points[idx]
    c = pts.mean(axis=1)
    u = pts[:, 0] - c
    u -= np.einsum("ij,ij->i", u, n0)[:, None] * n0
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(n0, u)
    d = pts - c[:, None]
    ang = np.arctan2(np.einsum("ijk,ik->ij", d, w), np.einsum("ijk,ik->ij", d, u))
    order = np.take_along_axis(idx, np.argsort(ang, axis=1), axis=1)
    poly = points[order]
    nn = np.cross(poly, np.roll(poly, -1, axis=1)).sum(axis=1)
    nn /= np.linalg.norm(nn, axis=1, keepdims=True)
    return order, nn, np.einsum("ijk,ik->ij", poly, nn).mean(axis=1)


def _newell(body: np.ndarray, faces: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals and offsets of the ordered polygons ``faces`` of the points ``body`` (Newell's method)."""
    normals = np.empty((len(faces), 3))
    offsets = np.empty(len(faces))
    if len(faces) <= _FAST_HULL:
        for k, f in enumerate(faces):
            poly = body[f]
            nn = np.cross(poly, np.roll(poly, -1, axis=0)).sum(axis=0)
            nn /= np.linalg.norm(nn)
            normals[k] = nn
            offsets[k] = float(np.mean(poly @ nn))
        return normals, offsets
    sizes = np.array([len(f) for f in faces])
    for m in np.unique(sizes):  # faces of m vertices at once
        which = np.flatnonzero(sizes == m)
        poly = body[np.array([faces[k] for k in which])]
        nn = np.cross(poly, np.roll(poly, -1, axis=1)).sum(axis=1)
        nn /= np.linalg.norm(nn, axis=1, keepdims=True)
        normals[which] = nn
        offsets[which] = np.einsum("ijk,ik->ij", poly, nn).mean(axis=1)
    return normals, offsets


@dataclass(frozen=True, eq=False)
class ConvexPolyhedron:
    """A convex polyhedron in its body (principal) frame. Build it with :meth:`from_vertices` or a helper.

    Attributes (body frame, SI):
      vertices (nv, 3) m; faces: tuple of int arrays (counter-clockwise seen from outside);
      face_normals (nf, 3) unit outward; face_offsets (nf,) m (solid: ``n . x <= d``); volume m^3;
      inertia (3,) principal moments per unit density, m^5; bounding_radius m (max vertex distance from the
      centroid); rotation (3, 3) input frame -> body frame; centroid (3,) the centroid in the input frame, m.
    """

    vertices: np.ndarray
    faces: tuple[np.ndarray, ...]
    face_normals: np.ndarray
    face_offsets: np.ndarray
    volume: float
    inertia: np.ndarray
    bounding_radius: float
    rotation: np.ndarray
    centroid: np.ndarray

    # ---- construction -------------------------------------------------------------------------------------
    @classmethod
    def from_vertices(cls, points) -> ConvexPolyhedron:
        """The convex hull of ``points`` ((n, 3), 4 <= n <= ``MAX_SHAPE_VERTICES``, not all coplanar), in its
        principal frame."""
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 4:
            raise ValueError(f"need an (n, 3) array of n >= 4 points, got shape {pts.shape}")
        if len(pts) > MAX_SHAPE_VERTICES:
            raise ValueError(f"{len(pts):,} points; a particle shape is the convex hull of at most "
                             f"{MAX_SHAPE_VERTICES:,}: simplify the point set first")
        if not np.all(np.isfinite(pts)):
            raise ValueError("points must be finite")
        try:
            verts, faces, _, _ = _hull_faces(pts)
        except Exception as exc:  # scipy.spatial.QhullError: flat or degenerate input
            raise ValueError(f"the points span no volume (convex hull failed: {exc})") from exc
        vol, cen, j_in = mass_properties(verts, faces)
        rot, moments = _principal_axes(j_in)
        body = (verts - cen) @ rot.T
        # normals and offsets again in the body frame, from the ordered polygons (Newell)
        normals, offsets = _newell(body, faces)
        return cls(
            vertices=body,
            faces=tuple(np.asarray(f, dtype=np.int32) for f in faces),
            face_normals=np.array(normals),
            face_offsets=np.array(offsets),
            volume=vol,
            inertia=moments,
            bounding_radius=float(np.max(np.linalg.norm(body, axis=1))),
            rotation=rot,
            centroid=cen,
        )

    @classmethod
    def cuboid(cls, a: float, b: float, c: float) -> ConvexPolyhedron:
        """Box with sides a, b, c (m) along x, y, z."""
        h = 0.5 * np.array([a, b, c], dtype=np.float64)
        pts = np.array(list(itertools.product((-1.0, 1.0), repeat=3))) * h
        return cls.from_vertices(pts)

    @classmethod
    def cube(cls, side: float) -> ConvexPolyhedron:
        """Cube of edge ``side`` (m), faces normal to x, y, z. I = m side^2 / 6 about every axis."""
        return cls.cuboid(side, side, side)

    @classmethod
    def tetrahedron(cls, edge: float) -> ConvexPolyhedron:
        """Regular tetrahedron of edge length ``edge`` (m): V = edge^3 / (6 sqrt 2), I = m edge^2 / 20."""
        pts = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=np.float64)
        return cls.from_vertices(pts * (edge / (2.0 * np.sqrt(2.0))))

    @classmethod
    def octahedron(cls, edge: float) -> ConvexPolyhedron:
        """Regular octahedron of edge length ``edge`` (m), vertices on the axes: V = sqrt(2)/3 edge^3,
        I = m edge^2 / 10."""
        a = edge / np.sqrt(2.0)
        pts = np.vstack([np.eye(3) * a, -np.eye(3) * a])
        return cls.from_vertices(pts)

    @classmethod
    def prism(cls, n_sides: int, circumradius: float, height: float) -> ConvexPolyhedron:
        """Right prism over a regular polygon of ``n_sides`` (3: triangular, 6: hexagonal; any n >= 3) with the
        given circumradius (m), axis along z, length ``height`` (m); a vertex of the polygon on +x."""
        if n_sides < 3:
            raise ValueError("a prism needs n_sides >= 3")
        t = 2.0 * np.pi * np.arange(n_sides) / n_sides
        ring = np.stack([circumradius * np.cos(t), circumradius * np.sin(t)], axis=1)
        pts = np.vstack([np.column_stack([ring, np.full(n_sides, -0.5 * height)]),
                         np.column_stack([ring, np.full(n_sides, 0.5 * height)])])
        return cls.from_vertices(pts)

    @classmethod
    def extruded(cls, polygon, offset) -> ConvexPolyhedron:
        """The solid swept by the planar convex ``polygon`` ((k, 3), m) moved by the vector ``offset`` (m): the hull
        of the polygon and its translate (a right prism when ``offset`` is normal to the polygon). Its pose in the
        input frame is :meth:`input_pose`."""
        v = np.asarray(polygon, dtype=np.float64)
        return cls.from_vertices(np.vstack([v, v + np.asarray(offset, dtype=np.float64)]))

    def input_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Position (m) and orientation (unit quaternion x, y, z, w) that place the body frame on the input frame
        of :meth:`from_vertices`: ``x_input = rotate(q, x_body) + position``."""
        from scipy.spatial.transform import Rotation

        return self.centroid.copy(), Rotation.from_matrix(self.rotation.T).as_quat()

    @classmethod
    def load(cls, path, *, scale: float = 1.0) -> ConvexPolyhedron:
        """The convex hull of the vertices of an OBJ (``v`` lines) or STL (ASCII or binary) file, times
        ``scale`` (for example 1e-3 for a file in mm). A non-convex mesh gives its hull.

        At most ``MAX_SHAPE_VERTICES`` vertices (an OBJ's ``v`` lines, an STL's distinct vertices); a larger file
        is refused (``ValueError`` naming the file and the count) after a scan of its bytes (an OBJ's ``v`` lines
        counted, an STL's triangle count read from its header or its ``vertex`` lines counted), before any number
        is parsed or a hull computed."""
        p = Path(path)
        suffix = p.suffix.lower()
        if suffix not in (".obj", ".stl"):
            raise ValueError(f"{p}: unknown mesh format {suffix!r} (expected .obj or .stl)")
        _check_mesh_size(p, suffix)
        data = p.read_bytes()
        pts = _read_obj(data) if suffix == ".obj" else _read_stl(data)
        if len(pts) == 0:
            raise ValueError(f"{p}: no vertices found")
        pts = np.unique(pts * scale, axis=0)
        if len(pts) > MAX_SHAPE_VERTICES:
            raise ValueError(f"{p}: {len(pts):,} distinct vertices; a particle shape may have at most "
                             f"{MAX_SHAPE_VERTICES:,}: {_SIMPLIFY}")
        return cls.from_vertices(pts)

    # ---- derived quantities -------------------------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    def mass(self, density: float) -> float:
        """Mass (kg) at ``density`` (kg/m^3)."""
        return density * self.volume

    def principal_inertia(self, density: float) -> np.ndarray:
        """Exact principal moments (3,), kg m^2, about the body axes at ``density`` (kg/m^3)."""
        return density * self.inertia

    def bounding_sphere_inertia_factor(self) -> np.ndarray:
        """Per-axis factor that turns the exact moments into the bounding sphere's ``(2/5) m R_b^2`` (BlazeDEM's
        convention for a shape file's identity tensor; 1.8 on every axis for a cube)."""
        return 0.4 * self.volume * self.bounding_radius**2 / self.inertia

    def modified_inertia(self, factor=1.0, *, density: float = 1.0) -> np.ndarray:
        """The paper's "modified inertia tensor": ``factor * principal_inertia(density)`` (kg m^2). ``factor`` a
        scalar or per-axis (3,); 1 is exact (see the module docstring for what BlazeDEM uses)."""
        f = np.broadcast_to(np.asarray(factor, dtype=np.float64), (3,))
        if np.any(f <= 0.0):
            raise ValueError("the inertia factor must be positive")
        return f * self.principal_inertia(density)

    def to_input_frame(self, points_body) -> np.ndarray:
        """Body-frame points (n, 3) expressed in the frame of the input points."""
        return np.asarray(points_body) @ self.rotation + self.centroid

    def face_areas(self) -> np.ndarray:
        """Area of each face (m^2)."""
        out = []
        for f, n in zip(self.faces, self.face_normals):
            poly = self.vertices[f]
            out.append(0.5 * float(np.dot(np.cross(poly, np.roll(poly, -1, axis=0)).sum(axis=0), n)))
        return np.array(out)


def _count(path: Path, keys: tuple[bytes, ...], *, lower: bool = False, chunk: int = 1 << 24) -> int:
    """How often the byte strings ``keys`` occur in the file (summed), read in chunks: memory stays flat and a
    100 MB file takes a fraction of a second. The file is read as if it began with a newline (so ``b"\\nv "``
    counts a first line ``v ...``); ``lower``: case-insensitive (keys in lower case). No key may overlap itself."""
    n = 0
    keep = max(len(k) for k in keys) - 1  # a match across two chunks has at most this many bytes in the first
    tail = b"\n"
    with open(path, "rb") as f:
        while True:
            block = f.read(chunk)
            if not block:
                return n
            buf = tail + (block.lower() if lower else block)
            # a match lying wholly in the tail was counted with the previous chunk
            n += sum(buf.count(k) - tail.count(k) for k in keys)
            tail = buf[-keep:]


def _check_mesh_size(p: Path, suffix: str) -> None:
    """Refuse a mesh file with more than ``MAX_SHAPE_VERTICES`` vertices from a scan of its bytes (no parsing)."""
    cap = MAX_SHAPE_VERTICES
    if suffix == ".obj":
        n = _count(p, (b"\nv ", b"\nv\t"))
        if n > cap:
            raise ValueError(f"{p}: {n:,} vertices ('v' lines); a particle shape may have at most {cap:,}: "
                             f"{_SIMPLIFY}")
        return
    size = os.path.getsize(p)
    binary = False
    if size >= 84:
        with open(p, "rb") as f:
            (n_tri,) = struct.unpack_from("<I", f.read(84), 80)
        binary = size == 84 + 50 * n_tri  # the test _read_stl makes
    if not binary:  # ASCII: three "vertex" lines per triangle
        n_tri = _count(p, (b"vertex",), lower=True) // 3
    if n_tri > _MAX_STL_TRIANGLES:
        raise ValueError(f"{p}: {n_tri:,} triangles (about {n_tri // 2:,} vertices); a particle shape may have at "
                         f"most {cap:,} vertices: {_SIMPLIFY}")


def _read_obj(data: bytes) -> np.ndarray:
    pts = []
    for line in data.decode("utf-8", errors="replace").splitlines():
        parts = line.split()
        if len(parts) >= 4 and parts[0] == "v":
            pts.append([float(parts[1]), float(parts[2]), float(parts[3])])
    return np.array(pts, dtype=np.float64).reshape(-1, 3)


def _read_stl(data: bytes) -> np.ndarray:
    # binary if the size matches the triangle count in the header (some binary files also begin with "solid")
    if len(data) >= 84:
        (n,) = struct.unpack_from("<I", data, 80)
        if len(data) == 84 + 50 * n:
            rec = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            tri = np.frombuffer(data, dtype=rec, count=n, offset=84)
            return tri["v"].reshape(-1, 3).astype(np.float64)
    pts = []
    for line in data.decode("utf-8", errors="replace").splitlines():
        parts = line.split()
        if len(parts) >= 4 and parts[0].lower() == "vertex":
            pts.append([float(parts[1]), float(parts[2]), float(parts[3])])
    return np.array(pts, dtype=np.float64).reshape(-1, 3)
