"""Mesh walls (tracdem.walls.mesh): loading STL/OBJ through trimesh, the clean-up and its report, the errors
for bad files and arrays, the topology (patches, edge kinds, ownership, the bitwise rule of flat edges), the
cells behind the triangles, and the example meshes of scenarios/meshes/make_meshes.py. Pure numpy, scipy and
trimesh: no Warp kernels."""

from __future__ import annotations

import importlib.util
import pickle
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull, Delaunay
from scipy.spatial.transform import Rotation

from tracdem.walls.mesh import (
    EDGE_BOUNDARY,
    EDGE_FLAT,
    EDGE_SHARP,
    MeshError,
    load_mesh,
    mesh_fingerprint,
    mesh_from_arrays,
    mesh_topology,
    triangle_cells,
)

ROOT = Path(__file__).resolve().parents[2]
MESHES = ROOT / "scenarios" / "meshes"


# ---------------------------------------------------------------------------------------------------------
# helpers


def _cube(lo=0.0, hi=1.0):
    """8 corners and 12 triangles of an axis-aligned cube, normals outward (corner = x + 2y + 4z)."""
    v = np.array([[x, y, z] for z in (lo, hi) for y in (lo, hi) for x in (lo, hi)], dtype=np.float64)
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    f = []
    for a, b, c, d in quads:
        f += [(a, b, c), (a, c, d)]
    f = np.array(f, dtype=np.int64)
    centre = np.full(3, 0.5 * (lo + hi))
    p = v[f]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.all(np.einsum("ij,ij->i", n, p.mean(axis=1) - centre) > 0)  # outward, by construction
    return v, f


def _random_square(n=60, seed=7):
    """A unit square at z = 0 randomly tessellated (Delaunay of random points plus the corners)."""
    rng = np.random.default_rng(seed)
    xy = np.vstack([[[0, 0], [1, 0], [1, 1], [0, 1]], rng.random((n, 2))])
    d = Delaunay(xy)
    return np.c_[xy, np.zeros(len(xy))], d.simplices.astype(np.int64)


def _normals(v, f):
    p = v[f]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return n / np.linalg.norm(n, axis=1)[:, None]


def _directed_edges_unique(tri):
    """Consistent orientation of a manifold mesh: no directed edge appears twice."""
    e = np.c_[tri.reshape(-1), tri[:, [1, 2, 0]].reshape(-1)]
    return len(np.unique(e, axis=0)) == len(e)


def _write(tm_mesh, path, file_type, **kw):
    data = tm_mesh.export(file_type=file_type, **kw)
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path


def _fault(excinfo, path) -> str:
    err = excinfo.value
    assert err.file == str(path)
    assert str(err).startswith(f"{path}: ")
    assert err.__cause__ is None  # no trimesh traceback chained to the user's error
    return err.fault


# ---------------------------------------------------------------------------------------------------------
# loading


def _exact_mesh():
    """A closed octahedron-like solid with coordinates exact in float32 and in short decimals."""
    v = np.array([[0.0, 0.0, 0.5], [0.25, 0.0, 0.0], [0.0, 0.375, 0.0], [-0.125, 0.0, 0.0], [0.0, -0.25, 0.0],
                  [0.0, 0.0, -0.75]])
    f = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1], [5, 2, 1], [5, 3, 2], [5, 4, 3], [5, 1, 4]])
    return v, f


def test_binary_ascii_stl_and_obj_load_the_same(tmp_path):
    v, f = _exact_mesh()
    tm = trimesh.Trimesh(vertices=v, faces=f, process=False)
    paths = [_write(tm, tmp_path / "m-bin.stl", "stl"), _write(tm, tmp_path / "m-ascii.STL", "stl_ascii"),
             _write(tm, tmp_path / "m.obj", "obj", include_normals=False)]
    assert paths[1].read_bytes().startswith(b"solid") and not paths[0].read_bytes().startswith(b"solid")
    meshes = [load_mesh(p) for p in paths]
    ref = mesh_from_arrays(v, f)
    for m in meshes:
        assert m.vertices.dtype == np.float64 and m.triangles.dtype == np.int64
        assert np.array_equal(m.vertices, ref.vertices) and np.array_equal(m.triangles, ref.triangles)
        assert m.report["flipped"] == 0 and not m.two_sided
        assert mesh_fingerprint(m) == mesh_fingerprint(ref)
    assert meshes[0].report["duplicate_vertices"] == 24 - 6  # STL is a triangle soup
    assert meshes[2].report["duplicate_vertices"] == 0
    assert np.array_equal(ref.vertices, v)  # numbered in order of first use: here the file's order
    assert meshes[0].source == str(paths[0])


def test_transform_scale_rotate_translate(tmp_path):
    v, f = _exact_mesh()
    path = _write(trimesh.Trimesh(vertices=v, faces=f, process=False), tmp_path / "m.stl", "stl")
    # a quarter turn about x: (x, y, z) -> (x, -z, y), exactly
    m = load_mesh(path, scale=2.0, rotate=(90, 0, 0), translate=(1.0, 2.0, 3.0))
    expect = 2.0 * np.c_[v[:, 0], -v[:, 2], v[:, 1]] + [1.0, 2.0, 3.0]
    assert np.array_equal(m.vertices, expect)
    # a general rotation: R = Rz @ Ry @ Rx (x first, fixed axes), then scale, then translate
    angles = (30.0, -45.0, 60.0)
    m = load_mesh(path, scale=0.001, rotate=angles, translate=(0.5, 0.0, -1.0))
    r = Rotation.from_euler("xyz", angles, degrees=True).as_matrix()
    rx, ry, rz = (Rotation.from_euler(ax, a, degrees=True).as_matrix() for ax, a in zip("xyz", angles))
    assert np.allclose(r, rz @ ry @ rx, atol=1e-15)
    assert np.allclose(m.vertices[1], 0.001 * r @ v[1] + [0.5, 0.0, -1.0], rtol=0, atol=1e-15)
    assert np.allclose(m.vertices, 0.001 * v @ r.T + [0.5, 0.0, -1.0], rtol=0, atol=1e-15)
    # a rotation keeps the orientation: the normals rotate with the mesh
    assert np.allclose(_normals(m.vertices, m.triangles), _normals(v, f) @ r.T, atol=1e-12)
    with pytest.raises(MeshError, match="scale must be a positive"):
        load_mesh(path, scale=-1.0)


# ---------------------------------------------------------------------------------------------------------
# bad files and arrays


def _bad_files(tmp: Path) -> dict:
    v, f = _exact_mesh()
    tm = trimesh.Trimesh(vertices=v, faces=f, process=False)
    (tmp / "empty.stl").write_bytes(b"")
    (tmp / "empty.obj").write_text("\n\n")
    (tmp / "text.stl").write_text("hello world\nthis is a text file, not an STL\n")
    (tmp / "noise.stl").write_bytes(bytes(range(256)) * 3 + b"\xff\xfe")
    (tmp / "header-only.stl").write_bytes(b"\0" * 84)
    (tmp / "garbled.stl").write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\nendloop\nendfacet\n"
                                     "endsolid x\n")
    (tmp / "text.obj").write_text("this is not a Wavefront file\n")
    (tmp / "range.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    _write(tm, tmp / "mesh.ply", "ply")
    (tmp / "nan.stl").write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                                 "vertex nan 1 0\nendloop\nendfacet\nendsolid x\n")
    (tmp / "flat.stl").write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                                  "vertex 2 0 0\nendloop\nendfacet\nendsolid x\n")
    return {
        "missing.stl": "no such file",
        "empty.stl": "empty file",
        "empty.obj": "empty file",
        "text.stl": "not an STL file",
        "noise.stl": "not an STL file",
        "header-only.stl": "no triangles",
        "garbled.stl": "not an STL file",
        "text.obj": "not an OBJ file",
        "range.obj": "not an OBJ file: a face refers to a vertex that does not exist",
        "mesh.ply": "unsupported suffix '.ply'",
        "nan.stl": "1 of 3 vertices have NaN/inf",
        "flat.stl": "all 1 triangles have zero area",
    }


def test_bad_files_name_the_file_and_the_fault(tmp_path):
    for name, fault in _bad_files(tmp_path).items():
        path = tmp_path / name
        with pytest.raises(MeshError) as excinfo:
            load_mesh(path)
        assert fault in _fault(excinfo, path), (name, str(excinfo.value))


def test_bad_arrays_name_the_mesh_and_the_fault():
    v, f = _exact_mesh()
    nan = v.copy()
    nan[[1, 4], 2] = [np.nan, np.inf]
    cases = [
        (nan, f, "2 of 6 vertices have NaN/inf"),
        (v, np.array([[0, 1, 6]]), "out of range 0..5"),
        (v, np.array([[0, -1, 2]]), "out of range"),
        (v[:, :2], f, "vertices must have shape (V, 3)"),
        (v, f[:, :2], "triangles must have shape (T, 3)"),
        (v, np.zeros((0, 3), dtype=int), "no triangles"),
        (v, f + 0.5, "integer vertex indices"),
        (np.array([[0.0, 0, 0], [1, 0, 0], [3, 0, 0]]), np.array([[0, 1, 2], [0, 0, 1]]), "zero area"),
    ]
    for verts, tris, fault in cases:
        with pytest.raises(MeshError) as excinfo:
            mesh_from_arrays(verts, tris, name="liner")
        assert fault in _fault(excinfo, "liner"), str(excinfo.value)
    err = pickle.loads(pickle.dumps(MeshError("a.stl", "broken")))
    assert (err.file, err.fault, str(err)) == ("a.stl", "broken", "a.stl: broken")
    assert isinstance(err, ValueError)


# ---------------------------------------------------------------------------------------------------------
# clean-up


def test_triangle_soup_cube_merges_to_8_vertices(tmp_path):
    v, f = _cube()
    soup_v = v[f].reshape(-1, 3)  # 36 vertices, no sharing
    assert len(soup_v) == 36
    path = _write(trimesh.Trimesh(vertices=soup_v, faces=np.arange(36).reshape(12, 3), process=False),
                  tmp_path / "soup.stl", "stl")
    m = load_mesh(path)
    assert m.vertices.shape == (8, 3) and m.triangles.shape == (12, 3)
    assert m.report["duplicate_vertices"] == 28
    assert _directed_edges_unique(m.triangles)
    assert "duplicate_vertices=28" in m.summary() and "soup.stl" in m.summary()
    assert "flipped" not in m.summary()  # zero counts are not listed


def test_exact_duplicates_only_no_tolerance():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1e-300, 0, 0], [-0.0, 0.0, 0.0]])
    m = mesh_from_arrays(v, [[0, 1, 2], [3, 2, 1], [4, 1, 2]])
    # vertex 3 differs from vertex 0 by 1e-300: kept; -0.0 equals 0.0: merged
    assert len(m.vertices) == 4 and m.report["duplicate_vertices"] == 1
    assert m.vertices[3, 0] == 1e-300


def test_degenerate_triangles_dropped_with_counts():
    v, f = _random_square(10)
    v = np.vstack([v, [[0.5, 0.5, 0.0], [2.0, 2.0, 0.0], [3.0, 3.0, 0.0]]])  # a duplicate and two collinear
    n = len(v)
    bad = np.array([[0, 0, 1],  # repeated index
                    [0, 2, n - 2],  # collinear: (0,0), (1,1), (2,2): zero area
                    [n - 2, n - 1, 2],  # collinear, with two vertices used by nothing else
                    ])
    m = mesh_from_arrays(v, np.vstack([f, bad]))
    assert m.report["degenerate"] == 3
    assert m.report["unused_vertices"] == 3  # (0.5, 0.5) unused, (2, 2) and (3, 3) only in degenerate ones
    assert len(m.triangles) == len(f) and len(m.vertices) == n - 3
    # near-degenerate (a needle of aspect 1e12) is kept
    needle = mesh_from_arrays([[0.0, 0, 0], [1, 0, 0], [0.5, 1e-12, 0]], [[0, 1, 2]])
    assert len(needle.triangles) == 1 and needle.report["degenerate"] == 0


def test_one_flipped_triangle_is_reoriented_first_triangle_kept():
    v, f = _cube()
    g = f.copy()
    g[7] = g[7][[0, 2, 1]]
    m = mesh_from_arrays(v, g)
    assert m.report["flipped"] == 1 and not m.two_sided
    assert _directed_edges_unique(m.triangles)
    assert np.allclose(_normals(m.vertices, m.triangles), _normals(v, f))  # the outward convention
    # the first triangle decides: flip it, and the 11 others follow it (normals inward now)
    g = f.copy()
    g[0] = g[0][[0, 2, 1]]
    m = mesh_from_arrays(v, g)
    assert m.report["flipped"] == 11
    assert np.allclose(_normals(m.vertices, m.triangles), -_normals(v, f))
    # two-sided meshes are left as they are
    g = f.copy()
    g[7] = g[7][[0, 2, 1]]
    m = mesh_from_arrays(v, g, two_sided=True)
    assert m.report["flipped"] == 0 and m.two_sided and m.report["two_sided_forced"] == 0
    assert not _directed_edges_unique(m.triangles)


def test_two_components_each_keep_their_first_triangle():
    v, f = _cube()
    v2, f2 = _cube(2.0, 3.0)
    f2 = f2[:, [0, 2, 1]]  # second cube: inward
    f2[3] = f2[3][[0, 2, 1]]  # ... with one triangle outward
    m = mesh_from_arrays(np.vstack([v, v2]), np.vstack([f, f2 + 8]))
    assert m.report["flipped"] == 1
    n = _normals(m.vertices, m.triangles)
    c = m.vertices[m.triangles].mean(axis=1)
    side = np.einsum("ij,ij->i", n, c - np.where(np.arange(24)[:, None] < 12, 0.5, 2.5))
    assert np.all(side[:12] > 0) and np.all(side[12:] < 0)


def test_non_manifold_edge_makes_the_mesh_two_sided():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1]])
    m = mesh_from_arrays(v, [[0, 1, 2], [1, 0, 3], [0, 1, 4]])  # three triangles on edge 0-1
    assert m.report["non_manifold_edges"] == 1
    assert m.two_sided and m.report["two_sided_forced"] == 1
    assert "two-sided" in m.summary() and "non_manifold_edges=1" in m.summary()
    top = mesh_topology(m)
    e01 = [(t, k) for t in range(3) for k in range(3) if {top.tri[t, k], top.tri[t, (k + 1) % 3]} == {0, 1}]
    assert len(e01) == 3
    for t, k in e01:
        assert top.edge_nbr[t, k] == -1 and top.edge_kind[t, k] == EDGE_BOUNDARY and top.edge_own[t, k]


def test_moebius_strip_is_not_orientable():
    n, w = 24, 0.2
    th = 2 * np.pi * np.arange(n) / n
    radial = np.c_[np.cos(th), np.sin(th), np.zeros(n)]
    d = np.cos(th / 2)[:, None] * radial + np.sin(th / 2)[:, None] * [0, 0, 1]
    a, b = radial + w * d, radial - w * d  # vertices 0..n-1 and n..2n-1
    tris = []
    for i in range(n):
        ai, bi = i, n + i
        an, bn = (i + 1, n + i + 1) if i < n - 1 else (n, 0)  # the half twist: a_n = b_0, b_n = a_0
        tris += [(ai, bi, bn), (ai, bn, an)]
    m = mesh_from_arrays(np.vstack([a, b]), tris)
    assert m.report["non_manifold_edges"] == 0
    assert m.report["non_orientable"] == 1 and m.two_sided and m.report["two_sided_forced"] == 1
    # the same strip without the twist is orientable and stays one-sided
    a2, b2 = radial + [0, 0, w], radial - [0, 0, w]
    tris2 = [(i, n + i, n + (i + 1) % n) for i in range(n)] + [(i, n + (i + 1) % n, (i + 1) % n) for i in range(n)]
    m2 = mesh_from_arrays(np.vstack([a2, b2]), tris2)
    assert not m2.two_sided and m2.report["non_orientable"] == 0


def test_fingerprint_changes_with_the_geometry():
    v, f = _cube()
    a = mesh_fingerprint(mesh_from_arrays(v, f))
    assert len(a) == 64 and a == mesh_fingerprint(mesh_from_arrays(v.copy(), f.copy()))
    v2 = v.copy()
    v2[3, 0] = np.nextafter(v2[3, 0], 2.0)
    assert mesh_fingerprint(mesh_from_arrays(v2, f)) != a
    assert mesh_fingerprint(mesh_from_arrays(v, f[[1, 0] + list(range(2, 12))])) != a


# ---------------------------------------------------------------------------------------------------------
# topology


def _check_common(m, top):
    T = len(m.triangles)
    assert top.tri.dtype == np.int32 and top.patch.dtype == np.int32 and top.edge_kind.dtype == np.int8
    assert np.array_equal(m.triangles[top.order], top.tri)
    assert sorted(top.order.tolist()) == list(range(T))
    # patches contiguous, numbered in order of appearance, CSR consistent
    assert top.patch[0] == 0 and np.all(np.diff(top.patch) >= 0) and np.all(np.diff(top.patch) <= 1)
    assert top.patch_start[0] == 0 and top.patch_start[-1] == T and len(top.patch_start) == top.n_patches + 1
    for p in range(top.n_patches):
        assert np.all(top.patch[top.patch_start[p]:top.patch_start[p + 1]] == p)
    assert np.allclose(top.normal, _normals(top.vertices, top.tri), rtol=0, atol=1e-15)
    nbr, k2 = top.edge_nbr, top.edge_nbr_edge
    owners = {}
    for t in range(T):
        for k in range(3):
            a, b = int(top.tri[t, k]), int(top.tri[t, (k + 1) % 3])
            key = (min(a, b), max(a, b))
            owners.setdefault(key, []).append(bool(top.edge_own[t, k]))
            assert np.array_equal(top.edge_anchor[t, k], top.vertices[min(a, b)])
            m_ = top.edge_m[t, k]
            # in the triangle's plane (a flat edge's non-owner holds the owner's m: within 2 angle_tol of it)
            assert abs(np.linalg.norm(m_) - 1) < 1e-14 and abs(m_ @ top.normal[t]) < 2 * top.angle_tol + 1e-14
            assert abs(m_ @ (top.vertices[b] - top.vertices[a])) < 1e-14
            centroid = top.vertices[top.tri[t]].mean(axis=0)
            assert m_ @ (centroid - top.edge_anchor[t, k]) > 0  # into the triangle
            u = nbr[t, k]
            if u < 0:
                assert top.edge_kind[t, k] == EDGE_BOUNDARY and not np.any(top.edge_mn[t, k])
                continue
            ku = k2[t, k]
            assert nbr[u, ku] == t and k2[u, ku] == k
            assert {int(top.tri[u, ku]), int(top.tri[u, (ku + 1) % 3])} == {a, b}
            assert top.edge_kind[t, k] == (EDGE_FLAT if top.patch[t] == top.patch[u] else EDGE_SHARP)
            assert np.array_equal(top.edge_mn[t, k], top.edge_m[u, ku])
            assert top.edge_convex[t, k] == top.edge_convex[u, ku]
            if top.edge_own[t, k]:
                assert (top.patch[t], t) < (top.patch[u], u)
            if top.edge_kind[t, k] == EDGE_FLAT:
                assert np.array_equal(top.edge_m[u, ku], -top.edge_m[t, k])  # bitwise
    # each edge owned exactly once (manifold) or by each of its triangles (boundary)
    for key, own in owners.items():
        assert sum(own) == (1 if len(own) == 2 else len(own)), key
    for vtx in range(len(top.vertices)):
        using = np.any(top.tri == vtx, axis=1)
        assert top.vert_own_patch[vtx] == top.patch[using].min()


def test_random_square_is_one_flat_patch():
    v, f = _random_square()
    m = mesh_from_arrays(v, f)
    top = mesh_topology(m)
    _check_common(m, top)
    assert top.n_patches == 1 and np.array_equal(top.patch_start, [0, len(f)])
    inner = top.edge_nbr >= 0
    assert np.all(top.edge_kind[inner] == EDGE_FLAT) and np.all(top.edge_kind[~inner] == EDGE_BOUNDARY)
    assert not top.edge_convex.any()
    # the boundary edges are the square's sides: 4 corners + the random points on no side
    a = top.vertices[top.tri]
    b = top.vertices[top.tri[:, [1, 2, 0]]]
    on_side = lambda p: np.any((p[..., :2] == 0.0) | (p[..., :2] == 1.0), axis=-1)  # noqa: E731
    assert np.all(on_side(a[~inner]) & on_side(b[~inner]))
    assert np.count_nonzero(~inner) == 4
    # the first input triangle keeps its orientation: every normal is that one (+z or -z)
    z0 = np.sign(_normals(v, f[:1])[0, 2])
    assert np.array_equal(top.normal, np.tile([0.0, 0.0, z0], (len(f), 1)))
    # flat edges hold exact negations
    t, k = np.nonzero(inner)
    u, ku = top.edge_nbr[t, k], top.edge_nbr_edge[t, k]
    assert np.array_equal(top.edge_m[u, ku], -top.edge_m[t, k])
    assert np.array_equal(top.edge_mn[t, k], -top.edge_m[t, k])
    assert np.count_nonzero(top.edge_own[inner]) * 2 == np.count_nonzero(inner)


def test_tilted_square_flat_edges_are_bitwise_negations():
    # tilted, the two triangles of an edge compute their normals and m with different rounding: only the
    # owner rule makes them exact negations
    v, f = _random_square(80, seed=11)
    r = Rotation.from_euler("xyz", (31.0, -47.0, 113.0), degrees=True).as_matrix()
    m = mesh_from_arrays(v @ r.T + [0.3, -0.2, 1.7], f)
    top = mesh_topology(m)
    _check_common(m, top)
    assert top.n_patches == 1
    assert np.allclose(top.normal, top.normal[0], rtol=0, atol=1e-10)
    assert not np.array_equal(top.normal, np.tile(top.normal[0], (len(f), 1)))  # rounding differs
    t, k = np.nonzero(top.edge_nbr >= 0)
    u, ku = top.edge_nbr[t, k], top.edge_nbr_edge[t, k]
    assert np.all(top.edge_kind[t, k] == EDGE_FLAT)
    assert np.array_equal(top.edge_m[u, ku], -top.edge_m[t, k])
    assert np.array_equal(top.edge_mn[t, k], top.edge_m[u, ku])
    assert np.array_equal(top.edge_anchor[u, ku], top.edge_anchor[t, k])
    # the cells still tile the slab: volume = area * depth
    vol = _volume(triangle_cells(top, 0.05))
    assert abs(vol.sum() - 0.05) < 1e-12


def test_cube_outside_six_patches_all_sharp_edges_convex():
    v, f = _cube()
    m = mesh_from_arrays(v, f[::-1])  # any triangle order
    top = mesh_topology(m)
    _check_common(m, top)
    assert top.n_patches == 6 and np.array_equal(np.diff(top.patch_start), [2] * 6)
    sharp = top.edge_kind == EDGE_SHARP
    assert np.count_nonzero(sharp) == 24 and np.count_nonzero(top.edge_kind == EDGE_FLAT) == 12
    assert np.all(top.edge_convex[sharp])
    assert np.all(top.edge_nbr >= 0)  # closed
    # the vertex owner is the lowest patch touching the vertex
    assert set(top.vert_own_patch.tolist()) <= set(range(6))


def test_box_inside_sharp_edges_concave():
    v, f = _cube()
    m = mesh_from_arrays(v, f[:, [0, 2, 1]])  # normals inward: particles inside
    top = mesh_topology(m)
    _check_common(m, top)
    sharp = top.edge_kind == EDGE_SHARP
    assert top.n_patches == 6 and np.count_nonzero(sharp) == 24
    assert not np.any(top.edge_convex)
    # two-sided: sharp edges count as convex
    top2 = mesh_topology(mesh_from_arrays(v, f, two_sided=True))
    assert np.all(top2.edge_convex[top2.edge_kind == EDGE_SHARP])


def test_vertex_neighbour_csr():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0]])
    m = mesh_from_arrays(v, [[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    top = mesh_topology(m)
    expect = {0: [1, 2, 3], 1: [0, 2, 4], 2: [0, 1, 3, 4], 3: [0, 2], 4: [1, 2]}
    assert top.vert_nbr_start.dtype == np.int32 and top.vert_nbr.dtype == np.int32
    assert top.vert_nbr_start.tolist() == [0, 3, 6, 10, 12, 14]
    for vtx, want in expect.items():
        s, e = top.vert_nbr_start[vtx], top.vert_nbr_start[vtx + 1]
        assert top.vert_nbr[s:e].tolist() == want
    # brute force on a bigger mesh
    vv, ff = _random_square(30, seed=3)
    top = mesh_topology(mesh_from_arrays(vv, ff))
    edges = {tuple(sorted((int(t[i]), int(t[(i + 1) % 3])))) for t in top.tri for i in range(3)}
    for vtx in range(len(top.vertices)):
        want = sorted({b if a == vtx else a for a, b in edges if vtx in (a, b)})
        assert top.vert_nbr[top.vert_nbr_start[vtx]:top.vert_nbr_start[vtx + 1]].tolist() == want


def test_patch_compares_with_its_owner_not_neighbour_to_neighbour():
    n = 200  # a fine cylinder: 0.0314 rad between neighbouring strips
    th = 2 * np.pi * np.arange(n) / n
    ring = np.c_[np.cos(th), np.sin(th)]
    v = np.vstack([np.c_[ring, np.zeros(n)], np.c_[ring, np.ones(n)]])
    f = [(i, (i + 1) % n, n + (i + 1) % n) for i in range(n)] + [(i, n + (i + 1) % n, n + i) for i in range(n)]
    m = mesh_from_arrays(v, f)
    tol = 0.1  # above the neighbour angle, far below the full turn
    top = mesh_topology(m, angle_tol=tol)
    _check_common(m, top)
    # a patch spans at most tol on either side of its owner: at least 2 pi / (2 tol) patches, not one
    assert np.pi / tol <= top.n_patches <= 2 * (2 * np.pi / tol)
    for p in range(top.n_patches):
        s, e = top.patch_start[p], top.patch_start[p + 1]
        ang = np.arccos(np.clip(top.normal[s:e] @ top.normal[s], -1, 1))
        assert ang.max() < tol
    assert mesh_topology(m).n_patches == n  # default tolerance: each flat strip is a patch


# ---------------------------------------------------------------------------------------------------------
# cells behind the triangles


def _volume(cells):
    return np.array([ConvexHull(c).volume for c in cells])


def test_cells_tile_a_flat_square_slab():
    v, f = _random_square()
    top = mesh_topology(mesh_from_arrays(v, f))
    depth = 0.3
    cells = triangle_cells(top, depth)
    vol = _volume(cells)
    assert np.allclose(vol, top.area * depth, rtol=1e-10)
    assert abs(vol.sum() - 1.0 * depth) < 1e-12
    zs = np.concatenate(cells)[:, 2]
    side = -np.sign(top.normal[0, 2])  # behind the triangles
    assert np.allclose(np.sort(np.unique(np.round(zs, 12))), np.sort([0.0, side * depth]))


def _contains(cells, pts, tol=1e-12):
    count = np.zeros(len(pts), dtype=int)
    for c in cells:
        eq = ConvexHull(c).equations
        count += np.all(pts @ eq[:, :3].T + eq[:, 3] <= tol, axis=1)
    return count


def test_cells_at_convex_edges_do_not_overlap():
    v, f = _cube(-0.5, 0.5)
    top = mesh_topology(mesh_from_arrays(v, f))
    d = 0.2
    cells = triangle_cells(top, d)
    vol = _volume(cells)
    # the cells tile the shell between the cube and the cube shrunk by d: exact volume
    assert abs(vol.sum() - (1.0 - (1.0 - 2 * d) ** 3)) < 1e-12
    # two cells across a convex edge are separated by their shared bisector plane
    t, k = np.argwhere(top.edge_kind == EDGE_SHARP)[0]
    u = top.edge_nbr[t, k]
    a = top.edge_anchor[t, k]
    e = top.vertices[top.tri[t, (k + 1) % 3]] - top.vertices[top.tri[t, k]]
    bis = -(top.normal[t] + top.normal[u])
    w = np.cross(e, bis)
    w *= np.sign(w @ top.edge_m[t, k])
    assert np.all((cells[t] - a) @ w >= -1e-12) and np.all((cells[u] - a) @ w <= 1e-12)
    # point sampling: every point of the shell is in exactly one cell, no point outside it in any
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.55, 0.55, (20000, 3))
    inf = np.abs(pts).max(axis=1)
    count = _contains(cells, pts)
    shell = (inf < 0.5 - 1e-9) & (inf > 0.5 - d + 1e-9)
    away = (inf > 0.5 + 1e-9) | (inf < 0.5 - d - 1e-9)
    assert np.all(count[shell] == 1) and np.all(count[away] == 0)


def test_deep_cells_under_convex_edges_become_pyramids():
    v, f = _cube(-0.5, 0.5)
    top = mesh_topology(mesh_from_arrays(v, f))
    for d in (0.5, 0.7, 3.0):  # the bisector planes meet at the centre: the cells tile the whole cube
        cells = triangle_cells(top, d)
        assert abs(_volume(cells).sum() - 1.0) < 1e-12, d
        assert np.all(_contains(cells, np.array([[0.1, 0.2, -0.3], [-0.4, 0.01, 0.3]])) == 1)
    # shallow: a frustum, the triangle's own vertices first
    cells = triangle_cells(top, 0.1)
    assert all(len(c) == 6 and np.array_equal(c[:3], top.vertices[top.tri[t]]) for t, c in enumerate(cells))


def test_cells_at_concave_edges_are_perpendicular_prisms():
    v, f = _cube()
    top = mesh_topology(mesh_from_arrays(v, f[:, [0, 2, 1]]))  # inside of a box
    d = 0.25
    vol = _volume(triangle_cells(top, d))
    assert np.allclose(vol, top.area * d, rtol=1e-12)
    assert abs(vol.sum() - 6 * d) < 1e-12


# ---------------------------------------------------------------------------------------------------------
# the example meshes


def _make_meshes():
    spec = importlib.util.spec_from_file_location("make_meshes", MESHES / "make_meshes.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


SCALES = {"drum-lifters.stl": 1.0, "hopper.stl": 0.001, "hopper-fine.stl": 0.001, "chute.obj": 1.0,
          "box-10.stl": 1.0, "hopper-D24.stl": 0.001, "hopper-D36.stl": 0.001}


def _inward_radial(m, sel=None):
    """dot(normal, centroid - axis point) per triangle (axis: z)."""
    n = _normals(m.vertices, m.triangles)
    c = m.vertices[m.triangles].mean(axis=1)
    r = np.c_[c[:, :2], np.zeros(len(c))]
    return np.einsum("ij,ij->i", n, r)


def test_make_meshes_writes_clean_inward_meshes(tmp_path):
    written = _make_meshes().main(tmp_path)
    assert sorted(written) == sorted(SCALES)
    meshes = {}
    for name, scale in SCALES.items():
        path = tmp_path / name
        assert written[name] == path and path.is_file()
        m = load_mesh(path, scale=scale)
        meshes[name] = m
        rep = m.report
        assert rep["degenerate"] == 0 and rep["flipped"] == 0 and rep["non_manifold_edges"] == 0, (name, rep)
        assert not m.two_sided and rep["unused_vertices"] == 0
        # the committed file is the generator's output
        committed = load_mesh(MESHES / name, scale=scale)
        assert np.array_equal(committed.vertices, m.vertices), f"{name}: rerun scenarios/meshes/make_meshes.py"
        assert np.array_equal(committed.triangles, m.triangles), f"{name}: rerun scenarios/meshes/make_meshes.py"

    # drum: closed, 0.1 m radius, 0.05 m long, normals inward (negative signed volume = -cross-section * L)
    drum = meshes["drum-lifters.stl"]
    assert (tmp_path / "drum-lifters.stl").stat().st_size == 84 + 50 * len(drum.triangles)
    assert np.allclose(drum.vertices.min(axis=0), [-0.1, -0.1, 0.0], atol=1e-7)
    assert np.allclose(drum.vertices.max(axis=0), [0.1, 0.1, 0.05], atol=1e-7)
    top = mesh_topology(drum)
    assert np.all(top.edge_nbr >= 0)  # watertight
    p = drum.vertices[drum.triangles]
    signed = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6
    polygon = 0.5 * 48 * 0.1 ** 2 * np.sin(2 * np.pi / 48)
    assert abs(-signed - (polygon - 6 * 0.005 * 0.010) * 0.05) < 1e-9
    walls = np.abs(_normals(drum.vertices, drum.triangles)[:, 2]) < 1e-6
    assert _inward_radial(drum)[walls].mean() < 0
    assert np.count_nonzero(top.edge_convex) == 6 * 2 * 2  # each lifter: its two inner long edges
    caps = np.abs(top.normal[:, 2]) > 0.5
    cap_z = top.vertices[top.tri[caps, 0], 2]
    assert np.array_equal(top.normal[caps, 2], np.where(cap_z == 0.0, 1.0, -1.0))  # the end caps face inward

    # hopper: mm scaled to metres, every triangle faces the axis
    for name, segs, tris in (("hopper.stl", 64, 1792), ("hopper-fine.stl", 256, 99840)):
        h = meshes[name]
        assert len(h.triangles) == tris
        assert np.all(_inward_radial(h) < 0)
        assert abs(h.vertices[:, 2].max() - (0.06 / np.tan(np.radians(30)) + 0.1)) < 1e-7
        r = np.hypot(h.vertices[:, 0], h.vertices[:, 1])
        assert abs(r.min() - 0.015) < 1e-8 and abs(r.max() - 0.075) < 1e-8
        assert np.count_nonzero(mesh_topology(h).edge_nbr < 0) == 2 * segs  # open top and outlet
    assert (tmp_path / "hopper-fine.stl").stat().st_size < 6_000_000
    # the outlet variants: the same half-angle and top, a taller or shorter cone
    for name, outlet in (("hopper-D24.stl", 0.024), ("hopper-D36.stl", 0.036)):
        h = meshes[name]
        assert len(h.triangles) == 1792 and np.all(_inward_radial(h) < 0)
        r = np.hypot(h.vertices[:, 0], h.vertices[:, 1])
        assert abs(r.min() - outlet / 2) < 1e-8 and abs(r.max() - 0.075) < 1e-8
        top_z = (0.075 - outlet / 2) / np.tan(np.radians(30)) + 0.1
        assert abs(h.vertices[:, 2].max() - top_z) < 1e-7

    # chute: three flat patches, the floor inclined 30 degrees down along +x, walls facing the trough
    ch = meshes["chute.obj"]
    top = mesh_topology(ch)
    assert top.n_patches == 3 and not top.edge_convex.any()
    normals = {tuple(np.round(top.normal[s], 9)) for s in top.patch_start[:-1]}
    s30 = np.round(np.sin(np.radians(30)), 9), np.round(np.cos(np.radians(30)), 9)
    assert normals == {(s30[0], 0.0, s30[1]), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0)}
    assert np.array_equal(ch.vertices.min(axis=0)[[0, 2]], [0.0, 0.0])
    assert np.array_equal(ch.vertices[0], [0.0, -0.05, 0.25])

    # box: 10 triangles, ASCII, inward
    box = meshes["box-10.stl"]
    assert (tmp_path / "box-10.stl").read_bytes().startswith(b"solid")
    assert len(box.triangles) == 10 and len(box.vertices) == 8
    nb = _normals(box.vertices, box.triangles)
    cb = box.vertices[box.triangles].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", nb, [0.01, 0.01, 0.02] - cb) > 0)
