"""Sphere-polyhedron geometry (``tracdem.collide.sphere_polyhedron``) against independent references.

References (numpy/scipy, not sharing code with the func):
- brute force: the nearest of all candidates of the polyhedron's surface: the projection of c onto every face
  plane when it satisfies every face inequality of the solid (so lies on that face), the closest point of every
  edge segment, every vertex. Exact up to rounding.
- scipy: ``scipy.optimize.minimize`` (SLSQP) of |x - c|^2 subject to the face inequalities ``n_f . x <= d_f``;
  its active set (constraints within 1e-7 of the size) then fixes q exactly as the projection of c onto the
  intersection of the active planes (least squares), and that point is checked to be feasible and to satisfy
  the KKT conditions (non-negative multipliers), i.e. it is the exact minimiser.
- inside: ``dist = max_f (n_f . c - d_f)``, n = -n_f of that face (from the centre into the polyhedron, continuous
  with the outside normal; see the module docstring), q = c - dist n_f.

Shapes (body frames, SI): a cube of side 10 mm, a 10 x 6 x 3 mm cuboid, a regular tetrahedron and octahedron of
edge 10 mm, and the hull of 40 random points of a 5 mm ball, each also in two random rotations of the body frame
(vertices and normals rotated about the centroid).

Tolerances: 1e-12 of the shape's bounding radius for q and dist, 1e-12 for the unit normal. Everything is float64
(eps = 2.2e-16); the func's arithmetic is a few dot/cross products and one division per candidate, so its error is
a few eps times the coordinates (about 1e-15 of the size); the brute force and the polished scipy point are exact
to the same order, so 1e-12 leaves three orders of margin and still catches any wrong feature or face (those
err by far more than 1e-12 of the size). For the outside normal ``(q - c) / dist`` the error grows as 1e-16
R / dist (the rounding of q - c over a small dist), so points closer than 1e-3 R to the surface get
1e-12 * (1e-3 R / dist) for n (the face case returns -n_f exactly and meets 1e-12 anyway).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import warp as wp
from scipy.optimize import minimize, nnls
from scipy.spatial.transform import Rotation

from tracdem.collide.sphere_polyhedron import sphere_polyhedron_geometry
from tracdem.core.types import Real, Vec3
from tracdem.shapes import ConvexPolyhedron
from tracdem.shapes.overlap import ShapeTable, pack_shapes

TOL = 1e-12
MM = 1e-3


@wp.kernel
def _geometry_kernel(
    table: ShapeTable,
    shape: wp.array(dtype=wp.int32),
    centre: wp.array(dtype=Vec3),
    q_out: wp.array(dtype=Vec3),
    dist_out: wp.array(dtype=Real),
    n_out: wp.array(dtype=Vec3),
    feature_out: wp.array(dtype=wp.int32),
):
    t = wp.tid()
    q, d, n, f = sphere_polyhedron_geometry(table, shape[t], centre[t])
    q_out[t] = q
    dist_out[t] = d
    n_out[t] = n
    feature_out[t] = f


# ---------------------------------------------------------------------------------------------------------------
# shapes


def _rotated(shape: ConvexPolyhedron, rot: np.ndarray) -> ConvexPolyhedron:
    """The same solid with its body frame rotated about the centroid: x -> rot x (offsets unchanged)."""
    return dataclasses.replace(shape, vertices=shape.vertices @ rot.T, face_normals=shape.face_normals @ rot.T)


def _base_shapes() -> list[tuple[str, ConvexPolyhedron]]:
    rng = np.random.default_rng(7)
    pts = rng.normal(size=(40, 3))
    pts *= 5 * MM / np.linalg.norm(pts, axis=1, keepdims=True) * rng.uniform(0.3, 1.0, size=(40, 1)) ** (1 / 3)
    return [
        ("cube", ConvexPolyhedron.cube(10 * MM)),
        ("cuboid", ConvexPolyhedron.cuboid(10 * MM, 6 * MM, 3 * MM)),
        ("tetrahedron", ConvexPolyhedron.tetrahedron(10 * MM)),
        ("octahedron", ConvexPolyhedron.octahedron(10 * MM)),
        ("hull", ConvexPolyhedron.from_vertices(pts)),
    ]


def _all_shapes() -> list[tuple[str, ConvexPolyhedron]]:
    out = []
    rots = Rotation.random(2, random_state=11).as_matrix()
    for name, s in _base_shapes():
        out.append((name, s))
        for k, r in enumerate(rots):
            out.append((f"{name}-rot{k}", _rotated(s, r)))
    return out


SHAPES = _all_shapes()


def _edges(shape: ConvexPolyhedron) -> list[tuple[int, int]]:
    return sorted({(min(int(f[i]), int(f[(i + 1) % len(f)])), max(int(f[i]), int(f[(i + 1) % len(f)])))
                   for f in shape.faces for i in range(len(f))})


# ---------------------------------------------------------------------------------------------------------------
# references


def brute_force_closest(shape: ConvexPolyhedron, c: np.ndarray) -> tuple[np.ndarray, float]:
    """Exact closest surface point of an outside point c: nearest of face projections (on the face), edge points,
    vertices."""
    v, nrm, off = shape.vertices, shape.face_normals, shape.face_offsets
    slack = 1e-13 * shape.bounding_radius
    cands = [v]
    proj = c[None, :] - (nrm @ c - off)[:, None] * nrm  # projections on every face plane
    ok = np.all(proj @ nrm.T <= off[None, :] + slack, axis=1)
    cands.append(proj[ok])
    e = np.array(_edges(shape))
    a, b = v[e[:, 0]], v[e[:, 1]]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", c - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    cands.append(a + t[:, None] * ab)
    allc = np.vstack(cands)
    d = np.linalg.norm(allc - c, axis=1)
    k = int(np.argmin(d))
    return allc[k], float(d[k])


def scipy_closest(shape: ConvexPolyhedron, c: np.ndarray) -> tuple[np.ndarray, float]:
    """Closest point of the solid by SLSQP, polished on its active set to the exact minimiser (checked: feasible,
    KKT multipliers >= 0)."""
    nrm, off = shape.face_normals, shape.face_offsets
    r = shape.bounding_radius
    cs, offs = c / r, off / r  # in units of the size: an O(1) problem for SLSQP
    res = minimize(lambda y: float(np.sum((y - cs) ** 2)), np.zeros(3), jac=lambda y: 2.0 * (y - cs),
                   constraints=[{"type": "ineq", "fun": lambda y: offs - nrm @ y, "jac": lambda y: -nrm}],
                   method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
    # status 8 ("positive directional derivative for linesearch") is SLSQP stalling at its optimum within
    # rounding; the polish and the KKT check below decide
    assert res.status in (0, 8), res.message
    act = np.abs(nrm @ res.x - offs) <= 1e-7
    na, da = nrm[act], off[act]
    assert len(na) >= 1
    # projection of c onto {na x = da}: x = c - na^T lam, (na na^T) lam = na c - da (least squares when > 3 planes)
    lam = np.linalg.lstsq(na @ na.T, na @ c - da, rcond=None)[0]
    x = c - na.T @ lam
    assert np.all(nrm @ x <= off + 1e-12 * r), "polished point infeasible"
    # KKT: c - x = na^T lam with lam >= 0 (a non-negative combination; re-solved by NNLS when planes > 3)
    if len(na) > 3:
        lam = nnls(na.T, c - x)[0]
        assert np.linalg.norm(na.T @ lam - (c - x)) <= 1e-10 * r
    assert np.all(lam >= -1e-10 * r), "polished point is not a minimiser"
    return x, float(np.linalg.norm(x - c))


def _run(table, device, shape_idx, pts):
    n = len(pts)
    q = wp.zeros(n, dtype=Vec3, device=device)
    d = wp.zeros(n, dtype=Real, device=device)
    nn = wp.zeros(n, dtype=Vec3, device=device)
    f = wp.zeros(n, dtype=wp.int32, device=device)
    wp.launch(_geometry_kernel, dim=n, device=device,
              inputs=[table, wp.array(np.asarray(shape_idx, dtype=np.int32), dtype=wp.int32, device=device),
                      wp.array(np.asarray(pts, dtype=np.float64), dtype=Vec3, device=device)],
              outputs=[q, d, nn, f])
    return q.numpy(), d.numpy(), nn.numpy(), f.numpy()


def _signed(shape, c):
    return shape.face_normals @ c - shape.face_offsets


# ---------------------------------------------------------------------------------------------------------------
# point sets


def _outside_points(shape, rng, n):
    """Random outside points: far (up to 2 R_b) and near the surface (a random surface point pushed out a little
    along a random outward direction of its neighbourhood)."""
    r = shape.bounding_radius
    pts = []
    while len(pts) < n // 2:
        x = rng.normal(size=3)
        x *= rng.uniform(0.2, 2.0) * r / np.linalg.norm(x)
        if np.max(_signed(shape, x)) > 1e-3 * r:
            pts.append(x)
    v = shape.vertices
    while len(pts) < n:
        # a point on a random face, pushed out along a random mix of face normals
        f = shape.faces[rng.integers(len(shape.faces))]
        w = rng.dirichlet(np.ones(len(f)) * 0.5)
        p = w @ v[f]
        dirn = rng.normal(size=3)
        dirn /= np.linalg.norm(dirn)
        x = p + rng.uniform(1e-3, 0.2) * r * dirn
        if np.max(_signed(shape, x)) > 1e-3 * r:
            pts.append(x)
    return np.array(pts)


def _inside_points(shape, rng, n):
    r = shape.bounding_radius
    pts = []
    while len(pts) < n:
        x = rng.uniform(-r, r, size=3)
        s = np.sort(_signed(shape, x))
        if s[-1] < -1e-6 * r and s[-1] - s[-2] > 1e-6 * r:  # clear face of least penetration
            pts.append(x)
    return np.array(pts)


def _feature_points(shape):
    """Clear-cut regions: (points, expected q, expected dist, expected feature)."""
    r = shape.bounding_radius
    v, nrm = shape.vertices, shape.face_normals
    pts, qs, ds, fs = [], [], [], []
    for k, f in enumerate(shape.faces):  # in front of a face centre
        cen = v[f].mean(axis=0)
        for h in (1e-6, 0.05, 0.7):
            pts.append(cen + h * r * nrm[k])
            qs.append(cen)
            ds.append(h * r)
            fs.append(0)
    adj: dict[tuple[int, int], list[int]] = {}
    for k, f in enumerate(shape.faces):
        for i in range(len(f)):
            a, b = int(f[i]), int(f[(i + 1) % len(f)])
            adj.setdefault((min(a, b), max(a, b)), []).append(k)
    for (a, b), fk in adj.items():  # beyond an edge midpoint along the bisector of its two faces
        assert len(fk) == 2
        bis = nrm[fk[0]] + nrm[fk[1]]
        bis /= np.linalg.norm(bis)
        mid = 0.5 * (v[a] + v[b])
        for h in (1e-6, 0.05, 0.7):
            pts.append(mid + h * r * bis)
            qs.append(mid)
            ds.append(h * r)
            fs.append(1)
    for i in range(len(v)):  # beyond a vertex along the mean of its faces' normals
        fk = [k for k, f in enumerate(shape.faces) if i in f]
        dg = nrm[fk].sum(axis=0)
        dg /= np.linalg.norm(dg)
        for h in (1e-6, 0.05, 0.7):
            pts.append(v[i] + h * r * dg)
            qs.append(v[i])
            ds.append(h * r)
            fs.append(2)
    return np.array(pts), np.array(qs), np.array(ds), np.array(fs)


@pytest.fixture(scope="module")
def packed():
    """Tables per device (packing once per device)."""
    cache = {}

    def get(device):
        if device not in cache:
            cache[device] = pack_shapes([s for _, s in SHAPES], device=device)
        return cache[device]

    return get


# ---------------------------------------------------------------------------------------------------------------
# tests


def _check_outside(shape, pts, q, d, n, q_ref, d_ref):
    r = shape.bounding_radius
    assert np.all(d > 0)
    np.testing.assert_allclose(d, d_ref, rtol=0, atol=TOL * r)
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=TOL * r)
    n_ref = (q_ref - pts) / d_ref[:, None]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=TOL)
    ntol = TOL * np.maximum(1.0, 1e-3 * r / d_ref)
    assert np.all(np.linalg.norm(n - n_ref, axis=1) <= ntol)
    # q on the surface: inside every face plane, on at least one
    s = q @ shape.face_normals.T - shape.face_offsets[None, :]
    assert np.all(s <= TOL * r)
    assert np.all(np.max(s, axis=1) >= -TOL * r)


@pytest.mark.parametrize("k", range(len(SHAPES)), ids=[nm for nm, _ in SHAPES])
def test_outside_brute_force(device, packed, k):
    shape = SHAPES[k][1]
    rng = np.random.default_rng(100 + k)
    pts = _outside_points(shape, rng, 400)
    q, d, n, feat = _run(packed(device), device, np.full(len(pts), k), pts)
    ref = [brute_force_closest(shape, c) for c in pts]
    q_ref = np.array([x[0] for x in ref])
    d_ref = np.array([x[1] for x in ref])
    _check_outside(shape, pts, q, d, n, q_ref, d_ref)
    # the feature where the reference point is clearly at a vertex, on an edge interior or inside a face
    r = shape.bounding_radius
    v = shape.vertices
    e = np.array(_edges(shape))
    dv = np.min(np.linalg.norm(q_ref[:, None, :] - v[None, :, :], axis=2), axis=1)
    a, b = v[e[:, 0]], v[e[:, 1]]
    ab = b - a
    t = np.clip(np.einsum("pej,ej->pe", q_ref[:, None, :] - a[None], ab) / np.sum(ab * ab, axis=1), 0, 1)
    de = np.min(np.linalg.norm(q_ref[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=2), axis=1)
    want = np.full(len(pts), -1)
    want[dv < 1e-11 * r] = 2
    want[(dv > 1e-6 * r) & (de < 1e-11 * r)] = 1
    want[de > 1e-6 * r] = 0
    sel = want >= 0
    np.testing.assert_array_equal(feat[sel], want[sel])
    assert len(set(want[sel])) == 3  # all three features occur among the random points


@pytest.mark.parametrize("k", range(len(SHAPES)), ids=[nm for nm, _ in SHAPES])
def test_outside_scipy(device, packed, k):
    shape = SHAPES[k][1]
    rng = np.random.default_rng(200 + k)
    pts = _outside_points(shape, rng, 60)
    q, d, n, _ = _run(packed(device), device, np.full(len(pts), k), pts)
    ref = [scipy_closest(shape, c) for c in pts]
    q_ref = np.array([x[0] for x in ref])
    d_ref = np.array([x[1] for x in ref])
    _check_outside(shape, pts, q, d, n, q_ref, d_ref)


@pytest.mark.parametrize("k", range(len(SHAPES)), ids=[nm for nm, _ in SHAPES])
def test_features_clear_cut(device, packed, k):
    shape = SHAPES[k][1]
    pts, q_ref, d_ref, f_ref = _feature_points(shape)
    q, d, n, feat = _run(packed(device), device, np.full(len(pts), k), pts)
    _check_outside(shape, pts, q, d, n, q_ref, d_ref)
    np.testing.assert_array_equal(feat, f_ref)


@pytest.mark.parametrize("k", range(len(SHAPES)), ids=[nm for nm, _ in SHAPES])
def test_inside(device, packed, k):
    shape = SHAPES[k][1]
    r = shape.bounding_radius
    pts = _inside_points(shape, np.random.default_rng(300 + k), 300)
    q, d, n, feat = _run(packed(device), device, np.full(len(pts), k), pts)
    s = pts @ shape.face_normals.T - shape.face_offsets[None, :]
    fmax = np.argmax(s, axis=1)
    d_ref = s[np.arange(len(pts)), fmax]
    nf = shape.face_normals[fmax]
    assert np.all(d <= 0)
    np.testing.assert_allclose(d, d_ref, rtol=0, atol=TOL * r)
    np.testing.assert_allclose(n, -nf, rtol=0, atol=TOL)
    np.testing.assert_allclose(q, pts - d_ref[:, None] * nf, rtol=0, atol=TOL * r)
    np.testing.assert_array_equal(feat, 0)


def test_on_surface_and_mixed_shapes(device, packed):
    """Centres on the surface (vertices, edge midpoints, face centres) give dist ~ 0 and q ~ c; one launch over
    points of every shape (the per-thread shape index)."""
    idx, pts = [], []
    for k, (_, shape) in enumerate(SHAPES):
        v = shape.vertices
        e = np.array(_edges(shape))
        on = np.vstack([v, 0.5 * (v[e[:, 0]] + v[e[:, 1]]), [v[f].mean(axis=0) for f in shape.faces]])
        idx.extend([k] * len(on))
        pts.extend(on)
    pts = np.array(pts)
    q, d, n, _ = _run(packed(device), device, idx, pts)
    r = np.array([SHAPES[k][1].bounding_radius for k in idx])
    assert np.all(np.abs(d) <= TOL * r)
    assert np.all(np.linalg.norm(q - pts, axis=1) <= TOL * r)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=TOL)
    # mixed shapes in one launch: random outside points of every shape against the brute force
    rng = np.random.default_rng(5)
    idx = rng.integers(len(SHAPES), size=300)
    pts = np.array([_outside_points(SHAPES[k][1], rng, 2)[0] for k in idx])
    q, d, _, _ = _run(packed(device), device, idx, pts)
    for j, k in enumerate(idx):
        qr, dr = brute_force_closest(SHAPES[k][1], pts[j])
        rr = SHAPES[k][1].bounding_radius
        assert abs(d[j] - dr) <= TOL * rr
        assert np.linalg.norm(q[j] - qr) <= TOL * rr


def test_touch_and_depth(device, packed):
    """Sphere of radius R at a centre above a face: touches when dist < R with depth R - dist (cube, axis-aligned,
    known numbers)."""
    k = 0
    half = 5 * MM
    pts = np.array([[0.0, 0.0, half + 1 * MM], [half + 1 * MM, half + 1 * MM, 0.0],
                    [half + 1 * MM, half + 2 * MM, half + 2 * MM], [0.0, 0.0, half - 1 * MM]])
    q, d, n, feat = _run(packed(device), device, [k] * 4, pts)
    np.testing.assert_allclose(d, [1 * MM, np.sqrt(2) * MM, 3 * MM, -1 * MM], rtol=0, atol=TOL * half)
    np.testing.assert_array_equal(feat, [0, 1, 2, 0])
    np.testing.assert_allclose(q, [[0, 0, half], [half, half, 0], [half, half, half], [0, 0, half]],
                               rtol=0, atol=TOL * half)
    np.testing.assert_allclose(n, [[0, 0, -1], [-np.sqrt(0.5), -np.sqrt(0.5), 0], [-1 / 3, -2 / 3, -2 / 3],
                                   [0, 0, -1]], rtol=0, atol=TOL)
    radius = 1.5 * MM
    touching = d < radius
    np.testing.assert_array_equal(touching, [True, True, False, True])
    np.testing.assert_allclose((radius - d)[touching], [0.5 * MM, (1.5 - np.sqrt(2)) * MM, 2.5 * MM],
                               atol=TOL * half)
