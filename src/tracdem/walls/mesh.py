"""Triangle-mesh walls: load an STL or OBJ file (or arrays), clean it up, and build its topology.

A mesh wall is a set of triangles with one side facing the particles. The file's normal convention decides
which side: the user writes the mesh with the triangles' normals (right-hand rule over the vertex order)
pointing to the particles' side, e.g. into a drum or a hopper. STL facet-normal records are ignored: the
vertex order is the normal.

Parsing is delegated to `trimesh <https://trimesh.org>`_ (imported only inside :func:`load_mesh`): it reads
binary and ASCII STL and OBJ (polygons are fan-triangulated) robustly and fast. Only the raw vertex and face
arrays are taken from it (``process=False``: trimesh merges, drops and reorders nothing); everything else is
done here, in float64, with counts of what was changed (:attr:`TriangleMesh.report`), so that the result is
the same for the same geometry whatever the file format:

* duplicate vertices are merged when their coordinates are exactly equal after the transform (no tolerance:
  an exact tessellation keeps its exact coordinates; binary STL stores float32, so its vertices are exact
  float32 values converted to float64);
* degenerate triangles (a repeated vertex, or zero area: ``|cross| <= 1e-14 * (longest edge)^2``) are
  dropped;
* edges shared by more than two triangles (non-manifold) are counted;
* the orientation is made consistent over each connected component (flood fill over manifold edges); the
  component's first triangle in file order keeps its orientation;
* unused vertices are dropped and the vertices renumbered in order of first use by the triangles.

A mesh that cannot be oriented (Moebius-like) or has non-manifold edges is made two-sided: particles are
then in contact with either side.

:func:`mesh_topology` numbers the triangles patch by patch (a patch is a connected set of coplanar
triangles) and classifies every edge as boundary, flat (inside a patch) or sharp (between patches, convex or
concave as seen from the particles), with the data the contact code needs to give each contact point to
exactly one triangle, edge or vertex. :func:`triangle_cells` builds the solid cell behind each triangle (for
tests and diagnostics).

Units: lengths are in metres (``scale`` converts a file in other units, e.g. ``scale=0.001`` for
millimetres), angles in degrees in :func:`load_mesh` and radians in :func:`mesh_topology`. All coordinates
are float64.
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = [
    "EDGE_BOUNDARY",
    "EDGE_FLAT",
    "EDGE_SHARP",
    "MeshError",
    "MeshTopology",
    "TriangleMesh",
    "load_mesh",
    "mesh_fingerprint",
    "mesh_from_arrays",
    "mesh_topology",
    "triangle_cells",
]

#: ``MeshTopology.edge_kind`` values
EDGE_BOUNDARY, EDGE_FLAT, EDGE_SHARP = 0, 1, 2

#: relative area below which a triangle is degenerate: ``|cross| <= DEGENERATE_REL * (longest edge)^2``
DEGENERATE_REL = 1e-14

_SUFFIXES = {".stl": "stl", ".obj": "obj"}
_REPORT_KEYS = (
    "degenerate",
    "duplicate_vertices",
    "non_manifold_edges",
    "flipped",
    "unused_vertices",
    "non_orientable",
    "two_sided_forced",
)


class MeshError(ValueError):
    """A mesh file or mesh arrays cannot be used. ``file`` names the file (or the arrays' name), ``fault``
    says what is wrong; the message is ``"{file}: {fault}"``."""

    def __init__(self, file, fault: str):
        self.file = str(file)
        self.fault = fault
        super().__init__(f"{self.file}: {fault}")

    def __reduce__(self):  # picklable (dask workers) although __init__ takes two arguments
        return (type(self), (self.file, self.fault))


@dataclass
class TriangleMesh:
    """A cleaned triangle mesh in world coordinates (metres).

    ``vertices`` (V, 3) float64; ``triangles`` (T, 3) int64 indices into ``vertices``, consistently oriented
    (unless ``two_sided``): the normal (right-hand rule over the vertex order) points to the particles'
    side. ``two_sided``: particles may touch either side. ``source``: the file path, or the name given to
    :func:`mesh_from_arrays` ("array"). ``report``: what the clean-up did (counts): ``degenerate`` triangles
    dropped, ``duplicate_vertices`` merged, ``non_manifold_edges`` (edges of more than two triangles),
    ``flipped`` triangles re-oriented, ``unused_vertices`` dropped, ``non_orientable`` components,
    ``two_sided_forced`` (1 when the mesh was made two-sided because of non-manifold edges or a
    non-orientable component)."""

    vertices: np.ndarray
    triangles: np.ndarray
    two_sided: bool = False
    source: str = "array"
    report: dict[str, int] = field(default_factory=dict)

    @property
    def n_triangles(self) -> int:
        """T, the number of triangles."""
        return int(len(self.triangles))

    @property
    def n_vertices(self) -> int:
        """V, the number of vertices."""
        return int(len(self.vertices))

    def summary(self) -> str:
        """One line for logs: the file name, the size, the non-zero clean-up counts."""
        name = os.path.basename(self.source) if self.source != "array" else self.source
        line = f"{name}: {self.n_triangles} triangles, {self.n_vertices} vertices"
        if self.two_sided:
            line += ", two-sided"
        done = [f"{k}={v}" for k, v in self.report.items() if v]
        return line + ("; " + ", ".join(done) if done else "; clean")


# ---------------------------------------------------------------------------------------------------------
# loading


def _rotation(rotate) -> np.ndarray:
    """R = Rz @ Ry @ Rx for x, y, z angles in degrees (extrinsic, applied x first). Multiples of 90 degrees
    give exact 0/+-1 entries, so a quarter turn keeps exact coordinates."""

    def cs(deg: float) -> tuple[float, float]:
        q = deg / 90.0
        if q == round(q):
            return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(round(q)) % 4]
        r = math.radians(deg)
        return math.cos(r), math.sin(r)

    (cx, sx), (cy, sy), (cz, sz) = (cs(float(a)) for a in rotate)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


def _check_transform(file, scale, translate, rotate) -> tuple[float, np.ndarray, np.ndarray]:
    try:
        s = float(scale)
        t = np.asarray(translate, dtype=np.float64).reshape(3)
        r = np.asarray(rotate, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise MeshError(file, "scale must be a number, translate and rotate three numbers each") from None
    if not (math.isfinite(s) and s > 0.0):
        raise MeshError(file, f"scale must be a positive finite number, not {scale!r}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(r))):
        raise MeshError(file, "translate and rotate must be finite")
    return s, t, r


def _read_stl(path: Path, data: bytes):
    """Raw (vertices, faces) of an STL file through trimesh, after checking that it is one."""
    import trimesh

    n_header = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
    binary = len(data) >= 84 and len(data) == 84 + 50 * n_header
    if not binary:
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            raise MeshError(path, "not an STL file: binary data whose length does not match a binary STL "
                                  f"(84 + 50 x triangles bytes; {len(data)} bytes)") from None
        if not text.lstrip().lower().startswith("solid"):
            raise MeshError(path, "not an STL file: neither binary (84 + 50 x triangles bytes) nor ASCII "
                                  "(starting with 'solid')")
    try:
        tm = trimesh.load(str(path), file_type="stl", process=False, force="mesh")
    except Exception as exc:  # never let trimesh's traceback reach the user
        raise MeshError(path, f"not an STL file: {type(exc).__name__}: {exc}") from None
    v = np.asarray(getattr(tm, "vertices", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3)
    f = np.asarray(getattr(tm, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    if len(f) == 0 and not binary and "vertex" in text.lower():
        raise MeshError(path, "not an STL file: ASCII STL whose facets could not be read (a 'solid' ... "
                              "'endsolid' block with 'facet' / 'outer loop' / 3 'vertex' lines each?)")
    return v, f


_OBJ_SKIP = ("usemtl", "mtllib", "g", "o", "s")


def _read_obj(path: Path, data: bytes):
    """Raw (vertices, faces) of an OBJ file through trimesh, after checking that it is one. Materials,
    groups, objects and smoothing groups are ignored (dropped before trimesh sees the file, which would
    otherwise regroup the faces by material and lose their file order)."""
    import io

    import trimesh

    if b"\x00" in data:
        raise MeshError(path, "not an OBJ file: binary data")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    lines = text.splitlines()
    words = [ln.split(None, 1)[0] if ln.strip() else "" for ln in lines]
    if not any(w in ("v", "f") for w in words):
        raise MeshError(path, "not an OBJ file: no vertex ('v') or face ('f') records")
    kept = "\n".join(ln for ln, w in zip(lines, words) if w not in _OBJ_SKIP) + "\n"
    try:
        tm = trimesh.load(io.BytesIO(kept.encode("utf-8")), file_type="obj", process=False, force="mesh",
                          maintain_order=True, skip_materials=True)
    except IndexError as exc:
        raise MeshError(path, f"not an OBJ file: a face refers to a vertex that does not exist ({exc})") from None
    except Exception as exc:  # never let trimesh's traceback reach the user
        raise MeshError(path, f"not an OBJ file: {type(exc).__name__}: {exc}") from None
    v = np.asarray(getattr(tm, "vertices", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3)
    f = np.asarray(getattr(tm, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    return v, f


def load_mesh(path, *, scale: float = 1.0, translate=(0.0, 0.0, 0.0), rotate=(0.0, 0.0, 0.0),
              two_sided: bool = False) -> TriangleMesh:
    """Load a binary or ASCII STL or an OBJ file (by suffix, case-insensitive) as a cleaned
    :class:`TriangleMesh` in world coordinates.

    The file's coordinates x are transformed as ``x_world = scale * R @ x + translate`` with
    ``R = Rz @ Ry @ Rx`` for ``rotate = (x, y, z)`` angles in degrees (rotation about x first, then y, then z,
    about the fixed axes). ``scale`` converts the file's length unit to metres (0.001 for millimetres);
    ``translate`` is in metres. The normals of the file (vertex order, right-hand rule) must point to the
    particles' side, unless ``two_sided``.

    Raises :class:`MeshError` (naming the file and the fault) for: a missing file, an unsupported suffix, a
    file that is not STL/OBJ, a file without triangles, NaN/inf coordinates, only zero-area triangles.
    """
    p = Path(path)
    if not p.is_file():
        raise MeshError(p, "no such file" if not p.exists() else "not a file")
    file_type = _SUFFIXES.get(p.suffix.lower())
    if file_type is None:
        raise MeshError(p, f"unsupported suffix {p.suffix or '(none)'!r}: use .stl (binary or ASCII) or .obj")
    s, t, r = _check_transform(p, scale, translate, rotate)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise MeshError(p, f"cannot read: {exc.strerror or exc}") from None
    if not data.strip():
        raise MeshError(p, "empty file: no triangles")
    verts, faces = (_read_stl if file_type == "stl" else _read_obj)(p, data)
    if len(faces) == 0:
        raise MeshError(p, f"no triangles in the {file_type.upper()} file (empty)")
    return _build(str(p), verts, faces, s, t, r, two_sided)


def mesh_from_arrays(vertices, triangles, *, two_sided: bool = False, name: str = "array") -> TriangleMesh:
    """A cleaned :class:`TriangleMesh` from ``vertices`` (V, 3) in metres and ``triangles`` (T, 3) vertex
    indices (0-based), with the same clean-up and errors as :func:`load_mesh` (:class:`MeshError` named
    ``name``), and also for wrong shapes and out-of-range indices. The arrays are not modified."""
    try:
        v = np.array(vertices, dtype=np.float64)
    except (TypeError, ValueError):
        raise MeshError(name, "vertices are not numbers") from None
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(name, f"vertices must have shape (V, 3), not {v.shape}")
    tri_in = np.asarray(triangles)
    if tri_in.size == 0:
        raise MeshError(name, "no triangles (empty)")
    if tri_in.ndim != 2 or tri_in.shape[1] != 3:
        raise MeshError(name, f"triangles must have shape (T, 3), not {tri_in.shape}")
    if tri_in.dtype.kind in "iu":
        f = tri_in.astype(np.int64)
    elif tri_in.dtype.kind == "f" and np.all(np.isfinite(tri_in)) and np.all(tri_in == np.round(tri_in)):
        f = tri_in.astype(np.int64)
    else:
        raise MeshError(name, f"triangles must be integer vertex indices, not {tri_in.dtype}")
    bad = (f < 0) | (f >= len(v))
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        raise MeshError(name, f"{len(rows)} triangles have vertex indices out of range 0..{len(v) - 1} "
                              f"(first: triangle {rows[0]} = {f[rows[0]].tolist()})")
    return _build(name, v, f, 1.0, np.zeros(3), np.zeros(3), two_sided)


# ---------------------------------------------------------------------------------------------------------
# clean-up


def _half_edges(tri: np.ndarray, n_vertices: int):
    """Half-edge h = 3 t + k runs from tri[t, k] to tri[t, (k+1) % 3]. Returns (a, b, partner, count):
    ``partner[h]`` is the other half-edge of the same undirected edge when exactly two triangles share it
    (a manifold edge), else -1; ``count[h]`` is how many half-edges the undirected edge has."""
    a = tri.reshape(-1).astype(np.int64)
    b = tri[:, [1, 2, 0]].reshape(-1).astype(np.int64)
    key = np.minimum(a, b) * np.int64(n_vertices) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    first = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    counts = np.diff(np.r_[first, len(ks)])
    count = np.empty(len(a), dtype=np.int64)
    count[order] = np.repeat(counts, counts)
    partner = np.full(len(a), -1, dtype=np.int64)
    two = first[counts == 2]
    h1, h2 = order[two], order[two + 1]
    partner[h1], partner[h2] = h2, h1
    return a, b, partner, count


def _orient(tri: np.ndarray, partner: np.ndarray, a: np.ndarray):
    """Flip flags making each connected component (over manifold edges) consistently oriented, its first
    triangle unflipped. Returns (flip (T,) bool, number of non-orientable components)."""
    n = len(tri)
    part = partner.tolist()
    same = np.zeros(len(partner), dtype=bool)
    m = partner >= 0
    same[m] = a[m] == a[partner[m]]  # both triangles run the edge the same way: one of them must flip
    same_l = same.tolist()
    state = [-1] * n
    bad = 0
    for root in range(n):
        if state[root] >= 0:
            continue
        state[root] = 0
        stack = [root]
        ok = True
        while stack:
            t = stack.pop()
            st = state[t]
            for h in (3 * t, 3 * t + 1, 3 * t + 2):
                p = part[h]
                if p < 0:
                    continue
                u = p // 3
                want = st ^ same_l[h]
                if state[u] < 0:
                    state[u] = want
                    stack.append(u)
                elif state[u] != want:
                    ok = False
        bad += not ok
    return np.array(state, dtype=bool), bad


def _build(source: str, verts: np.ndarray, faces: np.ndarray, scale: float, translate: np.ndarray,
           rotate: np.ndarray, two_sided: bool) -> TriangleMesh:
    """Validate, transform and clean raw arrays (see the module docstring)."""
    verts = np.asarray(verts, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    nonfinite = ~np.all(np.isfinite(verts), axis=1)
    if nonfinite.any():
        raise MeshError(source, f"{int(nonfinite.sum())} of {len(verts)} vertices have NaN/inf coordinates")
    if np.any(rotate != 0.0):
        verts = verts @ _rotation(rotate).T
    if scale != 1.0:
        verts = verts * scale
    if np.any(translate != 0.0):
        verts = verts + translate
    verts = verts + 0.0  # -0.0 -> 0.0, so that equal coordinates are equal bytes
    if not np.all(np.isfinite(verts)):
        raise MeshError(source, "the transform (scale/translate) overflows to inf")

    # merge exactly equal vertices
    uniq, inverse = np.unique(verts, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    tri = inverse[faces]
    n_dup = len(verts) - len(uniq)

    # degenerate triangles: a repeated vertex or zero area
    p0, p1, p2 = uniq[tri[:, 0]], uniq[tri[:, 1]], uniq[tri[:, 2]]
    cross = np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)
    e2 = np.max(np.stack([((p1 - p0) ** 2).sum(1), ((p2 - p1) ** 2).sum(1), ((p0 - p2) ** 2).sum(1)]), axis=0)
    repeated = (tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2]) | (tri[:, 2] == tri[:, 0])
    degenerate = repeated | (cross <= DEGENERATE_REL * e2)
    if degenerate.all():
        raise MeshError(source, f"all {len(tri)} triangles have zero area (degenerate)")
    tri = tri[~degenerate]

    # drop unused vertices; renumber in order of first use
    flat = tri.reshape(-1)
    used, first = np.unique(flat, return_index=True)
    used = used[np.argsort(first, kind="stable")]
    new_id = np.full(len(uniq), -1, dtype=np.int64)
    new_id[used] = np.arange(len(used), dtype=np.int64)
    tri = new_id[tri]
    vertices = np.ascontiguousarray(uniq[used])

    a, _, partner, count = _half_edges(tri, len(vertices))
    big = count > 2  # half-edges of non-manifold edges; count them per undirected edge
    n_nonmanifold = int(len(np.unique(np.sort(np.c_[a[big], tri[:, [1, 2, 0]].reshape(-1)[big]], axis=1),
                                      axis=0)))

    n_flipped = 0
    n_bad = 0
    forced = False
    if not two_sided:
        flip, n_bad = _orient(tri, partner, a)
        if flip.any():
            tri[flip] = tri[flip][:, [0, 2, 1]]
        n_flipped = int(flip.sum())
        if n_bad or n_nonmanifold:
            two_sided = forced = True
    report = {
        "degenerate": int(degenerate.sum()),
        "duplicate_vertices": int(n_dup),
        "non_manifold_edges": n_nonmanifold,
        "flipped": n_flipped,
        "unused_vertices": int(len(uniq) - len(used)),
        "non_orientable": int(n_bad),
        "two_sided_forced": int(forced),
    }
    assert tuple(report) == _REPORT_KEYS
    return TriangleMesh(vertices=vertices, triangles=np.ascontiguousarray(tri, dtype=np.int64),
                        two_sided=bool(two_sided), source=source, report=report)


def mesh_fingerprint(mesh: TriangleMesh) -> str:
    """sha256 (hex) of the mesh's vertices (float64) and triangles (int64) bytes, little-endian, with their
    counts: the same geometry and numbering give the same digest (for checkpoint digests). ``two_sided``
    and ``source`` are not part of it."""
    v = np.ascontiguousarray(mesh.vertices, dtype="<f8")
    t = np.ascontiguousarray(mesh.triangles, dtype="<i8")
    h = hashlib.sha256()
    h.update(f"tracdem-mesh-v1 {len(v)} {len(t)}\n".encode())
    h.update(v.tobytes())
    h.update(t.tobytes())
    return h.hexdigest()


# ---------------------------------------------------------------------------------------------------------
# topology


@dataclass
class MeshTopology:
    """Triangles numbered patch by patch, with per-edge and per-vertex data for contact detection.

    Triangles are reordered so that each patch (a connected set of coplanar triangles) is a contiguous run;
    ``order[i]`` is the index in ``mesh.triangles`` of reordered triangle ``i``. Edge ``k`` of triangle ``t``
    runs from ``tri[t, k]`` to ``tri[t, (k+1) % 3]``. Lengths in metres.

    vertices (V, 3) float64; tri (T, 3) int32; order (T,) int64; normal (T, 3) float64 unit normals
    (right-hand rule over ``tri``; they point to the particles' side); area (T,) float64 (m^2);
    patch (T,) int32, numbered 0..P-1 in order of first appearance; n_patches P; patch_start (P+1,) int32
    (CSR: patch p is triangles patch_start[p]:patch_start[p+1]);
    edge_nbr (T, 3) int32: the triangle across the edge (-1 at boundary and non-manifold edges);
    edge_nbr_edge (T, 3) int8: that triangle's local edge index for the same edge (-1 where none);
    edge_kind (T, 3) int8: 0 boundary (or non-manifold), 1 flat (neighbour in the same patch), 2 sharp;
    edge_convex (T, 3) bool: sharp edges convex as seen from the particles' side (the neighbour's opposite
    vertex lies behind this triangle's plane; decided by the edge's owner and copied to the other triangle);
    always True at sharp edges of two-sided meshes; False at flat and boundary edges;
    edge_anchor (T, 3, 3): the edge's endpoint with the lower vertex index (the same point in both triangles);
    edge_m (T, 3, 3): unit in-plane perpendicular of the edge pointing into the triangle; at flat edges the
    non-owner holds exactly ``-edge_m`` of the owner;
    edge_mn (T, 3, 3): the neighbour's edge_m for the same edge (zeros at boundaries);
    edge_own (T, 3) bool: each manifold edge is owned by one of its triangles (lower patch id, then lower
    triangle index); boundary and non-manifold edges by their triangle;
    vert_own_patch (V,) int32: lowest patch id among the triangles using the vertex (-1: unused);
    vert_nbr_start (V+1,) int32, vert_nbr (E2,) int32: CSR of the other endpoints of each vertex's edges,
    ascending (each undirected edge listed once at each end);
    two_sided: copied from the mesh; angle_tol: the coplanarity tolerance used (radians).
    """

    vertices: np.ndarray
    tri: np.ndarray
    order: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    patch: np.ndarray
    n_patches: int
    patch_start: np.ndarray
    edge_nbr: np.ndarray
    edge_nbr_edge: np.ndarray
    edge_kind: np.ndarray
    edge_convex: np.ndarray
    edge_anchor: np.ndarray
    edge_m: np.ndarray
    edge_mn: np.ndarray
    edge_own: np.ndarray
    vert_own_patch: np.ndarray
    vert_nbr_start: np.ndarray
    vert_nbr: np.ndarray
    two_sided: bool
    angle_tol: float

    @property
    def n_triangles(self) -> int:
        """T, the number of triangles."""
        return int(len(self.tri))


def _normals(vertices: np.ndarray, tri: np.ndarray):
    p0, p1, p2 = vertices[tri[:, 0]], vertices[tri[:, 1]], vertices[tri[:, 2]]
    c = np.cross(p1 - p0, p2 - p0)
    norm = np.linalg.norm(c, axis=1)
    if np.any(norm == 0.0):
        raise ValueError("mesh_topology needs a cleaned mesh (zero-area triangle found); use load_mesh or "
                         "mesh_from_arrays")
    return c / norm[:, None], 0.5 * norm


def _patches(normal: np.ndarray, partner: np.ndarray, angle_tol: float, two_sided: bool,
             curvature: float = 0.0):
    """Region growing in triangle order: each patch starts at its lowest-index triangle (the owner) and
    takes neighbours (over manifold edges) whose normal is within angle_tol of the owner's, or within
    ``curvature`` of the neighbour's that reached them (a curved surface of gentle bends: one patch). Returns
    the patch id per triangle (in the input numbering) and the reordering (patch by patch, ascending inside)."""
    n = len(normal)
    nl = normal.tolist()
    part = partner.tolist()
    patch = [-1] * n
    order: list[int] = []
    pid = 0
    atan2, sqrt = math.atan2, math.sqrt
    for seed in range(n):
        if patch[seed] >= 0:
            continue
        ox, oy, oz = nl[seed]
        patch[seed] = pid
        members = [seed]
        stack = [seed]
        while stack:
            t = stack.pop()
            for h in (3 * t, 3 * t + 1, 3 * t + 2):
                p = part[h]
                if p < 0:
                    continue
                u = p // 3
                if patch[u] >= 0:
                    continue
                x, y, z = nl[u]
                d = ox * x + oy * y + oz * z
                cx, cy, cz = oy * z - oz * y, oz * x - ox * z, ox * y - oy * x
                if two_sided:
                    d = abs(d)
                join = atan2(sqrt(cx * cx + cy * cy + cz * cz), d) < angle_tol
                if not join and curvature > 0.0:
                    tx, ty, tz = nl[t]
                    d = tx * x + ty * y + tz * z
                    cx, cy, cz = ty * z - tz * y, tz * x - tx * z, tx * y - ty * x
                    if two_sided:
                        d = abs(d)
                    join = atan2(sqrt(cx * cx + cy * cy + cz * cz), d) < curvature
                if join:
                    patch[u] = pid
                    stack.append(u)
                    members.append(u)
        members.sort()
        order.extend(members)
        pid += 1
    return np.array(patch, dtype=np.int64), np.array(order, dtype=np.int64)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0.0, n, 1.0)


def mesh_topology(mesh: TriangleMesh, angle_tol: float = 1e-9, curvature: float = 0.0) -> MeshTopology:
    """The :class:`MeshTopology` of a cleaned mesh. ``angle_tol`` (radians): two triangles are coplanar
    (same patch) when the angle between their normals is below it, compared with the patch's first
    triangle. ``curvature`` (radians, LIGGGHTS' keyword of that name): neighbours whose normals differ by
    less also join the patch, so that a finely tessellated curved surface (a drum, a cone) is one surface
    with one contact per particle rather than a crease at every edge. For two-sided meshes the normals are
    compared up to sign.

    Binary STL coordinates are float32: flat faces that are not axis-aligned are then coplanar only to
    about 1e-7 rad, and a larger ``angle_tol`` (1e-6) is needed to merge them into patches.
    """
    if not (angle_tol >= 0.0):
        raise ValueError(f"angle_tol must be >= 0, not {angle_tol!r}")
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    tri0 = np.asarray(mesh.triangles, dtype=np.int64)
    V, two_sided = len(vertices), bool(mesh.two_sided)
    n0, _ = _normals(vertices, tri0)
    _, _, partner0, _ = _half_edges(tri0, V)
    patch0, order = _patches(n0, partner0, float(angle_tol), two_sided, float(curvature))

    tri = tri0[order]
    T = len(tri)
    normal, area = _normals(vertices, tri)
    patch = patch0[order]  # already numbered in order of first appearance (seeds are visited in order)
    n_patches = int(patch.max()) + 1
    patch_start = np.searchsorted(patch, np.arange(n_patches + 1)).astype(np.int32)

    a, b, partner, count = _half_edges(tri, V)
    H = 3 * T
    h = np.arange(H)
    t_of = h // 3
    man = partner >= 0
    u_of = np.where(man, partner // 3, -1)
    pu = np.where(man, patch[np.maximum(u_of, 0)], -1)
    pt = patch[t_of]
    kind = np.where(~man, EDGE_BOUNDARY, np.where(pt == pu, EDGE_FLAT, EDGE_SHARP))
    own = ~man | (pt < pu) | ((pt == pu) & (t_of < u_of))

    pa, pb = vertices[a], vertices[b]
    nt = normal[t_of]
    m_self = _unit(np.cross(nt, pb - pa))
    m = m_self.copy()
    # coplanar neighbours hold exact negations (their edge tests then decide bitwise alike); neighbours of a
    # curved patch keep their own in-plane perpendiculars
    nu_ = normal[np.maximum(u_of, 0)]
    coplanar = man & (np.arctan2(np.linalg.norm(np.cross(nt, nu_), axis=1),
                                 np.abs(np.einsum("ij,ij->i", nt, nu_)) if two_sided else
                                 np.einsum("ij,ij->i", nt, nu_)) < max(float(angle_tol), 1e-12))
    flat_other = man & (kind == EDGE_FLAT) & ~own & coplanar
    m[flat_other] = -m_self[partner[flat_other]]
    mn = np.zeros_like(m)
    mn[man] = m[partner[man]]

    anchor = vertices[np.minimum(a, b)]
    convex = np.zeros(H, dtype=bool)
    sharp = kind == EDGE_SHARP
    if two_sided:
        convex[sharp] = True
    else:
        so = np.flatnonzero(sharp & own)
        ps = partner[so]
        opp = tri[ps // 3, (ps % 3 + 2) % 3]
        convex[so] = np.einsum("ij,ij->i", nt[so], vertices[opp] - anchor[so]) < 0.0
        sn = np.flatnonzero(sharp & ~own)
        convex[sn] = convex[partner[sn]]

    # per-vertex data
    vert_own = np.full(V, np.iinfo(np.int32).max, dtype=np.int64)
    np.minimum.at(vert_own, tri.reshape(-1), np.repeat(patch, 3))
    vert_own[vert_own == np.iinfo(np.int32).max] = -1
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    und = np.unique(lo * np.int64(max(V, 1)) + hi)
    ea, eb = und // max(V, 1), und % max(V, 1)
    src = np.r_[ea, eb]
    dst = np.r_[eb, ea]
    srt = np.lexsort((dst, src))
    vert_nbr = dst[srt].astype(np.int32)
    vert_nbr_start = np.r_[0, np.cumsum(np.bincount(src, minlength=V))].astype(np.int32)

    nbr = np.where(man, u_of, -1)
    nbr_edge = np.where(man, partner % 3, -1)
    return MeshTopology(
        vertices=vertices,
        tri=tri.astype(np.int32),
        order=order.astype(np.int64),
        normal=normal,
        area=area,
        patch=patch.astype(np.int32),
        n_patches=n_patches,
        patch_start=patch_start,
        edge_nbr=nbr.reshape(T, 3).astype(np.int32),
        edge_nbr_edge=nbr_edge.reshape(T, 3).astype(np.int8),
        edge_kind=kind.reshape(T, 3).astype(np.int8),
        edge_convex=convex.reshape(T, 3),
        edge_anchor=anchor.reshape(T, 3, 3),
        edge_m=m.reshape(T, 3, 3),
        edge_mn=mn.reshape(T, 3, 3),
        edge_own=own.reshape(T, 3),
        vert_own_patch=vert_own.astype(np.int32),
        vert_nbr_start=vert_nbr_start,
        vert_nbr=vert_nbr,
        two_sided=two_sided,
        angle_tol=float(angle_tol),
    )


def _cell_planes(top: MeshTopology, depth: float):
    """The five half-spaces ``w . x + c <= 0`` of each triangle's cell (T, 5, 4): front plane, back plane,
    three side planes (edge k). Side planes of an edge are computed once, by its owner, and negated for the
    other triangle when the two triangles run the edge in opposite directions, so that neighbouring cells
    share the plane exactly."""
    T = top.n_triangles
    V = top.vertices
    tri = top.tri.astype(np.int64)
    n = top.normal
    a = tri.reshape(-1)
    b = tri[:, [1, 2, 0]].reshape(-1)
    t_of = np.arange(3 * T) // 3
    nbr = top.edge_nbr.reshape(-1).astype(np.int64)
    nk = top.edge_nbr_edge.reshape(-1).astype(np.int64)
    partner = np.where(nbr >= 0, 3 * nbr + nk, -1)
    man = partner >= 0
    m = top.edge_m.reshape(-1, 3)
    anchor = top.edge_anchor.reshape(-1, 3)
    kind = top.edge_kind.reshape(-1)
    # the bisector plane at convex sharp edges, and at every edge inside a curved patch (convex or concave: the
    # cells of a gently bent surface then neither overlap nor leave gaps); at coplanar edges it is the
    # perpendicular plane
    bent = (kind == EDGE_FLAT) & man & (np.einsum("ij,ij->i", n[t_of], n[np.maximum(nbr, 0)]) < 1.0 - 1e-15)
    convex = (top.edge_convex.reshape(-1) & (kind == EDGE_SHARP)) | bent
    # consistent: the neighbour runs the edge the other way (always so in one-sided meshes)
    consistent = np.zeros(3 * T, dtype=bool)
    consistent[man] = a[man] == b[partner[man]]

    w = m.copy()  # perpendicular side planes: normal m, into the triangle
    ci = np.flatnonzero(convex)
    if len(ci):
        nu = n[nbr[ci]] * np.where(consistent[ci], 1.0, -1.0)[:, None]
        s = n[t_of[ci]] + nu
        sn = np.linalg.norm(s, axis=1)
        good = sn > 1e-12  # a knife edge (folded back) keeps the perpendicular plane
        d = -s / np.where(good, sn, 1.0)[:, None]
        e = V[b[ci]] - V[a[ci]]
        wc = _unit(np.cross(e, d))
        wc *= np.where(np.einsum("ij,ij->i", wc, m[ci]) < 0.0, -1.0, 1.0)[:, None]
        w[ci[good]] = wc[good]
        # share the owner's plane exactly
        other = ci[good & ~top.edge_own.reshape(-1)[ci] & consistent[ci]]
        w[other] = -w[partner[other]]
    planes = np.zeros((T, 5, 4))
    p0 = V[tri[:, 0]]
    nd = np.einsum("ij,ij->i", n, p0)
    planes[:, 0, :3] = n
    planes[:, 0, 3] = -nd
    planes[:, 1, :3] = -n
    planes[:, 1, 3] = nd - depth
    w3 = w.reshape(T, 3, 3)
    planes[:, 2:, :3] = -w3
    planes[:, 2:, 3] = np.einsum("tkj,tkj->tk", w3, anchor.reshape(T, 3, 3))
    return planes, w3


def triangle_cells(topology: MeshTopology, depth: float) -> list[np.ndarray]:
    """The solid cell behind each reordered triangle: the vertices (k, 3) of a convex polyhedron (metres).

    The cell lies between the triangle's plane and the parallel plane ``depth`` (m) behind it (along
    -normal), bounded at each edge by a side plane through the edge: at boundary, flat and concave edges the
    plane containing the edge and the normal; at convex sharp edges the plane containing the edge and the
    bisector ``-(n_t + n_nbr) / |n_t + n_nbr|``, so that the cells of two triangles meeting at a convex edge
    share that plane and do not overlap. The cells of a flat region tile the slab under it; those of a
    closed convex body tile the shell of thickness ``depth`` under its surface (the whole body once ``depth``
    reaches its inradius-like limit).

    Usually the cell is a triangular frustum: its vertices are the triangle's three vertices (exactly) and
    the three points where the back plane meets the side planes of the triangle's two edges at each vertex,
    in that order (k = 6). Where the side planes meet before the back plane (a deep cell under a sharp
    convex edge), the cell is computed by half-space intersection (scipy.spatial.HalfspaceIntersection, from
    an interior point behind the triangle's incentre) and its vertices are returned sorted."""
    depth = float(depth)
    if not (depth > 0.0 and math.isfinite(depth)):
        raise ValueError(f"depth must be a positive finite length, not {depth!r}")
    planes, w = _cell_planes(topology, depth)
    V = topology.vertices
    tri = topology.tri.astype(np.int64)
    T = len(tri)
    n = topology.normal
    top = V[tri]  # (T, 3, 3)
    # bottom corner k: back plane and the side planes of edges k-1 and k (both through vertex k)
    lhs = np.empty((T, 3, 3, 3))
    rhs = np.empty((T, 3, 3))
    for k in range(3):
        lhs[:, k, 0] = planes[:, 2 + (k - 1) % 3, :3]
        lhs[:, k, 1] = planes[:, 2 + k, :3]
        lhs[:, k, 2] = planes[:, 1, :3]
        rhs[:, k, 0] = -planes[:, 2 + (k - 1) % 3, 3]
        rhs[:, k, 1] = -planes[:, 2 + k, 3]
        rhs[:, k, 2] = -planes[:, 1, 3]
    bottom = np.linalg.solve(lhs, rhs[..., None])[..., 0]
    # each side plane contains its edge, so its trace on the back plane is parallel to the edge: the bottom
    # triangle is the top one scaled by a ratio that is linear in the depth; positive: a frustum (a negative
    # ratio, the side planes having crossed, keeps the orientation in the plane, so test the ratio itself)
    e01 = top[:, 1] - top[:, 0]
    ratio = np.einsum("ij,ij->i", bottom[:, 1] - bottom[:, 0], e01) / np.einsum("ij,ij->i", e01, e01)
    frustum = ratio > 1e-6
    cells: list[np.ndarray] = [np.concatenate([top[t], bottom[t]]) for t in range(T)]
    rest = np.flatnonzero(~frustum)
    if len(rest):
        from scipy.spatial import HalfspaceIntersection

        p0, p1, p2 = top[:, 0], top[:, 1], top[:, 2]
        la = np.linalg.norm(p1 - p2, axis=1)
        lb = np.linalg.norm(p2 - p0, axis=1)
        lc = np.linalg.norm(p0 - p1, axis=1)
        incentre = (la[:, None] * p0 + lb[:, None] * p1 + lc[:, None] * p2) / (la + lb + lc)[:, None]
        # the interior point I - s n stays inside side plane k while s < w_k.(I - anchor) / (w_k . n)
        dist = np.einsum("tkj,tkj->tk", w, incentre[:, None, :] - topology.edge_anchor)
        tilt = np.einsum("tkj,tj->tk", w, n)
        limit = np.where(tilt > 0.0, dist / np.where(tilt > 0.0, tilt, 1.0), np.inf)
        s = 0.5 * np.minimum(depth, limit.min(axis=1))
        inner = incentre - s[:, None] * n
        for t in rest:
            hs = HalfspaceIntersection(planes[t], inner[t])
            cells[t] = np.unique(hs.intersections, axis=0)
    return cells
