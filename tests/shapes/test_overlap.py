"""Overlap geometry of convex polyhedra against an independent reference, its identities and analytic cases.

Reference: scipy's HalfspaceIntersection of both bodies' face planes (interior point: the Chebyshev centre from
scipy.optimize.linprog), then ConvexHull of the intersection points for V, a tetrahedron fan for the centroid and
the hull facets, each matched to the input plane it lies on, for S (facets on i) and for the j-side sum.

Tolerances (float64; the clipping itself is exact up to rounding, measured errors are 1e-13 or smaller): 1e-9 of
the smaller body's volume V_s for V, of its length V_s^(1/3) for the centroid and of its area V_s^(2/3) for S. The
centroid of a vanishing overlap is ill-conditioned (rounding of the first moment, about 1e-16 R^4, divided by V),
so for V < 1e-6 V_s its tolerance grows as 1e-6 V_s / V.
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection
from scipy.spatial.transform import Rotation

from tracdem.core.types import Quat, Real, Vec3
from tracdem.shapes import ConvexPolyhedron, polyhedron_halfspace_overlap, polyhedron_overlap
from tracdem.shapes.overlap import (
    SCRATCH_REAL,
    SCRATCH_VEC3,
    SMALL_SCRATCH_REAL,
    SMALL_SCRATCH_VEC3,
    ShapeTable,
    overlap_polyhedra_moment_scratch,
    overlap_polyhedron_halfspace_moment_scratch,
    pack_shapes,
    scratch_layout,
)

N_PAIRS = 600
TOL = 1e-9

wp.set_module_options({"enable_backward": False, "max_unroll": 1})  # as tracdem.shapes.overlap: no adjoints


# ---------------------------------------------------------------------------------------------------------------
# reference


def reference_overlap(na, da, nb, db):
    """V, centroid, S_a (facets on a's planes) and S_b (the rest) of {na x <= da} ∩ {nb x <= db}."""
    a_ub = np.vstack([na, nb])
    b_ub = np.concatenate([da, db])
    norms = np.linalg.norm(a_ub, axis=1)
    res = linprog(np.r_[np.zeros(3), -1.0], A_ub=np.c_[a_ub, norms], b_ub=b_ub,
                  bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    z = np.zeros(3)
    scale = float(np.max(np.abs(b_ub))) + 1e-300
    if res.status != 0 or res.x[3] <= 1e-12 * scale:
        return 0.0, z, z, z
    x0 = res.x[:3]
    pts = HalfspaceIntersection(np.c_[a_ub, -b_ub], x0).intersections
    hull = ConvexHull(pts)
    tri = pts[hull.simplices]
    a, b, c = tri[:, 0] - x0, tri[:, 1] - x0, tri[:, 2] - x0
    tv = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6.0
    cen = x0 + (tv[:, None] * (a + b + c)).sum(axis=0) / 4.0 / tv.sum()
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    nrm, off = hull.equations[:, :3], -hull.equations[:, 3]
    size = float(np.max(np.linalg.norm(pts - x0, axis=1)))
    s_a, s_b = np.zeros(3), np.zeros(3)
    for k in range(len(tri)):
        ea = np.min(np.abs(na @ nrm[k] - 1.0) + np.abs(da - off[k]) / size)
        eb = np.min(np.abs(nb @ nrm[k] - 1.0) + np.abs(db - off[k]) / size)
        if ea <= eb:  # a facet on both (coplanar faces) counts for a, as in the routine
            s_a += area[k] * nrm[k]
        else:
            s_b += area[k] * nrm[k]
    return hull.volume, cen, s_a, s_b


def planes_in(shape: ConvexPolyhedron, rot: np.ndarray, pos: np.ndarray):
    """A shape's face planes after placing its body frame with rotation rot and position pos."""
    n = shape.face_normals @ rot.T
    return n, shape.face_offsets + n @ pos


def random_shape(rng) -> ConvexPolyhedron:
    kind = rng.integers(5)
    s = rng.uniform(0.5, 2.0)
    if kind == 0:
        return ConvexPolyhedron.from_vertices(rng.normal(size=(rng.integers(4, 31), 3)) * s)
    if kind == 1:
        return ConvexPolyhedron.cube(s)
    if kind == 2:  # elongated
        return ConvexPolyhedron.cuboid(s, s * rng.uniform(0.15, 0.4), s * rng.uniform(0.15, 0.4))
    if kind == 3:
        if rng.random() < 0.5:
            return ConvexPolyhedron.tetrahedron(1.5 * s)
        return ConvexPolyhedron.from_vertices(rng.normal(size=(4, 3)) * s)
    return ConvexPolyhedron.prism(int(rng.choice([3, 6])), 0.6 * s, s)


# ---------------------------------------------------------------------------------------------------------------
# the routines under test, as the contact kernel (tracdem.collide.polyhedra) calls them: the scratch allocated once
# per thread (wp.zeros of a static size, scratch_layout(small)) and reused over the thread's pairs and walls


def _scratch_kernel(small: bool):
    """``per`` items a thread on one scratch of the small (``small``) or the general layout. Item q: the pair
    (si[q], sj[q]) at (pos[q], rot[q]) when ``pairs == 1``, then shape si[q] against the half-space
    ``plane_n[q] . x <= plane_d[q]`` when ``walls == 1``."""
    n_vec = SMALL_SCRATCH_VEC3 if small else SCRATCH_VEC3
    n_real = SMALL_SCRATCH_REAL if small else SCRATCH_REAL
    flag = 1 if small else 0

    @wp.kernel(name=f"overlap_scratch_{'small' if small else 'general'}")
    def kernel(table: ShapeTable, si: wp.array(dtype=wp.int32), sj: wp.array(dtype=wp.int32),
               pos: wp.array(dtype=Vec3), rot: wp.array(dtype=Quat), plane_n: wp.array(dtype=Vec3),
               plane_d: wp.array(dtype=Real), per: int, pairs: int, walls: int, vol: wp.array(dtype=Real),
               cen: wp.array(dtype=Vec3), svec: wp.array(dtype=Vec3), wall_vol: wp.array(dtype=Real),
               wall_cen: wp.array(dtype=Vec3), wall_svec: wp.array(dtype=Vec3)):
        t = wp.tid()
        vb = wp.zeros(shape=wp.static(n_vec), dtype=Vec3)
        rb = wp.zeros(shape=wp.static(n_real), dtype=Real)
        lay = scratch_layout(wp.static(flag))
        for k in range(per):
            q = t * per + k
            if pairs == 1:
                v, c, s, _g = overlap_polyhedra_moment_scratch(table, si[q], sj[q], pos[q], rot[q], vb, rb, lay)
                vol[q] = v
                cen[q] = c
                svec[q] = s
            if walls == 1:
                wv, wc, ws, _wg = overlap_polyhedron_halfspace_moment_scratch(table, si[q], plane_n[q], plane_d[q],
                                                                              vb, rb, lay)
                wall_vol[q] = wv
                wall_cen[q] = wc
                wall_svec[q] = ws

    return kernel


SCRATCH_KERNELS = {small: _scratch_kernel(small) for small in (False, True)}


def launch_scratch(device, table, small: bool, si, sj=None, pos=None, quat=None, plane_n=None, plane_d=None,
                   per: int = 1) -> dict:
    """Run SCRATCH_KERNELS[small] over len(si) items (pairs where sj is given, walls where plane_n is given);
    returns the outputs as numpy arrays ("vol", "cen", "svec", "wall_vol", "wall_cen", "wall_svec")."""
    n = len(si)
    assert n % per == 0

    def arr(x, dtype, np_dtype, width=None):
        if x is None:
            x = np.zeros((n, width) if width else n, dtype=np_dtype)
        return wp.array(np.asarray(x, dtype=np_dtype), dtype=dtype, device=device)

    si_a = arr(si, wp.int32, np.int32)
    sj_a = arr(sj, wp.int32, np.int32)
    pos_a = arr(pos, Vec3, np.float64, 3)
    quat_a = arr(quat if quat is not None else np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), Quat, np.float64)
    pn_a = arr(plane_n, Vec3, np.float64, 3)
    pd_a = arr(plane_d, Real, np.float64)
    outs = {key: wp.zeros(n, dtype=Real if key.endswith("vol") else Vec3, device=device)
            for key in ("vol", "cen", "svec", "wall_vol", "wall_cen", "wall_svec")}
    wp.launch(SCRATCH_KERNELS[small], dim=n // per, device=device, inputs=[
        table, si_a, sj_a, pos_a, quat_a, pn_a, pd_a, per, int(sj is not None), int(plane_n is not None),
    ], outputs=list(outs.values()))
    return {k: v.numpy() for k, v in outs.items()}


def small_table(device, shapes, table):
    """The small shapes of ``shapes`` (packed in ``table``) in a table of their own (the small layout serves a
    table whose shapes are all small, as in the simulation) and the index map (shape k of ``shapes`` -> its index
    there, -1 if not small)."""
    ids = np.flatnonzero(table.small.numpy() == 1)
    remap = np.full(len(shapes), -1, dtype=np.int64)
    remap[ids] = np.arange(len(ids))
    return pack_shapes([shapes[k] for k in ids], device=device), remap


def run_pairs(device, shapes, si, sj, pos, quat):
    """V, centroid and S of each pair: a pair of small shapes with the small layout, the others with the general
    layout (each on a table as the simulation would use it)."""
    si, sj = np.asarray(si), np.asarray(sj)
    pos, quat = np.asarray(pos, dtype=np.float64), np.asarray(quat, dtype=np.float64)
    table = pack_shapes(shapes, device=device)
    out = launch_scratch(device, table, False, si, sj, pos, quat)
    vol, cen, svec = out["vol"], out["cen"], out["svec"]
    t_small, remap = small_table(device, shapes, table)
    both = (remap[si] >= 0) & (remap[sj] >= 0)
    if both.any():
        o2 = launch_scratch(device, t_small, True, remap[si[both]], remap[sj[both]], pos[both], quat[both])
        vol[both], cen[both], svec[both] = o2["vol"], o2["cen"], o2["svec"]
    return vol, cen, svec


def run_walls(device, shapes, si, normals, offsets):
    """V, centroid and S of shape si[k] against the half-space ``normals[k] . x <= offsets[k]`` (small shapes with
    the small layout, as run_pairs)."""
    si = np.asarray(si)
    normals, offsets = np.asarray(normals, dtype=np.float64), np.asarray(offsets, dtype=np.float64)
    table = pack_shapes(shapes, device=device)
    out = launch_scratch(device, table, False, si, plane_n=normals, plane_d=offsets)
    vol, cen, svec = out["wall_vol"], out["wall_cen"], out["wall_svec"]
    t_small, remap = small_table(device, shapes, table)
    sm = remap[si] >= 0
    if sm.any():
        o2 = launch_scratch(device, t_small, True, remap[si[sm]], plane_n=normals[sm], plane_d=offsets[sm])
        vol[sm], cen[sm], svec[sm] = o2["wall_vol"], o2["wall_cen"], o2["wall_svec"]
    return vol, cen, svec


@pytest.fixture(scope="module")
def pairs():
    """N_PAIRS random pairs (shape i at the origin, j at a random pose in i's frame) and their references."""
    rng = np.random.default_rng(20240611)
    shapes = [random_shape(rng) for _ in range(2 * N_PAIRS)]
    si = np.arange(0, 2 * N_PAIRS, 2)
    sj = si + 1
    rots = Rotation.random(N_PAIRS, random_state=7)
    d = rng.normal(size=(N_PAIRS, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    reach = np.array([shapes[a].bounding_radius + shapes[b].bounding_radius for a, b in zip(si, sj)])
    pos = d * (rng.uniform(0.0, 0.8, N_PAIRS) * reach)[:, None]
    ref = []
    for k in range(N_PAIRS):
        a, b = shapes[si[k]], shapes[sj[k]]
        nb, db = planes_in(b, rots[k].as_matrix(), pos[k])
        ref.append(reference_overlap(a.face_normals, a.face_offsets, nb, db))
    vs = np.array([min(shapes[a].volume, shapes[b].volume) for a, b in zip(si, sj)])
    return {"shapes": shapes, "si": si, "sj": sj, "pos": pos, "rots": rots, "quat": rots.as_quat(), "vs": vs,
            "ref_v": np.array([r[0] for r in ref]), "ref_c": np.array([r[1] for r in ref]),
            "ref_sa": np.array([r[2] for r in ref]), "ref_sb": np.array([r[3] for r in ref])}


# ---------------------------------------------------------------------------------------------------------------
# against the reference


def test_random_pairs_match_scipy(device, pairs):
    p = pairs
    vol, cen, svec = run_pairs(device, p["shapes"], p["si"], p["sj"], p["pos"], p["quat"])
    vs, ls, as_ = p["vs"], p["vs"] ** (1 / 3), p["vs"] ** (2 / 3)
    touching = p["ref_v"] > 0.0
    assert len(vol) >= 500 and touching.sum() >= 300 and (~touching).sum() >= 50
    assert np.all(np.isfinite(vol))
    np.testing.assert_array_less(np.abs(vol - p["ref_v"]) / vs, TOL)
    np.testing.assert_array_less(np.linalg.norm(svec - p["ref_sa"], axis=1) / as_, TOL)
    both = touching & (vol > 0.0)
    grow = np.maximum(1.0, 1e-6 * vs[both] / np.maximum(p["ref_v"][both], 1e-300))
    np.testing.assert_array_less(np.linalg.norm(cen[both] - p["ref_c"][both], axis=1) / (ls[both] * grow), TOL)
    # no contact: all zeros
    assert np.all(vol[~touching] == 0.0) or np.all(vol[~touching] < TOL * vs[~touching])
    assert np.all(np.linalg.norm(svec[vol == 0.0], axis=1) == 0.0)


def test_vector_area_identities(device, pairs):
    """S on i's faces = -(the sum over j's faces): against the reference's j-side sum, and by the routine itself
    with the roles swapped (S on j's faces, turned into i's frame). V and the centroid do not depend on the order."""
    p = pairs
    vol, cen, svec = run_pairs(device, p["shapes"], p["si"], p["sj"], p["pos"], p["quat"])
    as_ = p["vs"] ** (2 / 3)
    np.testing.assert_array_less(np.linalg.norm(svec + p["ref_sb"], axis=1) / as_, TOL)
    inv = p["rots"].inv()
    pos_ji = -inv.apply(p["pos"])  # i's centroid in j's frame
    vol2, cen2, svec2 = run_pairs(device, p["shapes"], p["sj"], p["si"], pos_ji, inv.as_quat())
    np.testing.assert_array_less(np.abs(vol2 - vol) / p["vs"], TOL)
    s_back = p["rots"].apply(svec2)  # j frame -> i frame
    np.testing.assert_array_less(np.linalg.norm(svec + s_back, axis=1) / as_, TOL)
    on = (vol > 1e-6 * p["vs"]) & (vol2 > 0)
    c_back = p["rots"][on].apply(cen2[on]) + p["pos"][on]
    np.testing.assert_array_less(np.linalg.norm(cen[on] - c_back, axis=1) / p["vs"][on] ** (1 / 3), TOL)


def test_vector_area_is_gradient_of_volume(device, pairs):
    """S = dV/dt_i = -dV/dt_j: central differences of V under translations of j (in i's frame).

    V is piecewise cubic and C^1 in the translation; with h = 1e-6 L the truncation error is O(h^2) away from
    the (measure-zero) places where a vertex crosses a face, and rounding is about 1e-16 L^3 / h = 1e-10 L^2."""
    p = pairs
    vol, _, svec = run_pairs(device, p["shapes"], p["si"], p["sj"], p["pos"], p["quat"])
    idx = np.where(vol > 1e-3 * p["vs"])[0][:80]
    assert len(idx) >= 50
    h = 1e-6 * p["vs"][idx] ** (1 / 3)
    n = len(idx)
    shifts = np.concatenate([np.eye(3), -np.eye(3)])
    pos = (p["pos"][idx][:, None, :] + h[:, None, None] * shifts[None]).reshape(-1, 3)
    v, _, _ = run_pairs(device, p["shapes"], np.repeat(p["si"][idx], 6), np.repeat(p["sj"][idx], 6), pos,
                        np.repeat(p["quat"][idx], 6, axis=0))
    v = v.reshape(n, 6)
    grad_j = (v[:, :3] - v[:, 3:]) / (2.0 * h[:, None])
    err = np.linalg.norm(svec[idx] + grad_j, axis=1) / p["vs"][idx] ** (2 / 3)
    np.testing.assert_array_less(err, 1e-6)


# ---------------------------------------------------------------------------------------------------------------
# analytic cases (the paper's 1 cm cubes), through the Python API in world coordinates

L = 0.01
D = 4e-4  # overlap depth
CUBE = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]) * L


def _rot(axis: str, deg: float) -> np.ndarray:
    return Rotation.from_euler(axis, deg, degrees=True).as_matrix()


def test_face_to_face(device):
    """Aligned cubes, j on top of i with overlap d: V = A d, A = L^2, normal +y, centroid at the middle of the
    overlap slab. The shared side faces (coplanar) cancel in S."""
    r = polyhedron_overlap(CUBE, CUBE + [0.0, L - D, 0.0], device=device)
    assert r.volume == pytest.approx(L * L * D, rel=1e-12)
    np.testing.assert_allclose(r.vector_area, [0.0, L * L, 0.0], atol=1e-12 * L * L)
    assert r.area == pytest.approx(L * L, rel=1e-12)
    np.testing.assert_allclose(r.normal, [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(r.centroid, [0.0, L / 2 - D / 2, 0.0], atol=1e-12 * L)


def test_face_to_face_shifted_quarter(device):
    """Top cube shifted by L/4 (the paper's overhang stack): the face part of S is 0.75 L^2; i's side face at
    x = +L/2 adds the strip d L along +x, so A = sqrt((0.75 L^2)^2 + (d L)^2) = 0.75 L^2 (1 + O((d/L)^2))."""
    r = polyhedron_overlap(CUBE, CUBE + [0.25 * L, L - D, 0.0], device=device)
    assert r.volume == pytest.approx(0.75 * L * L * D, rel=1e-12)
    np.testing.assert_allclose(r.vector_area, [D * L, 0.75 * L * L, 0.0], atol=1e-12 * L * L)
    assert r.area == pytest.approx(0.75 * L * L, rel=(D / L) ** 2)
    np.testing.assert_allclose(r.centroid, [0.125 * L, L / 2 - D / 2, 0.0], atol=1e-12 * L)


def test_edge_on_face(device):
    """j turned 45 deg about z, its lower edge (along z, length L) pressed d into i's top face: P is a
    triangular prism of cross-section d^2, V = d^2 L, S = 2 d L along +y (its end triangles cancel), centroid
    d/3 below the face."""
    cj = [0.0, L / 2 - D + L / np.sqrt(2.0), 0.0]
    r = polyhedron_overlap(CUBE, CUBE @ _rot("z", 45).T + cj, device=device)
    assert r.volume == pytest.approx(D * D * L, rel=1e-11)
    np.testing.assert_allclose(r.vector_area, [0.0, 2.0 * D * L, 0.0], atol=1e-11 * D * L)
    np.testing.assert_allclose(r.centroid, [0.0, L / 2 - D / 3, 0.0], atol=1e-11 * L)


def test_vertex_on_face(device):
    """j's body diagonal vertical, a vertex pressed d into i's top face: P is the cube's corner cut at depth d,
    legs sqrt(3) d: V = (sqrt(3)/2) d^3, S = (3 sqrt(3)/2) d^2 along +y, centroid d/4 below the face."""
    rv = Rotation.align_vectors([[0.0, 1.0, 0.0]], [[1.0, 1.0, 1.0]])[0].as_matrix()
    cj = np.array([0.1 * L, L / 2 - D + np.sqrt(3.0) / 2.0 * L, -0.05 * L])
    r = polyhedron_overlap(CUBE, CUBE @ rv.T + cj, device=device)
    assert r.volume == pytest.approx(np.sqrt(3.0) / 2.0 * D**3, rel=1e-10)
    np.testing.assert_allclose(r.vector_area, [0.0, 1.5 * np.sqrt(3.0) * D * D, 0.0], atol=1e-10 * D * D)
    np.testing.assert_allclose(r.centroid, [0.1 * L, L / 2 - D / 4, -0.05 * L], atol=1e-11 * L)


def test_edge_across_edge(device):
    """i turned 45 deg about z (a ridge along z on top), j turned 45 deg about x (a ridge along x below), the
    ridges crossing with overlap d: V = 2/3 d^3, S = 2 d^2 along +y, centroid halfway down."""
    h = L / np.sqrt(2.0)
    r = polyhedron_overlap(CUBE @ _rot("z", 45).T, CUBE @ _rot("x", 45).T + [0.0, 2.0 * h - D, 0.0],
                           device=device)
    assert r.volume == pytest.approx(2.0 / 3.0 * D**3, rel=1e-10)
    np.testing.assert_allclose(r.vector_area, [0.0, 2.0 * D * D, 0.0], atol=1e-10 * D * D)
    np.testing.assert_allclose(r.centroid, [0.0, h - D / 2, 0.0], atol=1e-11 * L)


def test_degenerate_cases(device):
    zero = np.zeros(3)
    # face on face at distance 0, and apart: no contact
    for gap in (0.0, 1e-4 * L):
        r = polyhedron_overlap(CUBE, CUBE + [0.3 * L, L + gap, 0.1 * L], device=device)
        assert r.volume == 0.0 and r.area == 0.0
        np.testing.assert_array_equal(r.normal, zero)
    # edge against edge with a gap: no face normal separates them, the clipping gives zero
    h = L / np.sqrt(2.0)
    r = polyhedron_overlap(CUBE @ _rot("z", 45).T, CUBE @ _rot("x", 45).T + [0.0, 2.0 * h + 1e-4 * L, 0.0],
                           device=device)
    assert r.volume == 0.0 and r.area == 0.0
    # coincident cubes: P = the cube, every face shared and counted once: V = L^3, S = 0
    r = polyhedron_overlap(CUBE, CUBE.copy(), device=device)
    assert r.volume == pytest.approx(L**3, rel=1e-12)
    assert r.area <= 1e-12 * L * L
    # a small cube inside a big one: P = the small cube, no face of i takes part: S = 0
    r = polyhedron_overlap(3.0 * CUBE, 0.5 * CUBE + [0.2 * L, -0.3 * L, 0.1 * L], device=device)
    assert r.volume == pytest.approx((0.5 * L) ** 3, rel=1e-12)
    assert r.area == 0.0
    # the big one inside-out: S on the small cube's faces sums to zero too
    r = polyhedron_overlap(0.5 * CUBE, 3.0 * CUBE, device=device)
    assert r.volume == pytest.approx((0.5 * L) ** 3, rel=1e-12)
    assert r.area <= 1e-12 * L * L


def test_python_api_world_frame(device):
    """The world-frame API does not depend on where the pair sits or how it is turned."""
    rng = np.random.default_rng(2)
    a = rng.normal(size=(12, 3)) * L
    b = rng.normal(size=(9, 3)) * L + [0.8 * L, 0.5 * L, 0.0]
    r0 = polyhedron_overlap(a, b, device=device)
    assert r0.volume > 0.0
    rot = Rotation.random(random_state=4).as_matrix()
    shift = np.array([1.0, -2.0, 0.5])
    r1 = polyhedron_overlap(a @ rot.T + shift, b @ rot.T + shift, device=device)
    assert r1.volume == pytest.approx(r0.volume, rel=1e-11)
    np.testing.assert_allclose(r1.centroid, rot @ r0.centroid + shift, atol=1e-11 * L)
    np.testing.assert_allclose(r1.vector_area, rot @ r0.vector_area, atol=1e-11 * L * L)
    np.testing.assert_allclose(r1.normal, rot @ r0.normal, atol=1e-10)
    assert r0.area == pytest.approx(np.linalg.norm(r0.vector_area), rel=1e-14)


# ---------------------------------------------------------------------------------------------------------------
# polyhedron - half-space (walls)


def test_halfspace_analytic(device):
    # a cube resting on the floor y = 0, sunk by d: V = L^2 d, S = -L^2 n (into the wall), centroid d/2 down
    r = polyhedron_halfspace_overlap(CUBE + [0.0, L / 2 - D, 0.0], [0.0, 1.0, 0.0], 0.0, device=device)
    assert r.volume == pytest.approx(L * L * D, rel=1e-12)
    np.testing.assert_allclose(r.vector_area, [0.0, -L * L, 0.0], atol=1e-12 * L * L)
    np.testing.assert_allclose(r.centroid, [0.0, -D / 2, 0.0], atol=1e-12 * L)
    # edge first (45 deg about z): V = d^2 L, S = -2 d L n
    r = polyhedron_halfspace_overlap(CUBE @ _rot("z", 45).T + [0.0, L / np.sqrt(2.0) - D, 0.0],
                                     [0.0, 1.0, 0.0], 0.0, device=device)
    assert r.volume == pytest.approx(D * D * L, rel=1e-11)
    np.testing.assert_allclose(r.vector_area, [0.0, -2.0 * D * L, 0.0], atol=1e-11 * D * L)
    # wholly inside the wall, its top face on the wall's surface: P = the cube, S = 0 (that face counts for i)
    r = polyhedron_halfspace_overlap(CUBE + [0.0, -L / 2, 0.0], [0.0, 1.0, 0.0], 0.0, device=device)
    assert r.volume == pytest.approx(L**3, rel=1e-12)
    assert r.area <= 1e-12 * L * L
    # above the wall, or just touching it: nothing
    for lift in (0.0, 1e-5):
        r = polyhedron_halfspace_overlap(CUBE + [0.0, L / 2 + lift, 0.0], [0.0, 1.0, 0.0], 0.0, device=device)
        assert r.volume == 0.0 and r.area == 0.0


def test_halfspace_random_against_scipy(device):
    rng = np.random.default_rng(9)
    n = 120
    shapes = [random_shape(rng) for _ in range(n)]
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    offsets = np.array([rng.uniform(-1.0, 1.0) * s.bounding_radius for s in shapes])
    vol, cen, svec = run_walls(device, shapes, np.arange(n), normals, offsets)
    touching = 0
    for k, s in enumerate(shapes):
        rv, rc, rs, rwall = reference_overlap(s.face_normals, s.face_offsets, normals[k:k + 1], offsets[k:k + 1])
        vs = s.volume
        assert abs(vol[k] - rv) <= TOL * vs
        assert np.linalg.norm(svec[k] - rs) <= TOL * vs ** (2 / 3)
        if rv > 1e-6 * vs:
            touching += 1
            assert np.linalg.norm(cen[k] - rc) <= TOL * vs ** (1 / 3)
            # S = -A n: the wall's face of P is the section, and S + A_wall n = 0
            np.testing.assert_allclose(svec[k], -rwall, atol=TOL * vs ** (2 / 3))
            if rv < (1.0 - 1e-6) * vs:  # not wholly inside the wall (then S = 0)
                assert np.dot(svec[k], normals[k]) < 0.0
    assert touching >= 50


# ---------------------------------------------------------------------------------------------------------------
# one scratch per thread, reused over several pairs and walls (as the contact kernel does), in both layouts


@pytest.mark.parametrize("small", [False, True], ids=["general", "small"])
def test_scratch_variants_agree(device, pairs, small):
    """8 pairs a thread, each followed by a wall, on one scratch: the same results as one pair a thread on the
    general layout (bit for bit), and the walls as polyhedron_halfspace_overlap. The small layout runs the pairs
    of two small shapes, on a table of the small shapes."""
    p = pairs
    n = 480
    per = 8
    si, sj, pos, quat = p["si"][:n], p["sj"][:n], p["pos"][:n], p["quat"][:n]
    rng = np.random.default_rng(1)
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    offsets = rng.uniform(-0.8, 0.8, n)
    full = pack_shapes(p["shapes"], device=device)
    ref = launch_scratch(device, full, False, si, sj, pos, quat)
    vol0, cen0, svec0 = ref["vol"], ref["cen"], ref["svec"]
    if small:
        table, remap = small_table(device, p["shapes"], full)
        k = np.flatnonzero((remap[si] >= 0) & (remap[sj] >= 0))
        k = k[:len(k) // per * per]
        assert len(k) >= 100
        sel_si, sel_sj = remap[si[k]], remap[sj[k]]
    else:
        table = full
        k = np.arange(n)
        sel_si, sel_sj = si, sj
    out = launch_scratch(device, table, small, sel_si, sel_sj, pos[k], quat[k], normals[k], offsets[k], per=per)
    np.testing.assert_array_equal(out["vol"], vol0[k])
    np.testing.assert_array_equal(out["cen"], cen0[k])
    np.testing.assert_array_equal(out["svec"], svec0[k])
    wall0 = np.array([polyhedron_halfspace_overlap(
        p["shapes"][si[q]].vertices, normals[q], offsets[q], device=device).volume for q in k[::40]])
    np.testing.assert_allclose(out["wall_vol"][::40], wall0, rtol=1e-12, atol=1e-15)
