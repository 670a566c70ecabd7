"""A self-contained HTML report of a results folder: the run, the network figures, the statistics.

``write_report(results_dir, out_html)`` writes one HTML file with every figure embedded as a base64 data URI
(PNG for the network pictures, SVG for the line plots), inline CSS and no script, so it opens in any browser
from disk, without a server or a network connection.

Contents: the run (frames, times, time step, particles, contacts, materials, shapes, walls: every number with its
unit, read from the ``unit`` attributes of ``results.h5`` where the file has one; the scenario TOML, folded); the
speed picture and the force, area and traction networks of the chosen frame (default the last), one per row
beside a table of their values, and their strong networks (above the mean); a row of frames over time; the
distributions of f/<f> and t/<t> with the exponential tail fits and the force-traction scatter (Spearman,
Jaccard of the top 10 %); force and traction chains (Peters et al.) with their statistics; the system stress and
fabric tensors; the statistics as time series (plots and a table).

Every figure draws the particles with ``tracdem.plot.networks.draw_particles`` and the outlines of
``shape_outlines``: circles for spheres, the projected convex hulls of polyhedra, both in a mixed scene. Figures
are laid out for a 1,400 px wide window at 100 % zoom (``dpi`` CSS pixels per figure inch, fonts of 11 pt), and
PNGs are rendered at ``pixel_ratio`` times that for sharp pictures on high-density screens.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io
import json
import os
import struct
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from tracdem.analysis.quantities import NETWORKS, QUANTITIES, contact_values, pretty_unit

#: widest figure (inches): at the default 100 CSS px per inch it fits a 1,400 px window without scrolling
MAX_FIGURE_WIDTH = 13.0
#: the report's figure fonts (pt): 11 pt at 100 px per inch is about 15 px on the page
FONT_SIZE = 11.0

_CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 1.2em auto; max-width: 1400px;
       padding: 0 1em; color: #222; line-height: 1.45; font-size: 16px; }
h1 { font-size: 1.7em; margin: 0.2em 0 0.1em; } h2 { border-bottom: 1px solid #ccc; margin-top: 1.8em; }
h3 { margin: 1.2em 0 0.4em; }
.sub { color: #555; margin-top: 0; overflow-wrap: anywhere; }
nav { font-size: 0.95em; margin: 0.4em 0 0.8em; } nav a { margin-right: 1.1em; color: #225; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.95em; }
th, td { border: 1px solid #ddd; padding: 3px 9px; text-align: right; vertical-align: top; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
td.u { color: #555; text-align: left; white-space: nowrap; }
td { overflow-wrap: anywhere; }
.scroll { max-width: 100%; overflow-x: auto; }
figure { margin: 0.8em 0; max-width: 100%; }
figure img { display: block; max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { color: #444; font-size: 0.95em; max-width: 70em; }
pre { background: #f7f7f7; border: 1px solid #e3e3e3; padding: 0.8em; overflow-x: auto; font-size: 0.9em; }
.grid { display: flex; flex-wrap: wrap; gap: 1.5em; align-items: flex-start; } .grid > div { flex: 0 1 auto; }
.netrow { display: flex; flex-wrap: wrap; gap: 1.5em; align-items: flex-start; margin: 0.6em 0 1.4em; }
.netrow > figure { margin: 0; flex: 0 1 auto; } .netrow > .side { flex: 1 1 18em; max-width: 30em; }
.side h3 { margin-top: 0.2em; } .side p { margin: 0.4em 0; }
details > summary { cursor: pointer; color: #225; font-weight: 600; }
"""


def _thin_ticks(fig) -> None:
    """Fewer x ticks on the pictures' (equal-aspect) axes, about one per inch, so that labels such as "-0.0075"
    never run into each other on a narrow panel (the widths are those of the subplot grid, before the layout
    makes room for colour bars and labels: a little more than the final ones, hence the inch)."""
    from matplotlib.ticker import MaxNLocator

    width = fig.get_size_inches()[0]
    for ax in fig.axes:
        if ax.get_label() != "<colorbar>" and ax.get_aspect() == 1.0:
            ax.xaxis.set_major_locator(MaxNLocator(nbins=max(2, int(ax.get_position().width * width / 1.0)),
                                                   steps=[1, 2, 2.5, 5, 10]))


def _b64(fig, fmt: str, dpi: float, pixel_ratio: float = 1.0) -> tuple[str, tuple[int, int]]:
    """The figure as a data URI, and its size on the page in CSS px (``dpi`` px per inch). A PNG is rendered at
    ``pixel_ratio`` times that and cropped to what is drawn; an SVG keeps the figure's size."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    if fmt == "png":
        _thin_ticks(fig)
        fig.savefig(buf, format="png", dpi=dpi * pixel_ratio, bbox_inches="tight", pad_inches=0.06)
        raw = buf.getvalue()
        wpx, hpx = struct.unpack(">II", raw[16:24])  # the IHDR chunk
        size = (int(round(wpx / pixel_ratio)), int(round(hpx / pixel_ratio)))
    else:
        fig.savefig(buf, format=fmt, dpi=dpi)
        raw = buf.getvalue()
        w, h = fig.get_size_inches()
        size = (int(round(w * dpi)), int(round(h * dpi)))
    plt.close(fig)
    mime = "image/svg+xml" if fmt == "svg" else "image/png"
    return f"data:{mime};base64," + base64.b64encode(raw).decode("ascii"), size


def _img(image: tuple[str, tuple[int, int]], caption: str, alt: str, cls: str = "") -> str:
    uri, (w, h) = image
    c = f' class="{cls}"' if cls else ""
    return (f'<figure{c}><img src="{uri}" width="{w}" height="{h}" alt="{html.escape(alt)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _table(rows: list[list[Any]], header: list[str] | None = None, left_cols: int = 1,
           unit_col: int | None = None) -> str:
    def cell(i: int, v: Any, tag: str) -> str:
        cls = ' class="u"' if (unit_col is not None and i == unit_col and tag == "td") else \
            ' class="l"' if i < left_cols or (unit_col is not None and i == unit_col) else ""
        return f"<{tag}{cls}>{html.escape(_cell(v))}</{tag}>"

    out = ["<table>"]
    if header:
        out.append("<tr>" + "".join(cell(i, h, "th") for i, h in enumerate(header)) + "</tr>")
    for r in rows:
        out.append("<tr>" + "".join(cell(i, v, "td") for i, v in enumerate(r)) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _cell(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "-" if not np.isfinite(v) else f"{v:.5g}"
    if isinstance(v, (np.floating,)):
        return _cell(float(v))
    if isinstance(v, np.integer):
        return str(int(v))
    return str(v)


def _g(v: float, digits: int = 4) -> str:
    return f"{float(v):.{digits}g}"


def _evenly(n: int, m: int) -> list[int]:
    if n <= m:
        return list(range(n))
    return sorted({int(round(x)) for x in np.linspace(0, n - 1, m)})


# ---------------------------------------------------------------------------------------------- figures
def _rc():
    """matplotlib settings of the report's figures: fonts readable at 100 % zoom."""
    import matplotlib

    return matplotlib.rc_context({"font.size": FONT_SIZE, "axes.titlesize": FONT_SIZE, "axes.labelsize": FONT_SIZE,
                                  "xtick.labelsize": FONT_SIZE - 1, "ytick.labelsize": FONT_SIZE - 1,
                                  "legend.fontsize": FONT_SIZE - 1, "figure.titlesize": FONT_SIZE + 1})


def _distribution_figure(frame, walls: bool):
    import matplotlib.pyplot as plt

    from tracdem.analysis.stats import distribution, exponential_tail, normalized, spearman, top_fraction_jaccard

    mask = np.ones(len(frame.contacts), bool) if walls else np.asarray(frame.contacts.j) >= 0
    f = contact_values(frame, "force")[mask]
    t = contact_values(frame, "traction")[mask]
    fig, axes = plt.subplots(1, 3, figsize=(MAX_FIGURE_WIDTH, 4.0), layout="constrained")
    for ax, vals, name in ((axes[0], f, "force"), (axes[1], t, "traction")):
        x = normalized(vals)
        sym = "f / <f>" if name == "force" else "t / <t>"
        if x.size:
            centres, pdf = distribution(x, bins=min(30, max(5, x.size // 5)))
            ax.semilogy(centres[pdf > 0], pdf[pdf > 0], "o", ms=4, label="contacts")
            fit = exponential_tail(x)
            if np.isfinite(fit.beta):
                xx = np.linspace(fit.x0, max(float(x.max()), fit.x0 + 1e-9), 50)
                ax.semilogy(xx, fit.pdf(xx), "-", label=f"exp. tail, beta = {fit.beta:.3g}")
            ax.legend()
        ax.set_xlabel(f"{sym} (-)")
        ax.set_ylabel("probability density (-)")
        ax.set_title(f"{name} distribution ({x.size} contacts)")
    ax = axes[2]
    ok = np.isfinite(f) & np.isfinite(t) & (f > 0) & (t > 0)
    if np.any(ok):
        ax.loglog(f[ok], t[ok], ".", ms=4, alpha=0.6)
    rho = spearman(f, t)
    jac = top_fraction_jaccard(f, t, 0.1)
    ax.set_xlabel(QUANTITIES["force"].axis_label)
    ax.set_ylabel(QUANTITIES["traction"].axis_label)
    ax.set_title(f"force vs traction: Spearman rho = {rho:.3f}\nJaccard index of the top 10 % = {jac:.3f}")
    return fig


def _series_figure(rows: list[dict[str, float]]):
    import matplotlib.pyplot as plt

    from tracdem.analysis.stats import STATS_UNITS

    t = np.array([r["time"] for r in rows])
    panels = [
        ("coordination number", [("coordination", "particles"), ("coordination_walls", "with walls")]),
        ("mean force", [("mean_force", "<|F|>"), ("max_force", "max |F|")]),
        ("mean traction", [("mean_traction", "<|F|/A>"), ("max_traction", "max |F|/A")]),
        ("force vs traction", [("spearman_force_traction", "Spearman rho"),
                               ("jaccard_top10_force_traction", "Jaccard top 10 %")]),
        ("system stress", [("stress_xx", "xx"), ("stress_yy", "yy"), ("stress_zz", "zz"), ("pressure", "p")]),
        ("chains", [("force_chains", "force chains"), ("traction_chains", "traction chains")]),
    ]
    fig, axes = plt.subplots(2, 3, figsize=(MAX_FIGURE_WIDTH, 6.6), layout="constrained", sharex=True)
    for ax, (title, series) in zip(axes.ravel(), panels):
        unit = STATS_UNITS.get(series[0][0], "-")
        for key, label in series:
            y = np.array([r.get(key, np.nan) for r in rows], dtype=float)
            ax.plot(t, y, "o-" if t.size < 30 else "-", ms=3, label=label)
        ax.set_title(title)
        ax.set_ylabel(f"{title} ({pretty_unit(unit)})")
        ax.legend()
        if ax in axes[-1]:
            ax.set_xlabel("time (s)")
    return fig


def _scene_aspect(frames, plane: Any, outlines: Any = None) -> float:
    """Height / width of the region the figures show (the union over ``frames``)."""
    from tracdem.plot.networks import _union_limits

    (x0, x1), (y0, y1) = _union_limits(list(frames), plane, outlines)
    return float(np.clip((y1 - y0) / max(x1 - x0, 1e-300), 0.05, 20.0))


def _network_panel_size(aspect: float) -> float:
    """Width (in) of one network panel on its own row: at most 8 in wide and about 6 in tall."""
    return float(np.clip(6.0 / aspect, 3.0, 8.0))


# ---------------------------------------------------------------------------------------------- the run table
#: root attributes of results.h5 that the run table names (label, unit); they have no unit attribute of their own
ROOT_ATTRIBUTES: dict[str, tuple[str, str]] = {
    "dt": ("time step dt", "s"),
    "end_time": ("end time", "s"),
    "output_interval": ("output interval", "s"),
    "checkpoint_interval": ("checkpoint interval", "s"),
    "skin": ("neighbour-list skin", "m"),
    "max_speed": ("speed limit", "m/s"),
    "seed": ("seed", "-"),
    "sort_every": ("steps between memory reorderings", "-"),
    "device": ("device", "-"),
    "capacity": ("particle slots (capacity)", "-"),
    "tracdem_version": ("tracdem version", "-"),
}
_SHOWN_ELSEWHERE = {"scenario_toml", "materials", "walls", "n_walls", "format", "format_version"}


def _unit(res, path: str, default: str = "-") -> str:
    """The ``unit`` attribute of dataset ``path`` of the results file (``default`` where it has none)."""
    try:
        u = res.h5[path].attrs.get("unit")
    except (KeyError, ValueError, OSError, AttributeError):
        return default
    if isinstance(u, bytes):
        u = u.decode("utf-8", "replace")
    u = "" if u is None else str(u)
    return u if u and u != "unspecified" else default


def _json_list(v: Any) -> list:
    if isinstance(v, str) and v.startswith("["):
        try:
            return list(json.loads(v))
        except ValueError:
            return [v]
    return [] if v is None else [v]


def _range(a: np.ndarray, digits: int = 4) -> str:
    a = np.asarray(a, dtype=np.float64)
    a = a[np.isfinite(a)]
    if not a.size:
        return "-"
    lo, hi = _g(float(a.min()), digits), _g(float(a.max()), digits)
    return lo if lo == hi else f"{lo} .. {hi}"


def _run_rows(res) -> tuple[list[list[Any]], list[list[Any]]]:
    """The run tables, [quantity, value, unit] rows with units from the file's ``unit`` attributes: the run (frames,
    times, counts) and the set-up (materials, particles, walls, the file)."""
    from tracdem.core.frame import CONTACT_KINDS

    n = len(res)
    attrs = res.attrs
    static = res.static
    rows: list[list[Any]] = [["frames", n, "-"]]
    if n:
        times, steps = res.times, res.steps
        tu = pretty_unit(_unit(res, "frames/time", "s"))
        rows.append(["time", f"{_g(times[0], 6)} .. {_g(times[-1], 6)}", tu])
        if n > 1:
            rows.append(["time between frames", _range(np.diff(times)), tu])
        rows.append(["solver steps", f"{int(steps[0])} .. {int(steps[-1])}", "-"])
    for key in ("dt",):
        if attrs.get(key) is not None:
            label, unit = ROOT_ATTRIBUTES[key]
            rows.append([label, _g(attrs[key]), unit])
    if n:
        npart, ncont = res.n_particles, res.n_contacts
        rows.append(["particles (first, last, max)",
                     f"{int(npart[0]):,}, {int(npart[-1]):,}, {int(npart.max()):,}", "-"])
        rows.append(["contacts per frame (min, mean, max)",
                     f"{int(ncont.min()):,}, {float(ncont.mean()):,.1f}, {int(ncont.max()):,}", "-"])
        kinds = np.bincount(np.asarray(res.contacts(n - 1).kind, np.int64).clip(0), minlength=len(CONTACT_KINDS))
        rows.append(["contact kinds (last frame)", ", ".join(
            f"{CONTACT_KINDS.get(k, str(k))} {int(c)}" for k, c in enumerate(kinds) if c) or "none", "-"])
        ke = res.kinetic_energy
        rows.append(["kinetic energy (last frame)", _g(ke[-1]),
                     pretty_unit(_unit(res, "frames/kinetic_energy", "J"))])
    run, rows = rows, []
    materials = _json_list(attrs.get("materials"))
    dens = np.asarray(static.get("material_density", []), dtype=np.float64).ravel()
    du = pretty_unit(_unit(res, "static/material_density", "kg/m^3"))
    for k, name in enumerate(materials or range(dens.size)):
        rows.append([f"density of material {name}" if materials else f"density of material #{k}",
                     _g(dens[k]) if k < dens.size else "-", du])
    # particle sizes and shapes (the ids of every particle slot)
    shape_of = np.asarray(static.get("particle_shape", []), dtype=np.int64).ravel()
    radius = np.asarray(static.get("radius", []), dtype=np.float64).ravel()
    mass = np.asarray(static.get("mass", []), dtype=np.float64).ravel()
    ru = pretty_unit(_unit(res, "static/radius", "m"))
    mu = pretty_unit(_unit(res, "static/mass", "kg"))
    spheres = shape_of < 0 if shape_of.size == radius.size else np.ones(radius.size, bool)
    if radius.size and np.any(spheres):
        rows.append([f"sphere radius ({int(spheres.sum())} spheres)", _range(radius[spheres]), ru])
    if "shape_vertex_start" in static:
        start = np.asarray(static["shape_vertex_start"], np.int64)
        vol = np.asarray(static.get("shape_volume", np.full(start.size - 1, np.nan)), np.float64)
        vu = pretty_unit(_unit(res, "static/shape_volume", "m^3"))
        used = np.bincount(shape_of[shape_of >= 0], minlength=vol.size) if shape_of.size else np.zeros(vol.size)
        for k in range(vol.size):
            rows.append([f"volume of shape #{k} ({int(start[k + 1] - start[k])} vertices, {int(used[k])} "
                         f"particles)", _g(vol[k]), vu])
        if np.any(~spheres):
            rows.append(["bounding radius of the polyhedra", _range(radius[~spheres]), ru])
    if mass.size:
        rows.append(["particle mass", _range(mass), mu])
    walls = _json_list(attrs.get("walls"))
    rows.append(["walls", f"{len(walls)}: " + ", ".join(map(str, walls)) if walls else
                 str(attrs.get("n_walls", 0)), "-"])
    for key in sorted(attrs):
        if key in _SHOWN_ELSEWHERE or key == "dt":
            continue
        v = attrs[key]
        label, unit = ROOT_ATTRIBUTES.get(key, (key, "-" if isinstance(v, (str, bool)) else "unspecified"))
        if isinstance(v, np.ndarray):
            v = np.array2string(v, threshold=20)
        elif isinstance(v, str) and v.startswith("["):
            v = ", ".join(map(str, _json_list(v)))
        elif isinstance(v, float):
            v = _g(v, 6)
        rows.append([label, v, pretty_unit(unit)])
    if attrs.get("format") is not None:
        rows.append(["file format", f"{attrs['format']} version {attrs.get('format_version', '?')}", "-"])
    return run, rows


def _value_rows(values: np.ndarray, unit: str) -> list[list[Any]]:
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    u = pretty_unit(unit)
    if not v.size:
        return [["min, median, mean, max", "-", u]]
    return [["min", float(v.min()), u], ["median", float(np.median(v)), u], ["mean", float(v.mean()), u],
            ["max", float(v.max()), u]]


def _network_side(frame, name: str, threshold: Any = None) -> str:
    """The table beside a network's figure: what it shows, in numbers with units."""
    from tracdem.analysis.quantities import above_threshold, speeds, threshold_value

    if name == "speed":
        v = speeds(frame)
        rows = [["particles", len(frame.particles), "-"]] + _value_rows(v, "m/s")
        rows.append(["kinetic energy", float(frame.kinetic_energy), "J"])
        head = "<h3>speed |v|</h3><p>Particles filled by their speed.</p>"
        return head + _table(rows, ["", "value", "unit"], unit_col=2)
    q = QUANTITIES[name]
    vals = contact_values(frame, name)
    keep = above_threshold(vals, threshold)
    j = np.asarray(frame.contacts.j)
    rows = [["contacts drawn", int(keep.sum()), "-"],
            ["particle-particle", int(np.sum(keep & (j >= 0))), "-"],
            ["particle-wall", int(np.sum(keep & (j < 0))), "-"]]
    if threshold is not None:
        rows.insert(0, [f"threshold ({threshold})", float(threshold_value(vals, threshold)), pretty_unit(q.unit)])
    rows += _value_rows(vals[keep], q.unit)
    head = f"<h3>{html.escape(q.label)} {html.escape(q.symbol)}</h3>"
    if threshold is not None:
        head += f"<p>Only the contacts above the {html.escape(str(threshold))}.</p>"
    return head + _table(rows, ["", "value", "unit"], unit_col=2)


def _network_row(image, caption: str, alt: str, side: str) -> str:
    return f'<div class="netrow">{_img(image, caption, alt)}<div class="side">{side}</div></div>'


# ---------------------------------------------------------------------------------------------- report
def write_report(
    results_dir: str | os.PathLike,
    out_html: str | os.PathLike,
    *,
    frame: Any = None,
    plane: str = "xy",
    sequence_frames: int = 5,
    max_stats_frames: int = 200,
    threshold: Any = "mean",
    walls: bool = False,
    chains: bool = True,
    dpi: float = 100,
    pixel_ratio: float = 2.0,
    title: str | None = None,
) -> Path:
    """Write the HTML report (see the module docstring) and return its path.

    ``frame``: the frame of the network figures (None = last, or a time in s). ``sequence_frames``: how many
    frames, evenly spaced, in the row over time. ``max_stats_frames``: at most this many frames (evenly spaced)
    enter the statistics time series. ``threshold``: of the strong networks. ``walls``: include wall contacts in
    the contact statistics (the figures always show them). ``dpi``: CSS pixels per figure inch on the page;
    ``pixel_ratio``: PNG pixels per CSS pixel.
    """
    with _rc():
        return _write_report(results_dir, out_html, frame=frame, plane=plane, sequence_frames=sequence_frames,
                             max_stats_frames=max_stats_frames, threshold=threshold, walls=walls, chains=chains,
                             dpi=dpi, pixel_ratio=pixel_ratio, title=title)


def _write_report(results_dir, out_html, *, frame, plane, sequence_frames, max_stats_frames, threshold, walls,
                  chains, dpi, pixel_ratio, title) -> Path:
    from tracdem.analysis.chains import compare_chains, find_chains
    from tracdem.analysis.commands import select_frames
    from tracdem.analysis.stats import STATS_UNITS, column_name, fabric_tensor, statistics_series
    from tracdem.analysis.stress import principal_stresses, system_stress
    from tracdem.io.results import open_results
    from tracdem.plot.networks import draw_chains, plot_networks, plot_sequence, shape_outlines

    import matplotlib.pyplot as plt

    def png(fig):
        return _b64(fig, "png", dpi, pixel_ratio)

    def svg(fig):
        return _b64(fig, "svg", dpi)

    out_html = Path(out_html)
    parts: list[str] = []
    nav: list[tuple[str, str]] = [("run", "Run")]
    with open_results(results_dir) as res:
        n = len(res)
        toml_text = res.scenario_toml
        scen_title = ""
        if toml_text:
            try:
                scen_title = str(tomllib.loads(toml_text).get("title", ""))
            except tomllib.TOMLDecodeError:
                scen_title = ""
        heading = title or scen_title or Path(results_dir).name
        now = _dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")

        # ---- the run
        parts.append('<h2 id="run">Run</h2>')
        run_rows, setup_rows = _run_rows(res)
        parts.append('<div class="grid">' + "".join(
            "<div>" + _table(r, [h, "value", "unit"], unit_col=2) + "</div>"
            for r, h in ((run_rows, "run"), (setup_rows, "set-up")) if r) + "</div>")
        if toml_text:
            nlines = len(toml_text.strip().splitlines())
            parts.append(f"<details><summary>scenario (TOML, {nlines} lines)</summary>"
                         f"<pre>{html.escape(toml_text)}</pre></details>")
        if n == 0:
            parts.append("<p>The results file has no frames.</p>")
        else:
            k = select_frames(res.times, frame)[0]
            fr = res.frame(k)
            outlines = shape_outlines(res.static)
            aspect = _scene_aspect([fr], plane, outlines)
            panel = _network_panel_size(aspect)
            nav.append(("networks", "Networks"))
            parts.append(f'<h2 id="networks">Networks at t = {fr.time:.6g} s (frame {k})</h2>')
            parts.append(
                "<p>Every contact is a segment from the centre of particle i to the contact point and on to "
                "the centre of particle j (wall contacts: to the contact point), coloured and widened by the "
                "contact's total force |F|, area A or traction |F|/A (the weakest contact drawn 0.6 pt wide). "
                "Particles are drawn with their true outlines (polyhedra as the projection of their vertices). "
                f"Projection on the {html.escape(str(plane))} plane.</p>")
            fig = plot_networks(fr, (), speed=True, plane=plane, dpi=dpi, outlines=outlines, panel_size=panel)
            parts.append(_network_row(png(fig), f"speed of the particles at t = {fr.time:.6g} s",
                                      "speed picture", _network_side(fr, "speed")))
            for name in NETWORKS:
                fig = plot_networks(fr, (name,), plane=plane, dpi=dpi, outlines=outlines, panel_size=panel)
                parts.append(_network_row(png(fig), f"{QUANTITIES[name].label} network at t = {fr.time:.6g} s",
                                          f"{name} network", _network_side(fr, name)))
            if threshold is not None:
                parts.append(f'<h3 id="strong">Strong networks: contacts above the {html.escape(str(threshold))}'
                             "</h3>")
                for name in ("force", "traction"):
                    fig = plot_networks(fr, (name,), plane=plane, threshold=threshold, dpi=dpi, outlines=outlines,
                                        panel_size=panel)
                    parts.append(_network_row(
                        png(fig), f"strong {QUANTITIES[name].label} network: contacts above the {threshold}",
                        f"strong {name} network", _network_side(fr, name, threshold)))
            seq = _evenly(n, max(1, int(sequence_frames)))
            if len(seq) > 1:
                nav.append(("time", "Over time"))
                parts.append('<h2 id="time">Over time</h2>')
                seq_frames = [res.frame(i) for i in seq]
                a = _scene_aspect(seq_frames, plane, outlines)
                ps = float(min(3.6, (MAX_FIGURE_WIDTH - 1.4) / len(seq), 4.0 / a))
                fig = plot_sequence(seq_frames, None, ("force", "traction"), speed=True, plane=plane, dpi=dpi,
                                    panel_size=ps, outlines=outlines)
                when = ", ".join(f"{res.times[i]:.4g}" for i in seq)
                parts.append(_img(png(fig), f"speed, force and traction networks at t = {when} s; colour limits "
                                  "shared by a row", "sequence over time"))

            nav.append(("distributions", "Distributions"))
            parts.append('<h2 id="distributions">Distributions</h2>')
            which = "particle-particle" if not walls else "all"
            parts.append(_img(svg(_distribution_figure(fr, walls)),
                              f"{which} contacts of the frame; exponential tail fitted beyond the mean by maximum "
                              "likelihood", "distributions"))

            # ---- stress and fabric
            nav.append(("stress", "Stress and fabric"))
            parts.append('<h2 id="stress">Stress and fabric</h2>')
            density = res.static.get("material_density")
            if density is not None and np.size(density) and np.all(np.asarray(density) > 0):
                density = np.asarray(density, dtype=np.float64)
            else:
                density = None
            sig = system_stress(fr)
            phi = fabric_tensor(fr, walls=walls)
            w, _ = principal_stresses(sig)
            axes_ = "xyz"
            rows_t = [[axes_[a]] + [float(sig[a, b]) for b in range(3)] + [float(phi[a, b]) for b in range(3)]
                      for a in range(3)]
            parts.append('<div class="grid"><div>')
            parts.append(_table(rows_t, ["", "sigma_x (Pa)", "sigma_y (Pa)", "sigma_z (Pa)", "phi_x (-)",
                                         "phi_y (-)", "phi_z (-)"]))
            parts.append(f"<p>Luding stress of the particles' bounding box (compression positive), principal "
                         f"values {', '.join(f'{v:.4g}' for v in w)} Pa; Satake fabric tensor phi (trace 1).</p>")
            parts.append("</div></div>")

            # ---- chains
            if chains:
                nav.append(("chains", "Chains"))
                parts.append('<h2 id="chains">Force and traction chains</h2>')
                fc = find_chains(fr, weighting="force", density=density)
                tc = find_chains(fr, weighting="traction", density=density)
                cw = float(min(5.0, (MAX_FIGURE_WIDTH - 1.0) / 2.0, 5.6 / aspect))
                ch = float(np.clip(cw * aspect, 0.4 * cw, 1.6 * cw)) + 0.9
                fig, axs = plt.subplots(1, 2, figsize=(2 * cw + 1.0, ch), sharex=True, sharey=True,
                                        layout="constrained")
                draw_chains(axs[0], fr, fc, plane=plane, outlines=outlines)
                draw_chains(axs[1], fr, tc, plane=plane, outlines=outlines)
                axs[1].set_ylabel("")
                parts.append(_img(png(fig),
                                  "chains after Peters et al. (2005): particles whose major principal stress is "
                                  "at least the mean, linked along branch vectors within 45 degrees of both "
                                  "particles' major directions, at least 3 particles; right: the same on the "
                                  "traction-weighted stress", "chains"))
                cmp = compare_chains(fc, tc)
                srows = []
                for label, key, unit in (("chains", "n_chains", "-"),
                                         ("particles in chains", "n_chain_particles", "-"),
                                         ("mean length", "mean_length", "particles"),
                                         ("max length", "max_length", "particles"),
                                         ("mean angle to y", "mean_angle", "deg"),
                                         ("std of the angle", "std_angle", "deg")):
                    srows.append([label, fc.summary()[key], tc.summary()[key], unit])
                srows.append(["length distribution (length: count)", _dist(fc.length_distribution()),
                              _dist(tc.length_distribution()), "-"])
                parts.append(_table(srows, ["", "force chains", "traction chains", "unit"], unit_col=3))
                parts.append(f"<p>Overlap: Jaccard index of the chain particles {cmp['particle_jaccard']:.3g}, "
                             f"of the chain links {cmp['link_jaccard']:.3g}.</p>")

            # ---- time series
            nav.append(("statistics", "Statistics over time"))
            parts.append('<h2 id="statistics">Statistics over time</h2>')
            idx = _evenly(n, max(1, int(max_stats_frames)))
            rows = statistics_series(res, idx, walls=walls, chains=chains)
            if len(rows) > 1:
                parts.append(_img(svg(_series_figure(rows)), f"{len(rows)} frames", "time series"))
            last = rows[-1]
            srows = [[kk, last.get(kk, float("nan")), pretty_unit(STATS_UNITS[kk])] for kk in STATS_UNITS]
            per = -(-len(srows) // 3)  # three tables side by side
            parts.append(f"<p>The statistics of frame {int(last.get('frame', idx[-1]))} (t = "
                         f"{last.get('time', float('nan')):.6g} s), the last in the series:</p>")
            parts.append('<div class="grid">' + "".join(
                "<div>" + _table(srows[a:a + per], ["statistic", "value", "unit"], unit_col=2) + "</div>"
                for a in range(0, len(srows), per)) + "</div>")
            header = [column_name(kk) for kk in STATS_UNITS]
            parts.append(f"<details><summary>every frame ({len(rows)} rows)</summary>")
            parts.append('<div class="scroll">' + _table([[r.get(kk, float("nan")) for kk in STATS_UNITS]
                                                          for r in rows], header, left_cols=0) + "</div>")
            parts.append("</details>")
        path_text = html.escape(str(res.path))

    top = [f"<h1>{html.escape(heading)}</h1>",
           f'<p class="sub">tracdem report of <code>{path_text}</code>, {now}</p>',
           "<nav>" + "".join(f'<a href="#{a}">{html.escape(t)}</a>' for a, t in nav) + "</nav>"]
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{html.escape(heading)} - tracdem report</title><style>{_CSS}</style></head><body>\n"
            + "\n".join(top + parts) + "\n</body></html>\n")
    out_html.parent.mkdir(parents=True, exist_ok=True)
    out_html.write_text(page, encoding="utf-8")
    return out_html


def _dist(d: dict[int, int]) -> str:
    return ", ".join(f"{k}: {v}" for k, v in d.items()) or "-"


__all__ = ["FONT_SIZE", "MAX_FIGURE_WIDTH", "ROOT_ATTRIBUTES", "write_report"]
