"""Network figures: one segment pair per contact, colour bar limits equal to the data's, layouts, files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

import analysis_cases as ac  # noqa: E402
from tracdem.analysis.chains import find_chains  # noqa: E402
from tracdem.analysis.quantities import contact_values  # noqa: E402
from tracdem.plot.networks import (  # noqa: E402
    animation_writer, convex_hull_2d, draw_chains, draw_network, draw_speed, plot_networks, plot_sequence, project,
    save_figure, write_animation,
)

SRC = str(Path(__file__).resolve().parents[2] / "src")


@pytest.fixture
def ax():
    fig, ax = plt.subplots(figsize=(3, 3), dpi=40)
    yield ax
    plt.close(fig)


def _segments(art) -> list[np.ndarray]:
    return [np.asarray(s) for s in art.lines.get_segments()]


@pytest.mark.parametrize("quantity", ["force", "area", "traction"])
def test_one_segment_pair_per_contact(ax, quantity):
    fr = ac.three_particles()
    art = draw_network(ax, fr, quantity)
    segs = _segments(art)
    assert len(segs) == 2 * 3 + 2  # two per particle contact, one per wall contact
    x = fr.particles.position[:, :2]
    pts = fr.contacts.point[:, :2]
    expected = []
    for e in range(len(fr.contacts)):
        i, j = int(fr.contacts.i[e]), int(fr.contacts.j[e])
        expected.append(np.array([x[i], pts[e]]))
        if j >= 0:
            expected.append(np.array([pts[e], x[j]]))
    for s, t in zip(segs, expected):
        np.testing.assert_array_equal(s, t)
    assert art.segment_contacts.tolist() == [0, 0, 1, 1, 2, 2, 3, 4]
    values = contact_values(fr, quantity)
    np.testing.assert_array_equal(art.lines.get_array(), values[art.segment_contacts])
    # colour bar limits equal the data's
    assert art.colorbar is not None
    assert art.colorbar.mappable.norm.vmin == values.min()
    assert art.colorbar.mappable.norm.vmax == values.max()
    unit = {"force": "(N)", "area": "(m²)", "traction": "(Pa)"}[quantity]
    assert art.colorbar.ax.get_ylabel().endswith(unit)


def test_widths_follow_the_value(ax):
    fr = ac.four_particles()
    art = draw_network(ax, fr, "force", widths=(1.0, 5.0))
    lw = np.asarray(art.lines.get_linewidths())
    v = art.lines.get_array()
    assert lw[np.argmax(v)] == pytest.approx(5.0) and lw[np.argmin(v)] == pytest.approx(1.0)
    art2 = draw_network(ax, fr, "force", widen=False, colorbar=False)
    assert np.ptp(np.asarray(art2.lines.get_linewidths())) == 0.0


def test_strong_network_threshold(ax):
    fr = ac.four_particles()
    f = contact_values(fr, "force")
    art = draw_network(ax, fr, "force", threshold="mean")
    assert art.contacts.tolist() == np.nonzero(f > f.mean())[0].tolist()
    assert art.colorbar.mappable.norm.vmin == f[f > f.mean()].min()
    art = draw_network(ax, fr, "force", threshold=0.3, walls=False, colorbar=False)
    assert art.contacts.tolist() == []  # the pair forces are 0.2, 0.3, 0.04, 0.01: none above 0.3


def test_log_scale_and_fixed_limits(ax):
    fr = ac.random_packing(30, seed=1)
    art = draw_network(ax, fr, "traction", scale="log")
    t = contact_values(fr, "traction")
    assert isinstance(art.norm, LogNorm)
    assert art.norm.vmin == t.min() and art.norm.vmax == t.max()
    art = draw_network(ax, fr, "force", vmin=0.0, vmax=1.0, colorbar=False)
    assert (art.norm.vmin, art.norm.vmax) == (0.0, 1.0)


def test_constant_values_do_not_break_the_colour_bar(ax):
    fr = ac.column(n=5, side=False)  # every contact: |F| = 1 N, A = 1e-6 m^2
    art = draw_network(ax, fr, "traction")
    ax.figure.canvas.draw()
    # matplotlib widens a zero-range colour bar around the value (the paper's constant traction network)
    assert art.norm.vmin < 1e6 < art.norm.vmax
    assert len({tuple(c) for c in art.lines.get_colors()}) == 1


def test_plane_projection(ax):
    fr = ac.three_particles()
    art = draw_network(ax, fr, "force", plane="zy")
    first = [fr.particles.position[0, [2, 1]], fr.contacts.point[0, [2, 1]]]
    np.testing.assert_array_equal(_segments(art)[0], first)
    assert ax.get_xlabel() == "z (m)" and ax.get_ylabel() == "y (m)"
    u, v = (1.0, 1.0, 0.0), (0.0, 0.0, 1.0)
    p = project(np.array([[1.0, 2.0, 3.0]]), (u, v))
    np.testing.assert_allclose(p, [[3.0 / np.sqrt(2), 3.0]])
    with pytest.raises(ValueError):
        project(np.zeros((1, 3)), "xx")


def test_polygon_outlines(ax):
    fr = ac.four_particles()
    cube = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * 0.004

    def outlines(frame):
        return [frame.particles.position[k] + cube for k in range(len(frame.particles))]

    art = draw_network(ax, fr, "force", outlines=outlines)
    polys = art.particles.get_paths()
    assert len(polys) == 4
    verts = polys[0].vertices[:-1] if len(polys[0].vertices) == 5 else polys[0].vertices
    assert len(np.unique(np.round(verts, 12), axis=0)) == 4  # the cube projects to a square
    hull = convex_hull_2d(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], float))
    assert len(hull) == 4


def test_speed_picture(ax):
    fr = ac.three_particles()
    coll = draw_speed(ax, fr)
    np.testing.assert_allclose(coll.get_array(), [0.0, 0.1, 0.5])
    assert coll.norm.vmin == 0.0 and coll.norm.vmax == pytest.approx(0.5)


def test_three_networks_side_by_side(tmp_path):
    fr = ac.four_particles()
    fig = plot_networks(fr, speed=True, dpi=40, panel_size=2.5)
    try:
        axes = [a for a in fig.axes if a.get_label() != "<colorbar>"]
        assert len(axes) == 4  # speed, force, area, traction
        lims = {(a.get_xlim(), a.get_ylim()) for a in axes}
        assert len(lims) == 1  # shared layout
        arts = fig.network_artists
        assert [a.quantity for a in arts] == ["force", "area", "traction"]
        for a in arts:
            v = contact_values(fr, a.quantity)
            assert (a.norm.vmin, a.norm.vmax) == (v.min(), v.max())
            assert len(a.lines.get_segments()) == 2 * 4 + 4
        labels = [a.colorbar.ax.get_ylabel() for a in arts]
        assert labels == ["contact force |F| (N)", "contact area A (m²)", "traction |F|/A (Pa)"]
        paths = save_figure(fig, tmp_path / "nets", ("png", "svg"))
    finally:
        plt.close(fig)
    assert [p.suffix for p in paths] == [".png", ".svg"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<svg" in paths[1].read_text()[:1000]


def test_sequence_shares_colour_limits():
    frames = [ac.random_packing(20, seed=s, time=0.1 * s) for s in range(3)]
    fig = plot_sequence(frames, quantities=("force", "traction"), speed=True, dpi=40, panel_size=2.0)
    try:
        f_all = np.concatenate([contact_values(f, "force") for f in frames])
        norm = fig.sequence_norms["force"]
        # one pair of limits for the row: the minimum and the 99.5th percentile of all its frames' values
        assert (norm.vmin, norm.vmax) == (f_all.min(), np.percentile(f_all, 99.5))
        assert norm.extend == ("max" if f_all.max() > norm.vmax else "neither")
        grid = [a for a in fig.axes if a.get_label() != "<colorbar>"]
        assert len(grid) == 3 * 3
        assert [a.get_title() for a in grid[:3]] == ["t = 0 s", "t = 0.1 s", "t = 0.2 s"]
    finally:
        plt.close(fig)
    fig = plot_sequence(frames, quantities=("force",), dpi=40, panel_size=2.0, percentile=None)
    try:
        norm = fig.sequence_norms["force"]
        assert (norm.vmin, norm.vmax) == (f_all.min(), f_all.max()) and norm.extend == "neither"
    finally:
        plt.close(fig)


def test_sequence_limits_ignore_a_few_extreme_contacts():
    """A pouring's newest contacts (tiny areas, forces that are almost all damping) have tractions a thousand
    times the settled network's: they must not set the row's colour limit, and the colour bar shows that values
    lie beyond it."""
    from tracdem.plot.networks import robust_limits, sequence_norms

    frames = [ac.random_packing(40, seed=s, time=0.1 * s) for s in range(3)]
    t_all = np.concatenate([contact_values(f, "traction") for f in frames])
    typical = float(t_all.max())
    fr = frames[1]
    fr.contacts.area[0] *= 1e-6  # one contact with a millionth of its area
    fr.contacts.traction_magnitude[0] *= 1e6
    assert contact_values(fr, "traction")[0] > 100 * typical
    norm = sequence_norms(frames, ("traction",))["traction"]
    assert norm.vmax <= typical and norm.extend == "max"
    # log scale: the lower limit is robust too; few values: all are kept
    lo, hi = robust_limits(np.r_[1e-12, np.linspace(1.0, 2.0, 999)], "log")
    assert lo > 1e-12 and hi < 2.0
    assert robust_limits(np.array([3.0, 3.0]), "linear") == (3.0, 3.0)
    assert robust_limits(np.array([]), "linear") == (None, None)


def test_chains_figure(ax):
    fr = ac.column()
    lc = draw_chains(ax, fr, find_chains(fr))
    segs = lc.get_segments()
    assert len(segs) == 1 and len(segs[0]) == 5


def test_gif_animation(tmp_path):
    if animation_writer(".gif") is None:
        pytest.skip("Pillow is not installed")
    frames = [ac.three_particles(time=0.1 * s) for s in range(2)]
    out = write_animation(frames, tmp_path / "net.gif", "traction", speed=True, dpi=30, panel_size=2.0)
    assert out.suffix == ".gif" and out.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    from PIL import Image

    with Image.open(out) as im:
        assert im.n_frames == 2


def test_mp4_falls_back_to_gif_without_ffmpeg(tmp_path, monkeypatch):
    if animation_writer(".gif") is None:
        pytest.skip("Pillow is not installed")
    import tracdem.plot.networks as nw

    monkeypatch.setattr(nw.shutil, "which", lambda name: None)
    with pytest.warns(UserWarning, match="GIF"):
        out = write_animation([ac.three_particles()], tmp_path / "net.mp4", dpi=30, panel_size=2.0)
    assert out.suffix == ".gif" and out.exists()


def test_import_tracdem_stays_light():
    code = ("import sys, tracdem, tracdem.analysis, tracdem.analysis.stats, tracdem.analysis.network; "
            "bad = [m for m in ('matplotlib', 'networkx', 'scipy') if m in sys.modules]; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": SRC, "PATH": ""})
    assert out.stdout.strip() == "[]"


def test_frames_without_contacts_or_particles():
    from tracdem.core.frame import ContactTable, Frame

    fr = ac.three_particles()
    fr.contacts = ContactTable.empty()
    empty = Frame(step=0, time=0.0, particles=ac.particles(np.zeros((0, 3))), contacts=ContactTable.empty())
    for f in (fr, empty):
        fig = plot_networks(f, speed=True, scale="log", dpi=30, panel_size=2.0)
        try:
            fig.canvas.draw()
            assert all(len(a.lines.get_segments()) == 0 for a in fig.network_artists)
        finally:
            plt.close(fig)
