"""Thread scaling: the settled sphere beds (``benchmarks/bed.py``) and the 2,000-cube bed (``benchmarks/cubes.py``)
at 1 and 2 (``--threads``) threads, same run, alternating round by round, medians reported; with ``--peers``
LIGGGHTS 3.8 on as many MPI ranks as tracdem has threads (``mpirun -np T``), alternating too.

    python benchmarks/threads.py [--sizes 8000,64000] [--cubes 2000] [--threads 1,2] [--rounds 5] [--peers]

The JSON (``benchmarks/results/threads.json``) holds every round. Each round is a fresh simulation of the cached
bed (at rest, zero history), 20 warm-up steps, then the timed steps; a round's rate is particle-steps per second
of wall time. The speed-up at T threads is rate(T) / rate(1) of the same size, median over rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def _sphere_round(rec, steps: int, threads: int):
    import bed
    import run as sphere_run
    from tracdem import Simulation

    return sphere_run.timed_round(lambda: Simulation(bed.make_scene(rec["positions"], rec["length"]), dt=bed.DT,
                                                     skin=bed.SKIN, threads=threads),
                                  rec["positions"].shape[0], steps)[0]


def _cube_round(rec, steps: int, threads: int):
    import cubes
    import run as sphere_run
    from tracdem import Simulation

    return sphere_run.timed_round(lambda: Simulation(cubes.make_scene(rec["positions"], rec["orientations"],
                                                                      rec["length"]), dt=rec["dt"], threads=threads),
                                  rec["positions"].shape[0], steps)[0]


def _liggghts_round(rec, steps: int, ranks: int):
    import liggghts

    return liggghts.run_liggghts(rec, steps, ranks=ranks, keep=False,
                                 work=HERE / "work" / f"bed_{rec['positions'].shape[0]}_np{ranks}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="8000,64000")
    ap.add_argument("--cubes", type=int, default=2000, help="cube bed size (0: none)")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=None, help="timed steps a round (default 2e6/N, at least 100)")
    ap.add_argument("--peers", action="store_true", help="LIGGGHTS on as many MPI ranks (sphere beds)")
    ap.add_argument("--json", default=str(HERE / "results" / "threads.json"))
    a = ap.parse_args(argv)
    import warp as wp

    wp.config.quiet = True
    import bed
    import cubes

    counts = [int(x) for x in a.threads.split(",")]
    cases = [("spheres", int(n)) for n in a.sizes.split(",") if n] + ([("cubes", a.cubes)] if a.cubes else [])
    out = {"host": platform.node(), "cores": len(os.sched_getaffinity(0)), "cases": []}
    try:
        out["cpu"] = next(ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    for kind, n in cases:
        rec = bed.load_bed(n) if kind == "spheres" else cubes.load_bed(n)
        steps = a.steps or max(100, int((2e6 if kind == "spheres" else 1e5) / n))
        rounds: dict[str, list] = {}
        for r in range(a.rounds):
            order = counts if r % 2 == 0 else counts[::-1]
            for t in order:
                f = _sphere_round if kind == "spheres" else _cube_round
                rounds.setdefault(f"tracdem_T{t}", []).append(f(rec, steps, t))
                if a.peers and kind == "spheres":
                    rounds.setdefault(f"liggghts_np{t}", []).append(_liggghts_round(rec, steps, t))
        med = {k: statistics.median(x["particle_steps_per_s"] for x in v) for k, v in rounds.items()}
        case = {"kind": kind, "n": n, "steps": steps, "median_particle_steps_per_s": med, "rounds": rounds}
        base = med[f"tracdem_T{counts[0]}"]
        case["speedup"] = {f"T{t}": med[f"tracdem_T{t}"] / base for t in counts}
        if a.peers and kind == "spheres":
            case["tracdem_over_liggghts"] = {f"T{t}": med[f"tracdem_T{t}"] / med[f"liggghts_np{t}"] for t in counts}
        out["cases"].append(case)
        print(f"{kind} {n}: " + ", ".join(f"{k} {v:.3g} p-s/s" for k, v in med.items())
              + "; speed-up " + ", ".join(f"{k} {v:.2f}x" for k, v in case["speedup"].items())
              + ("; tracdem/LIGGGHTS " + ", ".join(f"{k} {v:.2f}" for k, v in case["tracdem_over_liggghts"].items())
                 if "tracdem_over_liggghts" in case else ""), flush=True)
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(out, indent=1, default=float))
    print(f"written {a.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
