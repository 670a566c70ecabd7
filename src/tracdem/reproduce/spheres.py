"""The four sphere cases in the slide box (paper 4.1; docs/reproduction.md, "The paper's scenarios", 3 and 3a),
from scenarios/spheres-{conservative,damped-frictionless,undamped-frictional,damped-frictional}.toml.

1150 spheres (d = 14 mm, rho = 2000 kg/m^3, k_n = 5000 N/m, k_t = 2500 N/m) inserted over the first second, run
for 1 s. Paper: in the conservative case (particle-particle mu = 0, e = 1) the traction network is constant,
about 0.23 MPa (k_n / (pi R) = 0.2274 MPa), and the force and area networks are scaled copies of each other; with
damping, friction or both the traction network varies.

Measured over the particle-particle contacts of the last frame. The geometric contact area of two equal spheres
is ``pi (R d - d^2/4)`` (docs/physics.md, "Sphere pairs"), so the conservative traction of a contact is
``k_n / (pi (R - d/4))``, within
``d / 4R`` of 0.2274 MPa: the checks are that every contact follows it (to rounding), that the mean is 0.2274 MPa
within 1 %, and that force and area rank identically (Spearman 1). "Varies": the share of contacts whose
traction is off ``k_n / (pi (R - d/4))`` by more than 1 % is a majority, and the coefficient of variation of the
tractions is reported beside the conservative one.

Quick: 575 spheres inserted at the same rate (1150 /s) and run for 0.5 s.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

CASES = ("conservative", "damped-frictionless", "undamped-frictional", "damped-frictional")
K_N = 5000.0  # N/m
RADIUS = 0.007  # m
TRACTION = K_N / (math.pi * RADIUS)  # Pa, 0.2274 MPa


def _quick(data: dict) -> None:
    data["simulation"]["end_time"] = 0.5
    data["inlets"][0]["total"] = 575


def measure(out_dir: Path, quick: bool) -> tuple[dict, list[Path], list[str]]:
    from tracdem.analysis.stats import spearman
    from tracdem.io.results import open_results
    from tracdem.plot.networks import close, plot_networks, save_figure
    from tracdem.reproduce.runner import pair_contacts, run_scenario, scenario_path

    out_dir = Path(out_dir)
    m: dict = {}
    figures: list[Path] = []
    for case in CASES:
        info = run_scenario(scenario_path(f"spheres-{case}"), out_dir / case, modify=_quick if quick else None,
                            note="575 spheres at 1150 /s, 0.5 s.")
        with open_results(info["out_dir"]) as res:
            fr = res.frame(-1)
            pc = pair_contacts(fr)
            t = pc["traction"]
            ref = K_N / (math.pi * (RADIUS - 0.25 * pc["depth"]))
            dev = np.abs(t / ref - 1.0)
            m[case] = {
                "n_particles": len(fr.particles), "n_pair_contacts": int(t.size), "time": float(fr.time),
                "mean_traction": float(np.mean(t)) if t.size else math.nan,
                "cv_traction": float(np.std(t) / np.mean(t)) if t.size else math.nan,
                "max_rel_dev_law": float(dev.max()) if t.size else math.nan,
                "frac_off_law": float(np.mean(dev > 0.01)) if t.size else math.nan,
                "max_rel_dev_0_2274": float(np.max(np.abs(t / TRACTION - 1.0))) if t.size else math.nan,
                "spearman_force_area": spearman(pc["force"], pc["area"]),
                "spearman_force_traction": spearman(pc["force"], t),
                "wall_time": info["wall_time"],
            }
            fig = plot_networks(fr, speed=True, panel_size=3.4,
                                suptitle=f"spheres, {case}: t = {fr.time:.3g} s, {len(fr.particles)} spheres")
            figures += save_figure(fig, out_dir / f"spheres-{case}_networks.png")
            close(fig)
    notes = ["Quick: 575 spheres inserted at 1150 /s, run for 0.5 s (the full case: 1150 spheres, 1 s)."
             if quick else "Scenario files as they are: 1150 spheres inserted over 1 s, run for 1 s.",
             "Only particle-particle contacts are compared; the walls keep the paper's particle-wall parameters "
             "(mu = 1, e = 0.01) in all four cases."]
    return m, figures, notes


def check(m: dict, quick: bool) -> list:
    from tracdem.reproduce.claims import above, approx, below, info

    c = m["conservative"]
    n_total = 575 if quick else 1150
    out = [
        approx("spheres inserted", n_total, c["n_particles"], rel=0.0,
               paper_text=f"{n_total}" + (" (quick)" if quick else " after 1 s")),
        approx("conservative: mean particle-particle traction", TRACTION / 1e6, c["mean_traction"] / 1e6,
               unit="MPa", rel=0.01, paper_text="0.2274 MPa (k_n / (pi R); paper: 0.23)"),
        below("conservative: every traction = k_n / (pi (R - d/4)) (max rel. deviation)", 1e-9,
              c["max_rel_dev_law"], paper_text="uniform traction network"),
        info("conservative: largest deviation from 0.2274 MPa (the d/4R of the deepest contact)", "-",
             f"{c['max_rel_dev_0_2274'] * 100:.2f} %"),
        above("conservative: force and area networks are scaled copies (Spearman of force and area)", 1.0 - 1e-9,
              c["spearman_force_area"], paper_text="scaled copies (Spearman 1)", digits=10),
    ]
    for case in CASES[1:]:
        s = m[case]
        out += [
            above(f"{case}: contacts off the conservative traction by more than 1 % (share)", 0.5,
                  s["frac_off_law"], paper_text="traction network varies"),
            info(f"{case}: coefficient of variation of the tractions (conservative: {c['cv_traction']:.2g})", "-",
                 s["cv_traction"]),
        ]
    return out
