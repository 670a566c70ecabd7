"""Wall benchmarks: mesh walls against plane walls, and the wall phase of a step in a 100,000-triangle hopper.

1. ``box``: the settled sphere bed of ``benchmarks/bed.py`` (N = 8,000 by default) in its open box, the five walls
   given as five planes or as one 10-triangle mesh of the same box (two triangles per face), timed in the same
   run, alternating, ``--rounds`` rounds of ``--steps`` steps each; the ratio mesh / planes of the step time,
   median over rounds.
2. ``hopper``: ``--hopper-n`` spheres (default 10,000, radius 2 mm) poured on a lattice into the conical hopper of
   ``scenarios/meshes/hopper-fine.stl`` (99,840 triangles, outlet closed by a plane) and let settle for
   ``--settle`` s; then per step: the sphere-wall kernel (the wall rows' contacts) and, once per list rebuild, the
   wall rows' broad phase (BVH queries of ``tracdem.collide.walls``), against the whole step. The fraction
   reported is (wall kernel + broad phase per step) / step.

    python benchmarks/walls.py [--only box|hopper] [--n 8000] [--rounds 5] [--steps 400] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))


def box_mesh(length: float, top: float) -> tuple[np.ndarray, np.ndarray]:
    """The open box [0, L] x [0, top] x [0, L] (y up) as 10 triangles with normals inward."""
    v = np.array([[x, y, z] for x in (0.0, length) for y in (0.0, top) for z in (0.0, length)], float)
    quads = [(0, 4, 5, 1), (0, 1, 3, 2), (4, 6, 7, 5), (0, 2, 6, 4), (1, 5, 7, 3)]  # floor, x-, x+, z-, z+
    tri = []
    for a, b, c, d in quads:
        tri += [[a, b, c], [a, c, d]]
    tri = np.array(tri)
    n = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    inward = np.array([length / 2, top / 2, length / 2]) - v[tri].mean(axis=1)
    flip = np.einsum("ij,ij->i", n, inward) < 0
    tri[flip] = tri[flip][:, ::-1]
    return v, tri


def bench_box(n: int, rounds: int, steps: int, log=print) -> dict:
    import bed
    from tracdem import Simulation

    rec = bed.load_bed(n, log=log)
    pos, length = rec["positions"], rec["length"]
    top = float(pos[:, 1].max()) + bed.DIAMETER
    sims = {}
    for kind in ("planes", "mesh"):
        sc = bed.make_scene(pos, length)
        if kind == "mesh":
            sc.walls.clear()
            v, t = box_mesh(length, top)
            sc.add_mesh(v, triangles=t, name="box")
        sims[kind] = Simulation(sc, dt=bed.DT, skin=bed.SKIN, threads=1)
        sims[kind].step(200)  # compile, build, warm
    times = {k: [] for k in sims}
    for r in range(rounds):
        order = ("planes", "mesh") if r % 2 == 0 else ("mesh", "planes")
        for kind in order:
            t0 = time.perf_counter()
            sims[kind].step(steps)
            times[kind].append((time.perf_counter() - t0) / steps)
    ratios = [m / p for m, p in zip(times["mesh"], times["planes"])]
    out = {"n": n, "rounds": rounds, "steps": steps, "step_s_planes": statistics.median(times["planes"]),
           "step_s_mesh": statistics.median(times["mesh"]), "ratio_mesh_over_planes": statistics.median(ratios),
           "ratios": ratios}
    log(f"box, {n} spheres: planes {out['step_s_planes'] * 1e3:.3f} ms/step, 10-triangle mesh "
        f"{out['step_s_mesh'] * 1e3:.3f} ms/step, ratio {out['ratio_mesh_over_planes']:.3f} (rounds {ratios})")
    return out


def _hopper_scene(n: int, radius: float):
    from tracdem import ContactModel, Scene

    sc = Scene(gravity=(0.0, 0.0, -9.81))
    sc.add_material("bead", density=2500.0)
    model = ContactModel(k_n=2000.0, restitution=0.3, friction_static=0.5)
    sc.particle_particle = sc.particle_wall = model
    # 256 facets around: 1.4 degrees between neighbours; the cone-bin junction (30 degrees) stays an edge
    hop = sc.add_mesh(ROOT / "scenarios" / "meshes" / "hopper-fine.stl", scale=0.001, name="hopper", curvature=2.0)
    sc.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), name="gate")  # the outlet closed
    # a lattice inside the bin and the upper cone (r < R(z) - 2 r), filled bottom up
    pts = []
    s = 2.1 * radius
    z = 0.01
    while len(pts) < n:
        r_max = min(0.075, 0.015 + z * np.tan(np.radians(30.0))) - 1.5 * radius
        g = np.arange(-r_max, r_max + 1e-12, s)
        for x in g:
            for y in g:
                if x * x + y * y <= r_max * r_max and len(pts) < n:
                    pts.append((x, y, z))
        z += s
    sc.add_spheres(np.array(pts), radius, material="bead")
    return sc, hop


def bench_hopper(n: int, settle: float, steps: int, log=print) -> dict:
    """The settled state is cached in ``benchmarks/cache/hopper_N.npz`` (positions after ``settle`` s); a cached
    run starts from it at rest and lets it settle 0.02 s more."""
    from tracdem import Simulation

    radius = 0.002
    sc, hop = _hopper_scene(n, radius)
    cache = HERE / "cache" / f"hopper_{n}.npz"
    cached = cache.exists()
    if cached:
        with np.load(cache) as f:
            if f["positions"].shape == sc.positions.shape and float(f["settle"]) == settle:
                sc.positions = np.array(f["positions"])
            else:
                cached = False
    t0 = time.perf_counter()
    sim = Simulation(sc, dt=2e-5, skin=0.2 * radius, threads=1)  # the phases of a one-thread step
    setup_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.step(int(round((0.02 if cached else settle) / sim.dt)))
    settle_s = time.perf_counter() - t0
    if not cached:
        cache.parent.mkdir(parents=True, exist_ok=True)
        np.savez(cache, positions=sim.by_id("pos"), settle=settle)
    rms = float(np.sqrt(np.mean(np.sum(sim.by_id("vel") ** 2, axis=1))))
    # whole steps
    builds0 = sim.contacts.nbr.builds
    t0 = time.perf_counter()
    sim.step(steps)
    step_s = (time.perf_counter() - t0) / steps
    rebuilds = sim.contacts.nbr.builds - builds0
    # the wall kernel alone, replayed on the same arrays (its command, as recorded for the step)
    sim._compute_forces(False)  # noqa: SLF001 (a benchmark: the phases of a step)
    wall_cmd = sim.commands[("walls", False)]
    reps = max(20, steps // 5)
    t0 = time.perf_counter()
    for _ in range(reps):
        wall_cmd.launch()
    wall_kernel_s = (time.perf_counter() - t0) / reps
    sim._integrate()  # noqa: SLF001
    # the wall rows' broad phase alone (a rebuild's wall part)
    m, st, c = sim.model, sim.state, sim.contacts
    t0 = time.perf_counter()
    k = 5
    for _ in range(k):
        c.walls.build(st.pos, m.radius, st.active, m.walls, m.motion)
    broad_s = (time.perf_counter() - t0) / k
    per_step_broad = broad_s * rebuilds / steps
    frac = (wall_kernel_s + per_step_broad) / step_s
    out = {"n": n, "triangles": int(sc.walls[hop].mesh.triangles.shape[0]), "setup_s": setup_s,
           "settle_sim_s": settle, "settle_wall_s": settle_s, "rms_speed": rms, "step_s": step_s,
           "wall_kernel_s": wall_kernel_s, "wall_broad_phase_s": broad_s, "rebuilds": rebuilds,
           "steps": steps, "wall_rows": int(c.walls.rows), "wall_fraction": frac}
    log(f"hopper, {n} spheres, {out['triangles']:,} triangles: step {step_s * 1e3:.3f} ms, wall kernel "
        f"{wall_kernel_s * 1e3:.3f} ms, broad phase {broad_s * 1e3:.2f} ms x {rebuilds} rebuilds / {steps} steps, "
        f"wall phase {100 * frac:.1f} % of a step ({c.walls.rows:,} wall rows; rms speed {rms:.3g} m/s after "
        f"{settle} s settling{' (cached)' if cached else ''}, {settle_s:.0f} s)")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=("box", "hopper"))
    ap.add_argument("--n", type=int, default=8000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--hopper-n", type=int, default=10000)
    ap.add_argument("--settle", type=float, default=0.3)
    ap.add_argument("--json", default=str(HERE / "results" / "walls.json"))
    a = ap.parse_args(argv)
    import warp as wp

    wp.config.quiet = True
    out = {"host": platform.processor() or platform.machine(), "python": platform.python_version()}
    try:
        out["cpu"] = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
                          if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    if a.only in (None, "box"):
        out["box"] = bench_box(a.n, a.rounds, a.steps)
    if a.only in (None, "hopper"):
        out["hopper"] = bench_hopper(a.hopper_n, a.settle, a.steps)
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(out, indent=1))
    print(f"written {a.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
