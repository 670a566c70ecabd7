"""Overlap evaluations per second on the CPU (one core): ``overlap_polyhedra_moment_scratch``, the routine of the
contact kernel, through this benchmark's kernel ``pair_kernel`` (the scratch allocated as in
``tracdem.collide.polyhedra``: once per thread, of the small layout when every shape of the table is small, as
for the cube sets, else of the general one).

    python benchmarks/overlap_bench.py [--pairs 100000] [--repeats 7] [--seed 0]
                                       [--out benchmarks/results/overlap.json]

Pair sets (each ``--pairs`` pairs, poses in i's body frame: j's centroid ``rel_pos`` and orientation ``rel_rot``):

- ``cube_touching``: two cubes of side L = 10 mm, j uniformly randomly rotated, its centre on a random direction
  u at ``t*(u) - delta``: t*(u) is the distance along u at which the two first touch (bisection on "V > 0"
  with the kernel itself, 40 halvings, to 1e-13 m), delta uniform in [0.001 L, 0.05 L] (an approach past
  first contact of 0.01-0.5 mm; a settled bed of these cubes overlaps by about 0.005 L mean depth, a vertex
  or edge further). Every pair overlaps.
- ``hull_touching``: the same for random convex hulls of 20 vertices (8 shapes: 20 points uniform on an
  ellipsoid with semi-axes 1 : 0.85 : 0.7, all hull vertices, 36 triangular faces, scaled to the cube's volume;
  pairs of random shapes).
- ``hull_candidates``: 20-vertex hull pairs whose bounding spheres overlap, centre distance uniform in the ball
  of radius R_i + R_j (so touching and not, as they come).
- ``cube_candidates``: the same for cubes.
- ``cube_bed``: a realistic mix, the candidate pairs of the settled bed of ``benchmarks/cubes.py`` (every pair
  whose bounding spheres overlap, which is what the contact kernel hands to the overlap routine), tiled to
  ``--pairs``; needs ``benchmarks/cache/cubes_2000.npz`` (run ``cubes.py`` first; left out otherwise).
- ``cube_bed_list``: the same bed's Verlet-list pairs (centres closer than 2 R_b + skin, skin 0.2 R_b as in the
  simulation), so that the bounding-sphere test has its realistic share too (the contact kernel makes the same
  test before it calls the overlap routine).

Timing: one ``wp.launch(pair_kernel(small), dim=pairs, device="cpu")``, one pair a thread, so the scratch is zeroed
once per pair (Warp's CPU kernels run serially: one core), synchronised; ``--repeats`` launches (default 7). ns per
pair = process time of the best launch / pairs: on this shared 2-vCPU machine a launch's wall time also counts
waits for a core (CPU shares of 0.5 were seen at a load average of 3-4), and a busy sibling vCPU slows even its
process time by up to 30-50 %, so the best launch is the kernel's own cost; the median in process time and the
median wall time are reported beside it, with the CPU share (process time / wall time) and the load average. Each
set's touching and non-touching pairs are also timed apart (ns per touching pair, ns per rejected pair; subsets
tiled to at least 10,000 pairs).

Share rejected early: the kernel returns no contact (V = 0) at one of three stages; the benchmark classifies
every pair on the host (numpy, the same face tests as the kernel) to report what share stops where:
``bounding_sphere`` (|rel_pos| >= R_i + R_j: before any set-up), ``face_axis`` (a face plane of either body
separates them: the kernel's separating-axis pass over face normals, before any clipping) and ``late`` (no face
axis separates them, e.g. edge against edge: found by the box or cull tests after the slab, or by clipping). A sample
of each touching set is checked against an independent volume (scipy: half-space intersection of the two
hulls, then its convex hull's volume).
"""

# (no ``from __future__ import annotations``: pair_kernel defines its kernel after its imports, inside the
# function, and Warp needs the annotations as objects)
import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

SIDE = 0.010  # m
HULL_VERTICES = 20
HULL_SHAPES = 8
HULL_AXES = (1.0, 0.85, 0.7)
DELTA_RANGE = (0.001, 0.05)  # approach past first contact, in units of L (cubes) or the volume-equivalent side
BISECTIONS = 40
CHECK_SAMPLE = 200
# pairs a thread in the shared-scratch timing: the mean row of the half Verlet list in the settled cube bed
# (cube_bed_list: 14.0 pairs per particle with both partners counted, so 7 a row; the walls come on top)
PER_PARTICLE = 7


def log(msg: str) -> None:
    print(msg, flush=True)


# ---- shapes and poses ------------------------------------------------------------------------------------------
def hull_shapes(rng, count: int = HULL_SHAPES):
    from tracdem.shapes import ConvexPolyhedron

    out = []
    while len(out) < count:
        p = rng.normal(size=(HULL_VERTICES, 3))
        p /= np.linalg.norm(p, axis=1)[:, None]
        p *= np.asarray(HULL_AXES)
        s = ConvexPolyhedron.from_vertices(p)
        if s.n_vertices != HULL_VERTICES:
            continue
        scale = (SIDE**3 / s.volume) ** (1.0 / 3.0)
        out.append(ConvexPolyhedron.from_vertices(p * scale))
    return out


def random_quaternions(rng, m: int) -> np.ndarray:
    """Uniformly random rotations (Shoemake), (m, 4) as (x, y, z, w)."""
    u1, u2, u3 = rng.random((3, m))
    return np.stack([np.sqrt(1 - u1) * np.sin(2 * np.pi * u2), np.sqrt(1 - u1) * np.cos(2 * np.pi * u2),
                     np.sqrt(u1) * np.sin(2 * np.pi * u3), np.sqrt(u1) * np.cos(2 * np.pi * u3)], axis=1)


def random_directions(rng, m: int) -> np.ndarray:
    u = rng.normal(size=(m, 3))
    return u / np.linalg.norm(u, axis=1)[:, None]


_KERNELS: dict = {}


def pair_kernel(small: bool):
    """``per`` consecutive pairs a thread on one scratch, allocated as the contact kernel allocates it (once per
    thread; ``small``: every shape of the table is small), through ``overlap_polyhedra_moment_scratch``."""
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
        scratch_layout,
    )

    n_vec = SMALL_SCRATCH_VEC3 if small else SCRATCH_VEC3
    n_real = SMALL_SCRATCH_REAL if small else SCRATCH_REAL
    flag = 1 if small else 0

    @wp.kernel(module="unique", module_options={"enable_backward": False, "max_unroll": 1})
    def overlap_pairs(table: ShapeTable, shape_i: wp.array(dtype=wp.int32), shape_j: wp.array(dtype=wp.int32),
                      rel_pos: wp.array(dtype=Vec3), rel_rot: wp.array(dtype=Quat), per: int,
                      volume: wp.array(dtype=Real), centroid: wp.array(dtype=Vec3),
                      vector_area: wp.array(dtype=Vec3)):
        t = wp.tid()
        vb = wp.zeros(shape=wp.static(n_vec), dtype=Vec3)
        rb = wp.zeros(shape=wp.static(n_real), dtype=Real)
        lay = scratch_layout(wp.static(flag))
        for k in range(per):
            q = t * per + k
            v, c, s, g = overlap_polyhedra_moment_scratch(table, shape_i[q], shape_j[q], rel_pos[q], rel_rot[q],
                                                          vb, rb, lay)
            volume[q] = v
            centroid[q] = c
            vector_area[q] = s

    _KERNELS[small] = overlap_pairs
    return overlap_pairs


class Batch:
    """Device arrays for one launch of ``pair_kernel`` over m pairs."""

    def __init__(self, table, si: np.ndarray, sj: np.ndarray, pos: np.ndarray, quat: np.ndarray, per: int = 1):
        import warp as wp

        from tracdem.core.types import Quat, Real, Vec3

        self.m = len(si)
        self.per = per  # pairs a thread on one scratch (1: the scratch zeroed for every pair)
        if self.m % per:
            raise ValueError(f"{self.m} pairs do not split into threads of {per}")
        self.table = table
        self.small = bool(np.all(table.small.numpy() == 1))  # the small layout, as the simulation would choose
        self.si = wp.array(si.astype(np.int32), dtype=wp.int32, device="cpu")
        self.sj = wp.array(sj.astype(np.int32), dtype=wp.int32, device="cpu")
        self.pos = wp.array(pos, dtype=Vec3, device="cpu")
        self.quat = wp.array(quat, dtype=Quat, device="cpu")
        self.vol = wp.zeros(self.m, dtype=Real, device="cpu")
        self.cen = wp.zeros(self.m, dtype=Vec3, device="cpu")
        self.svec = wp.zeros(self.m, dtype=Vec3, device="cpu")
        self._pos_np = self.pos.numpy()  # zero-copy views on the CPU

    def set_pos(self, pos: np.ndarray) -> None:
        self._pos_np[:] = pos

    def launch(self) -> None:
        import warp as wp

        wp.launch(pair_kernel(self.small), dim=self.m // self.per, device="cpu",
                  inputs=[self.table, self.si, self.sj, self.pos, self.quat, self.per],
                  outputs=[self.vol, self.cen, self.svec])
        wp.synchronize_device("cpu")

    def volumes(self) -> np.ndarray:
        return self.vol.numpy().copy()


def touching_poses(table, radii, si, sj, quat, rng) -> tuple[np.ndarray, np.ndarray]:
    """Centres on random directions at (first-contact distance - delta); returns (rel_pos, delta)."""
    m = len(si)
    u = random_directions(rng, m)
    lo = np.zeros(m)  # overlapping (both centroids inside both bodies' hulls at distance 0)
    hi = radii[si] + radii[sj]  # bounding spheres apart
    b = Batch(table, si, sj, u * hi[:, None], quat)
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        b.set_pos(u * mid[:, None])
        b.launch()
        hit = b.volumes() > 0.0
        lo = np.where(hit, mid, lo)
        hi = np.where(hit, hi, mid)
    delta = rng.uniform(*DELTA_RANGE, size=m) * SIDE
    return u * (lo - delta)[:, None], delta


def candidate_poses(radii, si, sj, rng) -> np.ndarray:
    """Centre distance uniform in the ball of radius R_i + R_j (bounding spheres overlap)."""
    m = len(si)
    r = (radii[si] + radii[sj]) * rng.random(m) ** (1.0 / 3.0)
    return random_directions(rng, m) * r[:, None]


# ---- host classification (the kernel's rejection stages) ------------------------------------------------------
def classify(shapes, radii, si, sj, pos, quat, vol) -> dict:
    """Per pair: 0 touching (V > 0), 1 bounding spheres apart, 2 separated by a face axis, 3 apart otherwise."""
    from scipy.spatial.transform import Rotation

    m = len(si)
    stage = np.zeros(m, np.int8)
    far = np.sum(pos * pos, axis=1) >= (radii[si] + radii[sj]) ** 2
    stage[far] = 1
    rest = np.flatnonzero(~far & (vol <= 0.0))
    for a in np.unique(si[rest]):
        for b in np.unique(sj[rest]):
            k = rest[(si[rest] == a) & (sj[rest] == b)]
            if k.size == 0:
                continue
            A, B = shapes[a], shapes[b]
            rot = Rotation.from_quat(quat[k]).as_matrix()  # (m, 3, 3): j's body -> i's body
            vj = np.einsum("mab,vb->mva", rot, B.vertices) + pos[k][:, None, :]  # j's vertices in i's frame
            eps = 1e-12 * (radii[a] + radii[b])
            # i's face planes against j's vertices
            proj = np.einsum("fa,mva->mfv", A.face_normals, vj)
            sep_i = np.any(proj.min(axis=2) >= A.face_offsets[None, :] - eps, axis=1)
            # j's face planes (in i's frame) against i's vertices
            nj = np.einsum("mab,fb->mfa", rot, B.face_normals)
            dj = B.face_offsets[None, :] + np.einsum("mfa,ma->mf", nj, pos[k])
            proj = np.einsum("mfa,va->mfv", nj, A.vertices)
            sep_j = np.any(proj.min(axis=2) >= dj - eps, axis=1)
            stage[k] = np.where(sep_i | sep_j, 2, 3)
    return {"touching": float(np.mean(stage == 0)), "rejected_bounding_sphere": float(np.mean(stage == 1)),
            "rejected_face_axis": float(np.mean(stage == 2)), "rejected_late": float(np.mean(stage == 3)),
            "rejected_early": float(np.mean((stage == 1) | (stage == 2))), "_stage": stage}


def reference_volume(A, B, pos, quat) -> float:
    """Exact overlap volume by scipy (half-space intersection of the two hulls), in i's frame."""
    from scipy.spatial import ConvexHull, HalfspaceIntersection
    from scipy.spatial.transform import Rotation

    r = Rotation.from_quat(quat).as_matrix()
    nb = B.face_normals @ r.T
    db = B.face_offsets + nb @ pos
    hs = np.vstack([np.column_stack([A.face_normals, -A.face_offsets]), np.column_stack([nb, -db])])
    # an interior point: the Chebyshev centre (linear programme)
    from scipy.optimize import linprog

    norm = np.linalg.norm(hs[:, :3], axis=1)
    res = linprog(np.r_[0, 0, 0, -1.0], A_ub=np.column_stack([hs[:, :3], norm]), b_ub=-hs[:, 3],
                  bounds=[(None, None)] * 3 + [(0, None)])
    if not res.success or res.x[3] <= 1e-15:
        return 0.0
    pts = HalfspaceIntersection(hs, res.x[:3]).intersections
    return float(ConvexHull(pts).volume)


# ---- timing ----------------------------------------------------------------------------------------------------
def time_batch(b: Batch, repeats: int) -> dict:
    """``repeats`` launches timed in process time (the kernel runs on this thread: waits for a core leave it
    untouched) and in wall time. ``ns_per_pair`` is the best launch: on this shared 2-vCPU machine a busy
    sibling vCPU slows even the process time of a launch by up to 30-50 %, so the median (also reported) says
    more about the neighbours than about the kernel."""
    b.launch()  # warm
    walls, cpus = [], []
    load = os.getloadavg()[0]
    for _ in range(repeats):
        c0 = time.process_time()
        t0 = time.perf_counter()
        b.launch()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    c_best, c_med, w_med = min(cpus), float(np.median(cpus)), float(np.median(walls))
    return {"pairs": b.m, "ns_per_pair": c_best / b.m * 1e9, "ns_per_pair_median": c_med / b.m * 1e9,
            "ns_per_pair_wall": w_med / b.m * 1e9, "pairs_per_s": b.m / c_best, "cpu_s_best": c_best,
            "cpu_s_median": c_med, "wall_s_median": w_med, "cpu_share": float(np.sum(cpus) / np.sum(walls)),
            "load_average_1min": load, "load_average_1min_after": os.getloadavg()[0], "repeats": repeats}


def run_set(name: str, shapes, table, radii, si, sj, pos, quat, repeats: int, *, extra=None, check: bool,
            shared_scratch: bool = False) -> dict:
    b = Batch(table, si, sj, pos, quat)
    t = time_batch(b, repeats)
    vol = b.volumes()
    cls = classify(shapes, radii, si, sj, pos, quat, vol)
    stage = cls.pop("_stage")
    out = {"set": name, **t, **cls}
    # touching and non-touching pairs timed apart (each subset at least 10,000 pairs, tiled)
    for label, mask in (("touching", stage == 0), ("rejected", stage != 0)):
        k = np.flatnonzero(mask)
        if k.size == 0:
            continue
        k = np.resize(k, max(k.size, 10000))
        tb = time_batch(Batch(table, si[k], sj[k], pos[k], quat[k]), repeats)
        out[f"ns_per_{label}_pair"] = tb["ns_per_pair"]
    if shared_scratch:  # as the contact kernel evaluates them: a particle's pairs on one scratch, zeroed once
        k = np.resize(np.arange(len(si)), (max(len(si), 10000) // PER_PARTICLE) * PER_PARTICLE)
        tb = time_batch(Batch(table, si[k], sj[k], pos[k], quat[k], per=PER_PARTICLE), repeats)
        out["ns_per_pair_shared_scratch"] = tb["ns_per_pair"]
        out["shared_scratch_pairs_per_thread"] = PER_PARTICLE
        log(f"  {name:16s} {tb['ns_per_pair']:8.0f} ns/pair with {PER_PARTICLE} pairs a thread on one scratch "
            f"(median {tb['ns_per_pair_median']:.0f})")
    for label, code in (("face_axis", 2), ("late", 3)):
        k = np.flatnonzero(stage == code)
        if k.size >= 100:
            k = np.resize(k, max(k.size, 10000))
            out[f"ns_per_rejected_{label}_pair"] = time_batch(Batch(table, si[k], sj[k], pos[k], quat[k]),
                                                              repeats)["ns_per_pair"]
    if check:
        idx = np.flatnonzero(stage == 0)[:CHECK_SAMPLE]
        errs = []
        for k in idx:
            ref = reference_volume(shapes[si[k]], shapes[sj[k]], pos[k], quat[k])
            errs.append(abs(vol[k] - ref) / ref if ref > 0 else abs(vol[k]))
        out["check_pairs"] = len(idx)
        out["check_max_rel_volume_error"] = float(max(errs)) if errs else None
    out["mean_volume_touching_m3"] = float(np.mean(vol[stage == 0])) if np.any(stage == 0) else 0.0
    if extra:
        out.update(extra)
    msg = (f"  {name:16s} {t['ns_per_pair']:8.0f} ns/pair (median {t['ns_per_pair_median']:.0f}, wall "
           f"{t['ns_per_pair_wall']:.0f}), touching "
           f"{100 * cls['touching']:5.1f}%, rejected early {100 * cls['rejected_early']:5.1f}% "
           f"(sphere {100 * cls['rejected_bounding_sphere']:.1f}%, face axis {100 * cls['rejected_face_axis']:.1f}%)"
           f", late {100 * cls['rejected_late']:.1f}%; cpu share {t['cpu_share']:.2f}, load {t['load_average_1min']:.2f}")
    log(msg)
    return out


def bed_pairs(path: Path, m: int, skin: float = 0.0):
    """Pairs of the settled cube bed with centres closer than 2 R_b + skin (skin 0: the candidates, bounding
    spheres overlap; skin 0.2 R_b: tracdem's Verlet list), tiled to m: (si, sj, pos, quat, info)."""
    from scipy.spatial import cKDTree
    from scipy.spatial.transform import Rotation

    with np.load(path) as f:
        x = np.asarray(f["positions"], float)
        q = np.asarray(f["orientations"], float)
    r_b = 0.5 * np.sqrt(3.0) * SIDE
    pairs = np.array(sorted(cKDTree(x).query_pairs(2.0 * r_b + skin)), dtype=np.int64).reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    ri = Rotation.from_quat(q[i])
    rel = ri.inv().apply(x[j] - x[i])
    rq = (ri.inv() * Rotation.from_quat(q[j])).as_quat()
    k = np.resize(np.arange(len(i)), m)
    info = {"bed_particles": len(x), "bed_pairs": len(i), "bed_pairs_per_particle": 2.0 * len(i) / len(x),
            "pair_distance_below_m": 2.0 * r_b + skin}
    zeros = np.zeros(m, np.int32)
    return zeros, zeros, rel[k], rq[k], info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="overlap_polyhedra_moment_scratch on the CPU: ns per pair, share "
                                             "rejected early")
    ap.add_argument("--pairs", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--bed", default=str(HERE / "cache" / "cubes_2000.npz"), help="settled cube bed (cubes.py)")
    ap.add_argument("--out", default=str(HERE / "results" / "overlap.json"))
    a = ap.parse_args(argv)

    import warp as wp

    wp.config.quiet = True
    wp.init()
    import hashlib

    import run as sphere_run

    from tracdem.shapes import ConvexPolyhedron
    from tracdem.shapes import overlap as overlap_mod
    from tracdem.shapes.overlap import pack_shapes

    rng = np.random.default_rng(a.seed)
    m = a.pairs
    cube = ConvexPolyhedron.cube(SIDE)
    hulls = hull_shapes(rng)
    cube_table = pack_shapes([cube], device="cpu")
    hull_table = pack_shapes(hulls, device="cpu")
    r_cube = np.array([cube.bounding_radius])
    r_hull = np.array([h.bounding_radius for h in hulls])
    src = Path(overlap_mod.__file__).read_bytes()
    report = {"benchmark": "overlap_polyhedra_moment_scratch (pair_kernel), CPU",
              "machine": sphere_run.machine_info("cpu"),
              "overlap_py_sha256": hashlib.sha256(src).hexdigest()[:16],
              "command": " ".join(["python"] + sys.argv),
              "case": {"pairs": m, "cube_side_m": SIDE, "hull_vertices": HULL_VERTICES, "hull_shapes": HULL_SHAPES,
                       "hull_faces": [h.n_faces for h in hulls], "hull_axes": HULL_AXES,
                       "delta_range_L": DELTA_RANGE, "bisections": BISECTIONS, "repeats": a.repeats,
                       "seed": a.seed, "precision": "float64"},
              "sets": []}
    # compile and warm the kernels (the small layout for the cubes, the general one for the hulls)
    t0 = time.perf_counter()
    for table in (cube_table, hull_table):
        Batch(table, np.zeros(1), np.zeros(1), np.zeros((1, 3)), np.array([[0, 0, 0, 1.0]])).launch()
    report["kernel_load_s"] = time.perf_counter() - t0
    log(f"overlap_polyhedra_moment_scratch on the CPU, {m} pairs a set, best of {a.repeats} launches "
        f"(process time) (kernel load {report['kernel_load_s']:.1f} s)")

    # cubes
    zeros = np.zeros(m, np.int64)
    quat = random_quaternions(rng, m)
    pos, _delta = touching_poses(cube_table, r_cube, zeros, zeros, quat, rng)
    report["sets"].append(run_set("cube_touching", [cube], cube_table, r_cube, zeros, zeros, pos, quat, a.repeats,
                                  check=True, shared_scratch=True))
    quat = random_quaternions(rng, m)
    pos = candidate_poses(r_cube, zeros, zeros, rng)
    report["sets"].append(run_set("cube_candidates", [cube], cube_table, r_cube, zeros, zeros, pos, quat,
                                  a.repeats, check=False))
    # 20-vertex hulls
    si = rng.integers(0, len(hulls), m)
    sj = rng.integers(0, len(hulls), m)
    quat = random_quaternions(rng, m)
    pos, _delta = touching_poses(hull_table, r_hull, si, sj, quat, rng)
    report["sets"].append(run_set("hull_touching", hulls, hull_table, r_hull, si, sj, pos, quat, a.repeats,
                                  check=True))
    si = rng.integers(0, len(hulls), m)
    sj = rng.integers(0, len(hulls), m)
    quat = random_quaternions(rng, m)
    pos = candidate_poses(r_hull, si, sj, rng)
    report["sets"].append(run_set("hull_candidates", hulls, hull_table, r_hull, si, sj, pos, quat, a.repeats,
                                  check=False))
    # the settled bed's candidates
    bed = Path(a.bed)
    if bed.exists():
        si, sj, pos, quat, info = bed_pairs(bed, m)
        report["sets"].append(run_set("cube_bed", [cube], cube_table, r_cube, si, sj, pos, quat, a.repeats,
                                      extra=info, check=False))
        si, sj, pos, quat, info = bed_pairs(bed, m, skin=0.2 * cube.bounding_radius)
        report["sets"].append(run_set("cube_bed_list", [cube], cube_table, r_cube, si, sj, pos, quat, a.repeats,
                                      extra=info, check=False, shared_scratch=True))
    else:
        log(f"  cube_bed: left out ({bed} missing: run benchmarks/cubes.py first)")

    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    print()
    print("ns per pair: process time of the best launch (the median, and the median wall time, beside it)")
    print(f"{'set':16s} {'ns/pair':>8} {'(median)':>8} {'(wall)':>8} {'ns/touch':>9} {'ns/reject':>9} {'touching':>8} "
          f"{'early':>6} {'sphere':>6} {'face ax':>7} {'late':>6} {'vol err':>8}")
    for s in report["sets"]:
        err = s.get("check_max_rel_volume_error")
        print(f"{s['set']:16s} {s['ns_per_pair']:8.0f} {s['ns_per_pair_median']:8.0f} {s['ns_per_pair_wall']:8.0f} "
              f"{s.get('ns_per_touching_pair', float('nan')):9.0f} {s.get('ns_per_rejected_pair', float('nan')):9.0f} "
              f"{100 * s['touching']:7.1f}% {100 * s['rejected_early']:5.1f}% {100 * s['rejected_bounding_sphere']:5.1f}% "
              f"{100 * s['rejected_face_axis']:6.1f}% {100 * s['rejected_late']:5.1f}% "
              f"{('-' if err is None else f'{err:.1e}'):>8}")
    ct = next(s for s in report["sets"] if s["set"] == "cube_touching")
    for label, key in (("one pair a thread (scratch zeroed per pair)", "ns_per_pair"),
                       (f"{PER_PARTICLE} pairs a thread on one scratch (as in the contact kernel)",
                        "ns_per_pair_shared_scratch")):
        print(f"goal: under 1 us per touching cube-cube pair on one core, {label}: {ct[key]:.0f} ns, "
              f"{'met' if ct[key] < 1000 else 'NOT met'}")
    print(f"written: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
