"""The report page and its figures on real runs: units in the run table, the scenario folded, one network per row,
true outlines of polyhedra (and circles of spheres, in mixed scenes too) in every figure, a minimum contact line
width. The page in a real browser: test_report_browser.py."""

from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import analysis_cases as ac  # noqa: E402
import report_runs  # noqa: E402
from tracdem.io.results import open_results  # noqa: E402
from tracdem.plot import networks  # noqa: E402
from tracdem.plot.networks import (  # noqa: E402
    MIN_CONTACT_WIDTH, _limits, draw_network, outline_polygons, plot_networks, shape_outlines,
)
from tracdem.plot.report import write_report  # noqa: E402

CUBE = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * 0.005


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("report_runs")
    return {name: report_runs.make_run(base / name, name) for name in ("cubes", "mixed")}


@pytest.fixture
def outline_calls(monkeypatch):
    """Every call of draw_particles (the one function that draws particles): its ``outlines``."""
    calls: list = []
    real = networks.draw_particles

    def spy(ax, frame, **kw):
        calls.append(kw.get("outlines"))
        return real(ax, frame, **kw)

    monkeypatch.setattr(networks, "draw_particles", spy)
    return calls


def _area(poly: np.ndarray) -> float:
    x, y = np.asarray(poly, float)[:, 0], np.asarray(poly, float)[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))


def _mixed_static():
    return {"particle_shape": np.array([-1, 0, -1], np.int32), "shape_vertices": CUBE,
            "shape_vertex_start": np.array([0, 8], np.int64)}


def test_mixed_outlines_are_circles_and_polygons():
    fr = ac.three_particles()  # three spheres of radius R; the middle one becomes a cube
    outlines = shape_outlines(_mixed_static())
    items = outlines(fr)
    assert items[0] is None and items[2] is None and items[1].shape == (8, 3)
    polys = outline_polygons(fr, outlines, "xy")
    centre = fr.particles.position[0, :2]
    np.testing.assert_allclose(np.linalg.norm(polys[0] - centre, axis=1), ac.R)  # the sphere's circle
    assert len(polys[0]) == networks.CIRCLE_VERTICES
    assert len(polys[1]) == 4  # the axis-aligned cube projects to its square
    np.testing.assert_allclose(polys[1].min(axis=0), fr.particles.position[1, :2] - 0.005)
    fig, ax = plt.subplots()
    art = draw_network(ax, fr, "force", outlines=outlines)
    assert len(art.particles.get_paths()) == 3
    plt.close(fig)
    assert shape_outlines({"radius": np.ones(3)}) is None  # spheres only: plain circles


def test_limits_follow_the_outlines():
    fr = ac.three_particles()
    x = fr.particles.position
    box = [x[k] + 0.5 * CUBE for k in range(len(fr.particles))]  # cubes of side 5 mm, well inside radius R
    (x0, x1), (y0, y1) = _limits(fr, "xy", pad=0.0, outlines=box)
    assert x0 == pytest.approx(x[:, 0].min() - 0.0025) and x1 == pytest.approx(x[:, 0].max() + 0.0025)
    assert y0 == pytest.approx(x[:, 1].min() - 0.0025) and y1 == pytest.approx(x[:, 1].max() + 0.0025)


def test_the_smallest_contact_keeps_a_visible_width():
    fr = ac.four_particles()
    fig, ax = plt.subplots()
    art = draw_network(ax, fr, "force")
    lw = np.asarray(art.lines.get_linewidths())
    assert lw.min() == pytest.approx(MIN_CONTACT_WIDTH) == pytest.approx(0.6)
    art = draw_network(ax, fr, "force", widths=(0.0, 3.0), colorbar=False)  # asked for zero: still 0.6 pt
    assert np.asarray(art.lines.get_linewidths()).min() == pytest.approx(MIN_CONTACT_WIDTH)
    plt.close(fig)


def test_cube_stack_figures_draw_the_cubes(runs, outline_calls):
    with open_results(runs["cubes"]) as res:
        fr = res.frame(-1)
        outlines = shape_outlines(res.static)
    fig = plot_networks(fr, ("force",), outlines=outlines)
    poly = fig.network_artists[0].particles.get_paths()
    assert len(poly) == 2
    for path in poly:  # the cubes' 1 cm^2 squares (a hexagon where a cube tilts a little), not circles
        assert 4 <= len(np.unique(np.round(path.vertices, 9), axis=0)) <= 6
        assert _area(path.vertices) == pytest.approx(1e-4, rel=0.01)
    lw = np.asarray(fig.network_artists[0].lines.get_linewidths())
    j = np.asarray(fr.contacts.j)
    assert j.tolist().count(1) == 1 and (j < 0).sum() == 1  # one cube-cube, one cube-floor contact
    assert lw.min() >= MIN_CONTACT_WIDTH - 1e-12  # the weaker cube-cube contact is still drawn 0.6 pt wide
    plt.close(fig)


def _run_table(text: str) -> dict[str, tuple[str, str]]:
    m = re.search(r'<h2 id="run">Run</h2>(.*?)<details>', text, re.S)  # the run tables, before the scenario
    rows = re.findall(r"<tr><td[^>]*>(.*?)</td><td[^>]*>(.*?)</td><td[^>]*>(.*?)</td></tr>", m.group(1))
    return {q: (v, u) for q, v, u in rows}


def test_report_of_a_cube_stack(runs, outline_calls, tmp_path):
    out = write_report(runs["cubes"], tmp_path / "cubes.html", dpi=40, pixel_ratio=1, sequence_frames=3,
                       max_stats_frames=4)
    text = out.read_text(encoding="utf-8")
    # every figure drew the cubes' outlines: the six network rows, the sequence (3 rows x 3 frames), two chains
    assert len(outline_calls) >= 6 + 9 + 2 and all(o is not None for o in outline_calls)
    # the run table: every row has a unit, read from the file where it stores one
    table = _run_table(text)
    assert len(table) >= 15 and all(u for _, u in table.values())
    assert table["time step dt"][1] == "s" and table["time"][1] == "s"
    assert table["density of material cube"] == ("1000", "kg/m³")
    assert table["kinetic energy (last frame)"][1] == "J"
    assert table["particle mass"] == ("0.001", "kg")
    assert any(q.startswith("volume of shape #0") and u == "m³" for q, (_, u) in table.items())
    # the scenario is folded, the networks are one per row, every image has its size on the page
    assert "<details open" not in text and "<details><summary>scenario (TOML" in text
    assert text.count('<div class="netrow">') == 6
    imgs = re.findall(r"<img [^>]*>", text)
    assert len(imgs) >= 9 and all(re.search(r'width="\d+" height="\d+"', i) for i in imgs)
    assert set(re.findall(r'href="([^"]*)"', text)) <= {"#run", "#networks", "#time", "#distributions",
                                                       "#stress", "#chains", "#statistics"}


def test_report_of_a_mixed_scene_draws_both(runs, outline_calls, tmp_path):
    write_report(runs["mixed"], tmp_path / "mixed.html", dpi=30, pixel_ratio=1, sequence_frames=2,
                 max_stats_frames=2, chains=False, threshold=None)
    assert outline_calls and all(o is not None for o in outline_calls)
    with open_results(runs["mixed"]) as res:
        fr = res.frame(-1)
        items = shape_outlines(res.static)(fr)
    kinds = ["sphere" if v is None else "polyhedron" for v in items]
    assert kinds.count("sphere") == 3 and kinds.count("polyhedron") == 2
    polys = outline_polygons(fr, items, "xy")
    for v, poly in zip(items, polys):
        if v is None:
            assert len(poly) == networks.CIRCLE_VERTICES
            assert _area(poly) == pytest.approx(np.pi * 0.005**2, rel=0.01)
        else:
            assert 4 <= len(poly) <= 6 and _area(poly) == pytest.approx(1e-4, rel=0.01)


def test_snapshot_draws_the_outlines(runs, outline_calls, tmp_path):
    from tracdem.plot.snapshot import draw_frame

    out = draw_frame(runs["mixed"], tmp_path / "snap.png")
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert len(outline_calls) == 2 and all(o is not None for o in outline_calls)
