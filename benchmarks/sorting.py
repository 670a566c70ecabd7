"""Memory order of the particles: the settled sphere bed of ``run.py`` with and without reordering by cell.

    python benchmarks/sorting.py [--n 64000] [--steps 100] [--rounds 3] [--out benchmarks/results/sorting.json]

The bed (``benchmarks/cache/bed_N.npz``, see ``bed.py``) is stored in lattice order, which is already nearly
ordered in space; particles poured from an inlet are stored in the order they arrive, scattered over the box.
Four cases, each a fresh ``Simulation`` of the same bed: lattice order and a random permutation of it (numpy
seed 0), each with ``sort_every=0`` (never reorder) and the default (reorder at the first list build, then every
1000 steps at a rebuild). Each round times ``--steps`` steps after 10 warm-up steps, in process time (Warp's CPU
kernels run on this thread); the median of the rounds is reported, as particle-steps per second, with the
contact kernel's share of memory traffic in mind: a random order makes every neighbour a cache miss.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import bed  # noqa: E402
import run as sphere_run  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="particle-steps/s with and without reordering by cell")
    ap.add_argument("--n", type=int, default=64000)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default=str(HERE / "results" / "sorting.json"))
    a = ap.parse_args(argv)

    import warp as wp

    wp.config.quiet = True
    wp.init()
    from tracdem.simulation import Simulation

    rec = bed.load_bed(a.n)
    perm = np.random.default_rng(0).permutation(a.n)
    cases = [("lattice order", np.arange(a.n)), ("random order", perm)]
    report = {"benchmark": "memory order (sort_every)", "machine": sphere_run.machine_info("cpu"), "n": a.n,
              "steps": a.steps, "rounds": a.rounds, "command": " ".join(["python"] + sys.argv), "cases": []}
    for label, order in cases:
        for sort_every in (0, None):
            rates = []
            for _ in range(a.rounds):
                sim = Simulation(bed.make_scene(rec["positions"][order], rec["length"]), dt=bed.DT, device="cpu",
                                 skin=bed.SKIN, sort_every=sort_every)
                sim.step(10)
                c0 = time.process_time()
                sim.step(a.steps)
                rates.append(a.n * a.steps / (time.process_time() - c0))
            name = f"{label}, {'never reordered' if sort_every == 0 else 'reordered by cell'}"
            rate = float(np.median(rates))
            report["cases"].append({"case": name, "particle_steps_per_s": rate, "rounds": rates,
                                    "sort_every": sim.sort_every})
            print(f"  {name:40s} {rate:.3e} particle-steps/s (median of {a.rounds}, process time)", flush=True)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"written: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
