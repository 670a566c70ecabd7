"""Binary cube stacks (paper 4.2.1; docs/reproduction.md, "The paper's scenarios", 1): the paper's "unit tests
for DEM codes", from scenarios/binary-stack-{vertical,overhang,topple}.toml.

Two 10 mm cubes, density 1000 kg/m^3 (weight W = 0.00981 N each), on a floor; the top cube shifted by 0, 2.5 and
5.0 mm along x. Paper (quasi-static): the cube-cube contact carries 0.00981 N; its mean traction is 98.1 Pa on
1.00 cm^2 (vertical) and 130.8 Pa on 0.75 cm^2 (overhang); in the topple stack the top cube's centre of mass
sits above the bottom cube's edge, it tips over and falls, and the traction is above 196.2 Pa
(W / 0.5 cm^2) while it tips.

Measured at the last frame (t = 0.5 s, the scenario's end) for the vertical and overhang stacks. The overhang
still rocks slightly then (about 50 Hz, +/- 1.5 % in the traction, decaying): its range over the last 0.1 s is
reported beside the verdict. Topple: frames every 5 ms; "while it tips" means the frames where the cube-cube
contact exists and the top cube has turned by more than 0.1 degree (the first millisecond, in which the contact
is still loading up from zero overlap, is left out).

The three scenarios are small (two particles): the quick case is the full case.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

L = 0.01  # m
WEIGHT = 1000.0 * L**3 * 9.81  # N
STACKS = {"vertical": 0.0, "overhang": 2.5e-3, "topple": 5.0e-3}  # shift of the top cube (m)


def _series(res) -> dict[str, np.ndarray]:
    from scipy.spatial.transform import Rotation

    from tracdem.reproduce.runner import pair_contacts

    rows = []
    for k in range(len(res)):
        fr = res.frame(k)
        pc = pair_contacts(fr)
        has = pc["force"].size > 0
        angle = math.degrees(Rotation.from_quat(np.asarray(fr.particles.orientation)[1]).magnitude())
        floor = np.linalg.norm(np.asarray(fr.contacts.force)[np.asarray(fr.contacts.j) < 0], axis=1).sum()
        rows.append((fr.time, pc["force"][0] if has else np.nan, pc["area"][0] if has else np.nan,
                     pc["traction"][0] if has else np.nan, float(np.asarray(fr.particles.position)[1, 0]),
                     float(np.asarray(fr.particles.position)[1, 1]), angle, fr.kinetic_energy, floor))
    a = np.array(rows, dtype=np.float64)
    names = ("time", "force", "area", "traction", "top_x", "top_y", "top_angle", "kinetic_energy", "floor_force")
    return {n: a[:, k] for k, n in enumerate(names)}


def measure(out_dir: Path, quick: bool) -> tuple[dict, list[Path], list[str]]:
    from tracdem.io.results import open_results
    from tracdem.plot.networks import close, plot_networks, save_figure, shape_outlines
    from tracdem.reproduce.runner import run_scenario, scenario_path

    out_dir = Path(out_dir)
    m: dict = {}
    figures: list[Path] = []
    for name, shift in STACKS.items():
        info = run_scenario(scenario_path(f"binary-stack-{name}"), out_dir / name, output_interval=0.005)
        with open_results(info["out_dir"]) as res:
            s = _series(res)
            t = s["time"]
            if name == "topple":
                tipping = np.isfinite(s["traction"]) & (s["top_angle"] > 0.1)
                k_fig = int(np.flatnonzero(tipping)[len(np.flatnonzero(tipping)) // 2]) if tipping.any() else -1
                m[name] = {
                    "first_area": float(s["area"][np.flatnonzero(np.isfinite(s["area"]))[0]]),
                    "first_area_time": float(t[np.flatnonzero(np.isfinite(s["area"]))[0]]),
                    "min_tipping_traction": float(np.min(s["traction"][tipping])) if tipping.any() else math.nan,
                    "max_tipping_traction": float(np.max(s["traction"][tipping])) if tipping.any() else math.nan,
                    "tipping_frames": int(tipping.sum()),
                    "mean_tipping_force": float(np.mean(s["force"][tipping])) if tipping.any() else math.nan,
                    "final_top_y": float(s["top_y"][-1]), "final_top_angle": float(s["top_angle"][-1]),
                    "final_time": float(t[-1]),
                }
            else:
                last = t >= t[-1] - 0.1 - 1e-9
                k_fig = -1
                m[name] = {
                    "force": float(s["force"][-1]), "area": float(s["area"][-1]),
                    "traction": float(s["traction"][-1]),
                    "traction_min_last": float(np.nanmin(s["traction"][last])),
                    "traction_max_last": float(np.nanmax(s["traction"][last])),
                    "floor_force": float(s["floor_force"][-1]),
                    "top_moved": float(math.hypot(s["top_x"][-1] - shift, s["top_y"][-1] - 1.5 * L)),
                    "kinetic_energy": float(s["kinetic_energy"][-1]), "final_time": float(t[-1]),
                }
            m[name]["wall_time"] = info["wall_time"]
            fr = res.frame(k_fig)
            fig = plot_networks(fr, ("force", "traction"), outlines=shape_outlines(res.static), panel_size=3.6,
                                suptitle=f"binary stack, {name}: t = {fr.time:.3g} s")
            figures += save_figure(fig, out_dir / f"binary-stack-{name}_networks.png")
            close(fig)
    notes = [
        "Scenario files binary-stack-vertical / -overhang / -topple.toml as they are (k_v = 5e7, k_t,v = 2.5e7 "
        "N/m^3, e = 0.1, mu = 0.5, dt auto = 6.0e-6 s, the paper's 1e-6 s not needed), run to 0.5 s, frames every "
        "5 ms; the quick case is the full case (two particles, seconds).",
        f"The overhang stack still rocks at 0.5 s: its traction over the last 0.1 s spans "
        f"{m['overhang']['traction_min_last']:.2f} - {m['overhang']['traction_max_last']:.2f} Pa; the verdict "
        f"uses the last frame.",
    ]
    return m, figures, notes


def check(m: dict, quick: bool) -> list:
    from tracdem.reproduce.claims import above, approx, below, info, true

    out = []
    for name, area, traction in (("vertical", 1.0e-4, 98.1), ("overhang", 0.75e-4, 130.8)):
        s = m[name]
        out += [
            approx(f"{name}: cube-cube contact force", 0.00981, s["force"], unit="N", rel=0.01),
            approx(f"{name}: cube-cube contact area", area * 1e4, s["area"] * 1e4, unit="cm^2", rel=0.01),
            approx(f"{name}: cube-cube mean traction", traction, s["traction"], unit="Pa", rel=0.01),
            approx(f"{name}: floor force (both cubes)", 2.0 * 0.00981, s["floor_force"], unit="N", rel=0.01,
                   paper_text="2 x 0.00981 N (implied)"),
            below(f"{name}: top cube stays in place (displacement)", 0.1 * L * 1e3, s["top_moved"] * 1e3,
                  unit="mm", paper_text="stays"),
        ]
    out.append(info("overhang: traction range over the last 0.1 s (rocking)", "quasi-static",
                    f"{m['overhang']['traction_min_last']:.2f} - {m['overhang']['traction_max_last']:.2f} Pa"))
    s = m["topple"]
    out += [
        above("topple: mean traction while the top cube tips (minimum over the frames)", 196.2,
              s["min_tipping_traction"], unit="Pa", paper_text="above 196.2 Pa"),
        info("topple: largest traction while it tips", "-", s["max_tipping_traction"], unit="Pa"),
        info("topple: cube-cube area in the first frame with the contact", "0.50 cm^2 at rest (W / 196.2 Pa)",
             f"{s['first_area'] * 1e4:.3f} cm^2 at t = {s['first_area_time'] * 1e3:.0f} ms (already tipping)"),
        info("topple: mean contact force while it tips", "0.00981 N (quasi-static)", s["mean_tipping_force"],
             unit="N"),
        true("topple: the top cube falls (ends on the floor)", "falls",
             f"centre at y = {s['final_top_y'] * 1e3:.2f} mm, turned {s['final_top_angle']:.1f} deg at "
             f"t = {s['final_time']:.2f} s", s["final_top_y"] < L, tolerance="y < 10 mm",
             value=s["final_top_y"]),
    ]
    return out
