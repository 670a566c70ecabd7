"""The paper's large case (2,000 cubes in the slide box) against the time step: same result, less wall time?

    python benchmarks/large_dt.py [--steps-per-contact 100,50,40,32] [--seeds 0,1,2,3,4] [--full] [--end T]
                                  [--out benchmarks/results/large-dt.json] [--work benchmarks/work/large-dt]

The project may use a larger stable step than the paper's, or choose one where the paper states none, where it
shows the same result (docs/reproduction.md, "The paper's scenarios"); the paper gives no time step for the slide
box. ``dt = "auto"`` is T_c / 100 of the stiffest possible contact (two faces pressed flat, with the tangential
spring turning the cube; tracdem.integrate.timestep), chosen for the restitution of isolated impacts to 1-2 %; the
explicit-step limit is T_c / 8. This study runs the case at dt = T_c / n for each n of ``--steps-per-contact`` and
each seed of ``--seeds`` (the seed draws the inlet's positions and orientations, so seeds measure how much the
result moves from one pouring to the next: the flow is chaotic, and contact-by-contact agreement cannot be asked of
any two runs). By default the reduced (``--quick``) variant of ``tracdem reproduce large-network`` (300 cubes,
schedule x 0.25, 1.25 s); ``--full`` runs the scenario as it is (about 30-65 min per run on one core). ``--end T``
runs on to T s (the quick variant ends 0.25 s after its last insertion, still settling; ``--end 2.0`` gives it the
full case's second of rest after the last insertion).

For each run, at the last frame: the claim measures of ``tracdem.reproduce.slidebox.check_large`` (Jaccard and
Spearman of force against traction, distances of the top-10 % force and traction contacts from the bottom-right
corner, their depth below the free surface, face-face against other tractions, shares of edge/vertex contacts),
and bulk quantities that the time step could move: particle-particle contacts per particle, the kinds
histogram, the mean and 90th percentile of the contact force, area, traction and depth V/A, the sum of the
vertical wall force over the weight (1 at rest), the kinetic energy; and the wall time and particle-steps per
second. The table gives, per quantity, the mean and spread over the seeds of each dt, and whether the
claims hold in every run. Results (JSON) include every run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

BULK = ("pp_contacts_per_particle", "wall_force_over_weight", "kinetic_energy", "mean_force", "p90_force",
        "mean_area", "mean_traction", "p90_traction", "mean_depth", "face_face_fraction")
CLAIMS = ("jaccard", "spearman", "corner_ratio_force", "corner_traction_minus_force", "depth_traction_minus_force",
          "face_face_traction", "other_traction", "top_traction_non_face", "all_non_face")


def bulk_measures(frame, gravity: float) -> dict:
    from tracdem.analysis.quantities import contact_values

    c = frame.contacts
    p = frame.particles
    j = np.asarray(c.j)
    pp = j >= 0
    n = len(p.id)
    f = contact_values(frame, "force")
    t = contact_values(frame, "traction")
    area = np.asarray(c.area, float)
    depth = np.asarray(c.depth, float)
    kind = np.asarray(c.kind)
    force = np.asarray(c.force, float).reshape(-1, 3)
    weight = float(np.sum(np.asarray(p.mass, float))) * gravity
    # the contact force is the force on j from i; for walls (j < 0) the particle is i: the wall pushes it by -F
    wall_up = float(-np.sum(force[~pp, 1])) if (~pp).any() else 0.0
    v = np.asarray(p.velocity, float)
    kinds, counts = np.unique(kind[pp], return_counts=True)
    return {
        "n_particles": n,
        "pp_contacts_per_particle": 2.0 * float(pp.sum()) / n,
        "wall_contacts": int((~pp).sum()),
        "wall_force_over_weight": wall_up / weight,
        "kinetic_energy": 0.5 * float(np.sum(np.asarray(p.mass, float) * np.sum(v * v, axis=1))),
        "mean_force": float(f[pp].mean()), "p90_force": float(np.percentile(f[pp], 90)),
        "mean_area": float(area[pp].mean()),
        "mean_traction": float(np.nanmean(t[pp])), "p90_traction": float(np.nanpercentile(t[pp], 90)),
        "mean_depth": float(depth[pp].mean()),
        "face_face_fraction": float(np.mean(kind[pp] == 2)),
        "pair_kinds": {int(k): int(m) for k, m in zip(kinds, counts)},
    }


def one_run(spc: float, seed: int, full: bool, work: Path, end: float | None = None) -> dict:
    from tracdem.integrate.timestep import AUTO_STEPS_PER_CONTACT, time_step_limits
    from tracdem.io.results import open_results
    from tracdem.reproduce import slidebox
    from tracdem.reproduce.runner import load_variant, network_measures, run_scenario, scenario_path

    path = scenario_path("large-network")
    base = load_variant(path, None if full else slidebox._large_quick)
    auto, limit, _ = time_step_limits(base.scene)
    t_c = AUTO_STEPS_PER_CONTACT * auto
    dt = t_c / spc

    def modify(data: dict) -> None:
        if not full:
            slidebox._large_quick(data)
        data["simulation"]["dt"] = dt
        data["simulation"]["seed"] = seed
        if end is not None:
            data["simulation"]["end_time"] = end

    out = work / f"{'full' if full else 'quick'}{'' if end is None else f'-end{end:g}'}-n{spc:g}-s{seed}"
    t0 = time.process_time()
    info = run_scenario(path, out, modify=modify, note=f"dt = T_c / {spc:g}, seed {seed} (benchmarks/large_dt.py)")
    cpu = time.process_time() - t0
    with open_results(info["out_dir"]) as res:
        fr = res.frame(-1)
        m = network_measures(fr, corner=slidebox.CORNER)
        b = bulk_measures(fr, 9.81)
        checks = slidebox.check_large(
            m | {"counts": [len(res.frame(k).particles) for k in _count_frames(res, full)]}, not full)
    d_all = m.get("corner_distance_all", math.nan)
    rec = {
        "steps_per_contact": spc, "seed": seed, "end_time": end, "dt": dt, "t_c": t_c, "dt_limit": limit, "full": full,
        "steps": info["steps"], "wall_time_s": info["wall_time"], "cpu_time_s": cpu,
        "claims_hold": sum(bool(c.holds) for c in checks if c.holds is not None),
        "claims_checked": sum(1 for c in checks if c.holds is not None),
        "failed": [c.name for c in checks if c.holds is False],
        "jaccard": m.get("jaccard"), "spearman": m.get("spearman"),
        "corner_ratio_force": m.get("corner_distance_top_force", math.nan) / d_all if d_all else math.nan,
        "corner_traction_minus_force": m.get("corner_distance_top_traction", math.nan)
        - m.get("corner_distance_top_force", math.nan),
        "depth_traction_minus_force": m.get("surface_depth_top_traction", math.nan)
        - m.get("surface_depth_top_force", math.nan),
        "face_face_traction": m.get("face_face_traction"), "other_traction": m.get("other_traction"),
        "top_traction_non_face": m.get("top_traction_non_face"), "all_non_face": m.get("all_non_face"),
        "network": m,
    } | b
    return rec


def _count_frames(res, full: bool) -> list[int]:
    from tracdem.analysis.commands import select_frames
    from tracdem.reproduce import slidebox

    scale = 1.0 if full else slidebox.QUICK_TIME_SCALE
    return select_frames(res.times, [scale * t for t in slidebox.PAPER_TIMES])


def summary(runs: list[dict]) -> list[str]:
    keys = BULK + CLAIMS
    spcs = sorted({r["steps_per_contact"] for r in runs}, reverse=True)
    head = f"{'quantity':32s}" + "".join(f"{'T_c/' + format(s, 'g'):>22s}" for s in spcs)
    lines = [head]
    for key in ("wall_time_s",) + keys:
        row = f"{key:32s}"
        for s in spcs:
            vals = np.array([float(r[key]) for r in runs if r["steps_per_contact"] == s and r[key] is not None])
            if vals.size == 0:
                row += f"{'-':>22s}"
            elif vals.size == 1:
                row += f"{vals[0]:>22.4g}"
            else:
                row += f"{vals.mean():>12.4g} +- {vals.std(ddof=1):<7.2g}"
        lines.append(row)
    row = f"{'claims holding (all runs)':32s}"
    for s in spcs:
        rs = [r for r in runs if r["steps_per_contact"] == s]
        row += "  " + f"{' '.join(str(r['claims_hold']) for r in rs) + ' of ' + str(rs[0]['claims_checked']):>20s}"
    lines.append(row)
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="the large slide-box case against the time step")
    ap.add_argument("--steps-per-contact", default="100,50,40,32")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--end", type=float, default=None, help="end time (s) instead of the scenario's")
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--out", default=str(HERE / "results" / "large-dt.json"))
    ap.add_argument("--work", default=str(HERE / "work" / "large-dt"))
    a = ap.parse_args(argv)
    import warp as wp

    wp.config.quiet = True
    spcs = [float(x) for x in a.steps_per_contact.split(",")]
    seeds = [int(x) for x in a.seeds.split(",")]
    out = Path(a.out)
    every: list[dict] = []  # all runs in the file (other settings are kept); ``runs``: those of these settings
    if out.exists():  # resume: the runs already done with the same settings are not run again
        every = json.loads(out.read_text()).get("runs", [])

    def same(r: dict) -> bool:
        return r["full"] == a.full and r.get("end_time") == a.end

    runs = [r for r in every if same(r)]
    done = {(r["steps_per_contact"], r["seed"]) for r in runs}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True, check=False).stdout.strip()
    for seed in seeds:
        for spc in spcs:
            if (spc, seed) in done:
                continue
            print(f"run: dt = T_c/{spc:g}, seed {seed}, {'full' if a.full else 'quick'}", flush=True)
            r = one_run(spc, seed, a.full, Path(a.work), a.end)
            runs.append(r)
            every.append(r)
            print(f"  {r['wall_time_s']:.0f} s wall, {r['claims_hold']}/{r['claims_checked']} claims, "
                  f"jaccard {r['jaccard']:.3f}, spearman {r['spearman']:.3f}, wall force / weight "
                  f"{r['wall_force_over_weight']:.4f}", flush=True)
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps({
                "machine": {"cpu": platform.processor() or platform.machine(), "node": platform.node(),
                            "warp": wp.__version__, "commit": commit, "load": os.getloadavg(),
                            "date": time.strftime("%Y-%m-%d %H:%M:%S")},
                "runs": every}, indent=1, default=float))
    print("\n".join(summary(runs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
