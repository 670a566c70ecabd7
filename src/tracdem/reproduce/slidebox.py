"""Cubes in the slide box: the 1150-cube filling (paper figure "force_traction_chains",
scenarios/cubes-slide-box.toml) and the large network of 2000 cubes over 5 s (paper 4.2.3,
scenarios/large-network.toml); the scenarios as fixed in docs/reproduction.md, "The paper's scenarios", 3b and 3c.

Both compare force and traction over the particle-particle contacts of a frame (``runner.network_measures``):
the contact with the largest force against the one with the largest traction, the Spearman correlation and
the top-10 % Jaccard overlap (``tracdem.analysis.stats``). The large case also places them in the box: the
bottom-right corner is ``(x, y) = (0.40, 0)``, where the inclined floor meets the right wall; "nearer the
corner" compares the mean x-y distance from it of the top-10 % force contacts, the top-10 % traction contacts and
all contacts; "towards the free surface" compares the median depth of those sets below the pile's surface (the
highest particle top within 2 cm in x). Face-to-face contacts (kind face-face) against the others (edge and
vertex contacts): their mean traction, and the share of edge and vertex contacts among the top-10 % tractions.

Cost (one CPU core, about 2e5 particle-steps/s): the cube filling (dt = 8.5e-6 s, auto) takes about 10 min, the
large network (dt = 2.65e-5 s = T_c/40, set in its scenario) about 25 min (24.4 min measured, docs/reproduction.md;
65.7 min at the auto T_c/100). Quick versions (minutes):

* cubes-slide-box: 250 cubes at the same rate (575 /s), run for 0.8 s;
* large-network: 300 cubes (0.15 of each count, rounded: 102, 172, 282, 300) on a schedule four times faster (the
  inlets start at 0, 0.25, 0.5, 0.75 s), run for 1.25 s; its "1, 2, 3, 4, 5 s" are 0.25, 0.5, 0.75, 1.0, 1.25 s.
"""

from __future__ import annotations

import math
from pathlib import Path

CORNER = (0.40, 0.0)  # m: the slide box's bottom-right corner (x, y)
PAPER_COUNTS = (680, 1150, 1880, 2000)  # cubes at 1, 2, 3, 4 s (paper 4.2.3)
PAPER_TIMES = (1.0, 2.0, 3.0, 4.0, 5.0)  # s, the paper's figures
QUICK_COUNT_SCALE = 0.15
QUICK_TIME_SCALE = 0.25
CUBES_QUICK_TOTAL = 250
CUBES_QUICK_END = 0.8  # s


def _cubes_quick(data: dict) -> None:
    data["simulation"]["end_time"] = CUBES_QUICK_END
    data["inlets"][0]["total"] = CUBES_QUICK_TOTAL


def large_quick_counts() -> tuple[int, ...]:
    """The quick version's cumulative counts at its four insertion ends (rounded 0.15 of the paper's)."""
    return tuple(int(round(QUICK_COUNT_SCALE * c)) for c in PAPER_COUNTS)


def _large_quick(data: dict) -> None:
    counts = large_quick_counts()
    step = QUICK_TIME_SCALE * 1.0
    prev = 0
    for k, inlet in enumerate(data["inlets"]):
        total = counts[k] - prev
        prev = counts[k]
        inlet["total"] = total
        inlet["start"] = k * step
        inlet["rate"] = total / step
    data["simulation"]["end_time"] = QUICK_TIME_SCALE * PAPER_TIMES[-1]
    data["simulation"]["output_interval"] = QUICK_TIME_SCALE * 0.25


def _network_figures(res, fr, out_dir: Path, stem: str, title: str) -> list[Path]:
    from tracdem.plot.networks import close, plot_networks, save_figure, shape_outlines

    fig = plot_networks(fr, speed=True, outlines=shape_outlines(res.static), panel_size=3.6, suptitle=title)
    paths = save_figure(fig, out_dir / f"{stem}_networks.png")
    close(fig)
    return paths


def measure_cubes(out_dir: Path, quick: bool) -> tuple[dict, list[Path], list[str]]:
    from tracdem.io.results import open_results
    from tracdem.reproduce.runner import network_measures, run_scenario, scenario_path

    out_dir = Path(out_dir)
    info = run_scenario(scenario_path("cubes-slide-box"), out_dir / "cubes-slide-box",
                        modify=_cubes_quick if quick else None,
                        note=f"{CUBES_QUICK_TOTAL} cubes at 575 /s, {CUBES_QUICK_END} s.")
    with open_results(info["out_dir"]) as res:
        fr = res.frame(-1)
        m = network_measures(fr, corner=CORNER)
        m.update(n_particles=len(fr.particles), time=float(fr.time), wall_time=info["wall_time"], dt=info["dt"])
        figures = _network_figures(res, fr, out_dir, "cubes-slide-box",
                                   f"cubes in the slide box: t = {fr.time:.3g} s, {len(fr.particles)} cubes")
    notes = [(f"Quick: {CUBES_QUICK_TOTAL} cubes inserted at 575 /s, run for {CUBES_QUICK_END} s "
              f"(the full case: 1150 cubes by 2 s)." if quick else
              "Scenario cubes-slide-box.toml as it is: 575 cubes/s for 2 s (1150 cubes), run for 2 s."),
             f"dt = {info['dt']:.3g} s (auto). Wall and particle-particle mu = 1.0 > tan 20 deg: the cubes tumble "
             "down the floor and heap up below the inlet rather than slide into the corner."]
    return m, figures, notes


def check_cubes(m: dict, quick: bool) -> list:
    from tracdem.reproduce.claims import approx, below, info, true

    n = CUBES_QUICK_TOTAL if quick else 1150

    def g(key: str) -> float:
        return m.get(key, math.nan)

    def _kpa(x: float) -> str:  # "none" where the frame has no contact of the kind
        return f"{x / 1e3:.3g}" if math.isfinite(x) else "none"

    return [
        approx("cubes in the box at the end", n, m["n_particles"], rel=0.01,
               paper_text=f"{n} (quick)" if quick else "about 1150 after 2 s"),
        true("the contact with the largest force is not the one with the largest traction", "distinct",
             "distinct" if not m.get("same_max", True) else "the same contact", not m.get("same_max", True)),
        below("top-10 % force and top-10 % traction contacts mostly differ (Jaccard)", 0.5, m.get("jaccard"),
              paper_text="distinct networks"),
        info("Spearman rank correlation of force and traction", "< 1 (complementary)", g("spearman")),
        info("mean traction: face-face / edge and vertex contacts", "-",
             f"{_kpa(g('face_face_traction'))} / {_kpa(g('other_traction'))} kPa"),
        info("mean distance from the bottom-right corner: top-10 % force / top-10 % traction / all", "-",
             f"{g('corner_distance_top_force'):.3f} / {g('corner_distance_top_traction'):.3f}"
             f" / {g('corner_distance_all'):.3f} m"),
    ]


def _dt_text(dt: float, quick: bool) -> str:
    """Where the large case's step comes from: T_c / n of the stiffest contact (auto is T_c / 100)."""
    from tracdem.integrate.timestep import AUTO_STEPS_PER_CONTACT, time_step_limits
    from tracdem.reproduce.runner import load_variant, scenario_path

    sc = load_variant(scenario_path("large-network"), _large_quick if quick else None)
    auto = time_step_limits(sc.scene)[0]
    n = AUTO_STEPS_PER_CONTACT * auto / dt
    if abs(n - AUTO_STEPS_PER_CONTACT) < 1e-6 * AUTO_STEPS_PER_CONTACT:
        return "auto, T_c/100"
    return (f"T_c/{n:.0f} of the stiffest contact, set in the scenario; auto would be T_c/100 = {auto:.3g} s, "
            "see benchmarks/large_dt.py for the same result at both")


def measure_large(out_dir: Path, quick: bool) -> tuple[dict, list[Path], list[str]]:
    from tracdem.analysis.commands import select_frames
    from tracdem.io.results import open_results
    from tracdem.plot.networks import close, plot_sequence, save_figure, shape_outlines
    from tracdem.reproduce.runner import network_measures, run_scenario, scenario_path

    out_dir = Path(out_dir)
    scale = QUICK_TIME_SCALE if quick else 1.0
    info = run_scenario(scenario_path("large-network"), out_dir / "large-network",
                        modify=_large_quick if quick else None,
                        note=f"Counts x {QUICK_COUNT_SCALE}, schedule x {QUICK_TIME_SCALE}.")
    times = tuple(scale * t for t in PAPER_TIMES)
    with open_results(info["out_dir"]) as res:
        idx = select_frames(res.times, list(times))
        counts = [int(len(res.frame(k).particles)) for k in idx]
        fr = res.frame(-1)
        m = network_measures(fr, corner=CORNER)
        m.update(n_particles=len(fr.particles), time=float(fr.time), wall_time=info["wall_time"], dt=info["dt"],
                 counts=counts, count_times=[float(res.times[k]) for k in idx],
                 per_time=[network_measures(res.frame(k), corner=CORNER) for k in idx])
        outlines = shape_outlines(res.static)
        fig = plot_sequence(res, idx, ("force", "traction"), speed=True, outlines=outlines, panel_size=2.9)
        figures = save_figure(fig, out_dir / "large-network_sequence.png")
        close(fig)
        figures += _network_figures(res, fr, out_dir, "large-network",
                                    f"large network: t = {fr.time:.3g} s, {len(fr.particles)} cubes")
    notes = [
        (f"Quick: {large_quick_counts()[-1]} cubes (the paper's counts x {QUICK_COUNT_SCALE}: "
         f"{', '.join(map(str, large_quick_counts()))}) on the schedule x {QUICK_TIME_SCALE} (inlets from 0, "
         f"0.25, 0.5, 0.75 s), run for {times[-1]:g} s; the paper's 1-5 s are "
         f"{', '.join(f'{t:g}' for t in times)} s."
         if quick else "Scenario large-network.toml as it is: 2000 cubes, 5 s."),
        *(["The reduced bed is too shallow for the two traction-by-kind claims (face-to-face contacts lower the "
           "traction; high tractions over edges): over five pourings they fail in some at every time step, T_c/100 "
           "included, and in most once the bed has settled (benchmarks/large_dt.py); the full case holds "
          "each in two of its three pourings so far (see its notes)."]
          if quick else ["The two traction-by-kind claims are weak effects here too: of three full pourings "
                         "(2026-12-13: dt = T_c/100; T_c/40; T_c/40 after a rounding-level change of the "
                         "tangential law) the face-face contacts' mean traction was 6.88 / 6.55 / 7.60 kPa against "
                         "7.28 / 7.34 / 7.33 kPa for the other kinds (medians 4.95 / 4.79 / 4.80 against 5.50 / "
                         "5.60 / 5.58 kPa, but a face-face traction lies below another contact's with probability "
                         "only 0.52 / 0.54 / 0.51), and the top-10 % tractions were 95 / 94 / 90 % edge and "
                         "vertex contacts against 92 % of all contacts: each claim held in two of the three. The "
                         "other ten claims held in all three."]),
        "Insertion: four inlets over the same box, one per second (680, 470, 730, 120 cubes at steady rates), "
        "since the paper gives only the counts; inertia_factor = 1.8 (the bounding sphere's moments, "
        "BlazeDEM-GPU's convention) for the paper's unquantified \"modified inertia tensor\".",
        (f"dt = {info['dt']:.3g} s ({_dt_text(info['dt'], quick)}). Wall mu = 0.1 < tan 20 deg: the cubes "
         "slide down the floor into the bottom-right corner."),
    ]
    return m, figures, notes


def check_large(m: dict, quick: bool) -> list:
    from tracdem.reproduce.claims import approx, below, info, true

    scale = QUICK_TIME_SCALE if quick else 1.0
    paper = large_quick_counts() if quick else PAPER_COUNTS
    out = []
    for k, (t, n_paper) in enumerate(zip(PAPER_TIMES[:4], paper)):
        out.append(approx(f"cubes inserted by {scale * t:g} s", n_paper, m["counts"][k], rel=0.05,
                          paper_text=f"about {n_paper}" + (f" (quick; paper {PAPER_COUNTS[k]} at {t:g} s)"
                                                           if quick else "")))
    out.append(approx(f"cubes at {scale * PAPER_TIMES[-1]:g} s (no more inserted)", paper[-1], m["counts"][-1],
                      rel=0.0, paper_text=f"{paper[-1]}"))

    def g(key: str) -> float:
        return m.get(key, math.nan)

    d_f, d_t, d_all = (g(f"corner_distance_{k}") for k in ("top_force", "top_traction", "all"))
    s_f, s_t = g("surface_depth_top_force"), g("surface_depth_top_traction")
    out += [
        true("the contact with the largest force is not the one with the largest traction", "distinct",
             "distinct" if not m.get("same_max", True) else "the same contact", not m.get("same_max", True)),
        below("top-10 % force and top-10 % traction contacts mostly differ (Jaccard)", 0.5, m.get("jaccard"),
              paper_text="spatially distinct"),
        info("Spearman rank correlation of force and traction", "< 1 (complementary)", g("spearman")),
        below("largest forces in the bottom-right corner: distance of the top-10 % force contacts / of all", 1.0,
              d_f / d_all if d_all else math.nan, paper_text="bottom-right corner"),
        true("largest tractions elsewhere: top-10 % traction contacts farther from the corner than the top-10 % "
             "force contacts", "spatially distinct", f"{d_t:.3f} m vs {d_f:.3f} m", d_t > d_f,
             tolerance="farther", value=d_t - d_f),
        true("largest tractions towards the free surface: median depth below the surface, top-10 % traction vs "
             "top-10 % force", "nearer the top surface", f"{s_t * 1e3:.1f} mm vs {s_f * 1e3:.1f} mm", s_t < s_f,
             tolerance="shallower", value=s_t - s_f),
        true("face-to-face contacts lower the traction: mean traction face-face vs edge and vertex contacts",
             "lower", f"{g('face_face_traction') / 1e3:.3g} vs {g('other_traction') / 1e3:.3g} kPa",
             g("face_face_traction") < g("other_traction"), tolerance="lower"),
        true("high tractions over edges: share of edge and vertex contacts, top-10 % tractions vs all",
             "edges", f"{g('top_traction_non_face') * 100:.0f} % vs {g('all_non_face') * 100:.0f} %",
             g("top_traction_non_face") > g("all_non_face"), tolerance="larger"),
    ]
    return out


__all__ = ["check_cubes", "check_large", "large_quick_counts", "measure_cubes", "measure_large"]
