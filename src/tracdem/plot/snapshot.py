"""A picture of one frame of a results folder: particles projected on a plane, coloured by speed, with the
contact force network drawn over them (segments i -> contact point -> j, width and colour by |force|).

Particles are drawn by ``tracdem.plot.networks.draw_particles`` with the outlines of ``shape_outlines``, as in
every other figure: circles for spheres, the projected convex hulls of polyhedra, both in a mixed scene.

    python -m tracdem.plot.snapshot RESULTS_DIR [--frame -1] [--plane xy] [--out picture.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2), "zy": (2, 1)}


def draw_frame(results_dir: Path, out: Path, *, frame: int = -1, plane: str = "xy") -> Path:
    """Write a PNG of ``frame``; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tracdem.io.results import open_results
    from tracdem.plot.networks import _limits, draw_network, draw_speed, shape_outlines

    if plane not in PLANES:
        raise ValueError(f"plane must be one of {', '.join(sorted(PLANES))}, got {plane!r}")
    with open_results(results_dir) as res:
        fr = res.frame(frame)
        outlines = shape_outlines(res.static)
    p = fr.particles
    fig, axes = plt.subplots(1, 2, figsize=(13, 6), constrained_layout=True)
    limits = _limits(fr, plane, outlines=outlines)
    draw_speed(axes[0], fr, plane=plane, outlines=outlines, limits=limits,
               title=f"particles, t = {fr.time:.3f} s ({len(p)} particles)")
    n_pairs = int(np.sum(np.asarray(fr.contacts.j) >= 0))
    draw_network(axes[1], fr, "force", plane=plane, outlines=outlines, walls=False,
                 widths=(0.6, 3.5), limits=limits, title=f"force chain network ({n_pairs} particle contacts)")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("--frame", type=int, default=-1)
    ap.add_argument("--plane", default="xy", choices=sorted(PLANES))
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else Path(args.results) / "final.png"
    print(draw_frame(Path(args.results), out, frame=args.frame, plane=args.plane))


if __name__ == "__main__":
    main()
