"""Septenary system (paper 4.2.2; docs/reproduction.md, "The paper's scenarios", 2), from scenarios/septenary.toml.

Seven 50 mm aluminium cubes (3.375 N each) released one every 0.25 s from 450 mm with -1 m/s, random
orientations, into a 100 mm x 100 mm container; settled at 3 s. Paper: "The largest force in the force chain
network is distinct from the largest traction in the traction chain network ... The largest forces are clearly
associated with large contact areas, which result in the lowest contact pressure".

Measured over the particle-particle contacts of the last frame (the statistics' default; wall contacts are drawn
in the figure but left out of the comparison): whether the contact with the largest |F| is the one with the
largest |F|/A; the Spearman rank correlation of force and traction and the Jaccard overlap of their top 10 %
(``tracdem.analysis.stats``); the Spearman correlation of force and area ("large forces on large areas"); and
where the largest-force contact's traction ranks among all tractions (the paper's "the lowest contact
pressure", checked as stated: its traction is the lowest; the rank is the measured value). The scene is small (seven cubes, 60,000 steps, seconds): the quick case is the full case.
"""

from __future__ import annotations

from pathlib import Path


def measure(out_dir: Path, quick: bool) -> tuple[dict, list[Path], list[str]]:
    from tracdem.io.results import open_results
    from tracdem.plot.networks import close, plot_networks, save_figure, shape_outlines
    from tracdem.reproduce.runner import network_measures, run_scenario, scenario_path

    out_dir = Path(out_dir)
    info = run_scenario(scenario_path("septenary"), out_dir / "septenary")
    with open_results(info["out_dir"]) as res:
        fr = res.frame(-1)
        m = network_measures(fr)
        m.update(kinetic_energy=float(fr.kinetic_energy), n_particles=len(fr.particles), time=float(fr.time),
                 wall_time=info["wall_time"])
        outlines = shape_outlines(res.static)
        figures = []
        for plane in ("xy", "zy"):
            fig = plot_networks(fr, ("force", "area", "traction"), outlines=outlines, plane=plane, panel_size=3.4,
                                suptitle=f"septenary system, t = {fr.time:.3g} s, view {plane}")
            figures += save_figure(fig, out_dir / f"septenary_networks_{plane}.png")
            close(fig)
    notes = ["Scenario septenary.toml as it is (dt = 5e-5 s, the paper's; 3 s); the quick case is the full case. "
             "The comparison uses the particle-particle contacts of the last frame.",
             "'Lowest contact pressure' is checked as the paper states it: the largest-force contact has the lowest "
             "traction of all. The largest forces do sit on large areas (the force-area rank correlation); whether "
             "the largest one also has the lowest traction depends on the few contacts of seven cubes."]
    return m, figures, notes


def _rank_text(share, n) -> str:
    """'k-th lowest of n' from the share of the n contacts with a lower traction."""
    if share is None or not n:
        return "-"
    k = int(round(float(share) * int(n))) + 1
    return f"{k}{'st' if k == 1 else 'nd' if k == 2 else 'rd' if k == 3 else 'th'} lowest of {int(n)}"


def check(m: dict, quick: bool) -> list:
    from tracdem.reproduce.claims import above, below, info, true

    nan = float("nan")
    return [
        true("the contact with the largest force is not the one with the largest traction", "distinct",
             "distinct" if not m.get("same_max", True) else "the same contact", not m.get("same_max", True)),
        info("largest force / its traction / its area", "-",
             f"{m.get('max_force', nan):.3g} N / {m.get('traction_at_max_force', nan) / 1e3:.3g} kPa"
             f" / {m.get('area_at_max_force', nan) * 1e4:.3g} cm^2"),
        info("largest traction / its force / its area", "-",
             f"{m.get('max_traction', nan) / 1e3:.3g} kPa / {m.get('force_at_max_traction', nan):.3g} N"
             f" / {m.get('area_at_max_traction', nan) * 1e4:.3g} cm^2"),
        below("top-10 % force and top-10 % traction contacts mostly differ (Jaccard)", 0.5, m.get("jaccard"),
              paper_text="distinct networks"),
        info("Spearman rank correlation of force and traction", "< 1 (complementary)", m.get("spearman", nan)),
        above("large forces sit on large areas (Spearman of force and area)", 0.0, m.get("force_area_spearman"),
              paper_text="largest forces on large areas"),
        true("the largest force has the lowest contact pressure (rank of its traction from the lowest)",
             "lowest contact pressure", _rank_text(m.get("max_force_traction_rank"), m.get("n_pair_contacts")),
             m.get("max_force_traction_rank") == 0.0, tolerance="the lowest",
             value=m.get("max_force_traction_rank", nan)),
        below("settled: kinetic energy at the end", 1e-3, m.get("kinetic_energy"), unit="J",
              paper_text="settled"),
    ]
