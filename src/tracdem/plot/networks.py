"""Figures of the force, area and traction networks (matplotlib; PNG, SVG, GIF / MP4).

Every contact is drawn as two segments, from the centre of particle ``i`` to the contact point and from there
to the centre of particle ``j``, both coloured (and, with ``widen``, widened) by the contact's value of the
chosen quantity (``force`` = total ``|F|`` in N, ``area`` in m^2, ``traction`` = ``|F| / A`` in Pa, or any
name of ``tracdem.analysis.quantities.QUANTITIES``). A wall contact has a single segment, from the centre of
``i`` to the contact point. Everything is projected onto a plane (default ``"xy"``, the paper's view with ``y``
up; any ordered pair of ``x``, ``y``, ``z``, or a pair of 3-vectors ``(u, v)``). Particle outlines are drawn
underneath, by ``draw_particles`` in every figure: circles of the particles' radii, or polygons from ``outlines``
(for polyhedra: a callable ``outlines(frame)`` or a sequence with, per particle, world-frame vertices ``(k, 3)``
whose projected convex hull is drawn, a ready ``(k, 2)`` polygon in the plane's coordinates, or ``None`` for a
sphere, drawn as its circle; ``shape_outlines(results.static)`` gives the callable for a results file, spheres
and polyhedra mixed). A contact's line is never thinner than ``MIN_CONTACT_WIDTH`` (0.6 pt), so the weakest
contact of a network stays visible.

Main entry points: ``draw_network`` (one panel), ``draw_speed`` (particles coloured by speed, the paper's left
column), ``plot_networks`` (the networks of one frame side by side with a shared layout, one colour bar each),
``plot_sequence`` (a row of frames per quantity over time), ``write_animation`` (GIF with Pillow, MP4 with
ffmpeg) and ``save_figure``.
"""

from __future__ import annotations

import os
import shutil
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tracdem.analysis.quantities import (
    NETWORKS, above_threshold, contact_values, load_frame, particle_rows, quantity, speeds,
)
from tracdem.core.frame import Frame

AXES = {"x": 0, "y": 1, "z": 2}
NETWORK_CMAP = "turbo"
#: the thinnest line of a contact (points): the smallest value of a network is drawn this wide, not thinner
MIN_CONTACT_WIDTH = 0.6
#: vertices of the polygon that stands for a sphere's circle among polyhedra
CIRCLE_VERTICES = 48


def _mpl():
    """matplotlib and pyplot (the backend is matplotlib's choice: Agg where there is no display)."""
    import matplotlib
    import matplotlib.pyplot as plt

    return matplotlib, plt


# ---------------------------------------------------------------------------------------------- projection
def plane_basis(plane: Any = "xy") -> tuple[np.ndarray, tuple[str, str]]:
    """``(2, 3)`` matrix whose rows are the plane's in-plane axes, and the axis labels."""
    if isinstance(plane, str):
        s = plane.strip().lower()
        if len(s) != 2 or s[0] not in AXES or s[1] not in AXES or s[0] == s[1]:
            raise ValueError(f"plane must be two different letters of x, y, z (e.g. 'xy'), got {plane!r}")
        m = np.zeros((2, 3))
        m[0, AXES[s[0]]] = 1.0
        m[1, AXES[s[1]]] = 1.0
        return m, (f"{s[0]} (m)", f"{s[1]} (m)")
    m = np.asarray(plane, dtype=np.float64).reshape(2, 3)
    m = m / np.linalg.norm(m, axis=1, keepdims=True)
    return m, ("u (m)", "v (m)")


def project(points: np.ndarray, plane: Any = "xy") -> np.ndarray:
    """(n, 2) coordinates of the (n, 3) ``points`` in the plane."""
    m, _ = plane_basis(plane)
    return np.asarray(points, dtype=np.float64).reshape(-1, 3) @ m.T


def convex_hull_2d(pts: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of (k, 2) points, counter-clockwise (monotone chain)."""
    p = np.unique(np.asarray(pts, dtype=np.float64).reshape(-1, 2), axis=0)
    if p.shape[0] < 3:
        return p

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[np.ndarray] = []
    for q in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    upper: list[np.ndarray] = []
    for q in p[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])


def shape_outlines(static: dict) -> Any:
    """Outlines of polyhedra from a results file's static data (``particle_shape``, ``shape_vertices``,
    ``shape_vertex_start``): a callable giving, per particle of a frame, its world-frame vertices, or ``None``
    for a sphere (``particle_shape == -1``: drawn as its circle, so mixed scenes show both). ``None`` when the run
    has only spheres (the outlines are then circles)."""
    if "shape_vertices" not in static:
        return None
    from scipy.spatial.transform import Rotation

    shape_of = np.asarray(static["particle_shape"], np.int64)
    verts = np.asarray(static["shape_vertices"], np.float64)
    start = np.asarray(static["shape_vertex_start"], np.int64)

    def outlines(frame: Frame) -> list[np.ndarray]:
        p = frame.particles
        rot = Rotation.from_quat(np.asarray(p.orientation, np.float64).reshape(-1, 4)) if len(p) else None
        out: list[np.ndarray | None] = []
        for row, pid in enumerate(np.asarray(p.id, np.int64)):
            s = int(shape_of[pid]) if 0 <= pid < shape_of.size else -1
            if s < 0:  # a sphere
                out.append(None)
            else:
                out.append(rot[row].apply(verts[start[s]:start[s + 1]]) + p.position[row])
        return out

    return outlines


def circle_polygon(centre: np.ndarray, radius: float, n: int = CIRCLE_VERTICES) -> np.ndarray:
    """(n, 2) polygon of the circle of ``radius`` around the 2-D ``centre``."""
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.asarray(centre, np.float64).reshape(1, 2) + float(radius) * np.column_stack([np.cos(a), np.sin(a)])


def outline_polygons(frame: Frame, outlines: Any, plane: Any = "xy") -> list[np.ndarray]:
    """The 2-D polygons of ``outlines`` (callable or sequence, see the module docstring) for every particle; a
    ``None`` entry (a sphere) gives the circle of the particle's radius."""
    items = outlines(frame) if callable(outlines) else outlines
    items = list(items)
    if len(items) != len(frame.particles):
        raise ValueError(f"outlines: expected one entry per particle ({len(frame.particles)}), got {len(items)}")
    out = []
    p = frame.particles
    for row, v in enumerate(items):
        if v is None:
            centre = project(np.asarray(p.position, np.float64).reshape(-1, 3)[row], plane)[0]
            out.append(circle_polygon(centre, float(np.asarray(p.radius, np.float64)[row])))
            continue
        v = np.asarray(v, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] not in (2, 3):
            raise ValueError(f"an outline must be (k, 3) vertices or a (k, 2) polygon, got shape {v.shape}")
        out.append(convex_hull_2d(project(v, plane)) if v.shape[1] == 3 else v)
    return out


# ---------------------------------------------------------------------------------------------- panels
@dataclass
class NetworkArtists:
    """What ``draw_network`` drew: the segments (``lines``, two per particle contact and one per wall contact,
    in contact order), the contact rows drawn, their values, the colour norm and the colour bar (or None)."""

    quantity: str
    lines: Any  # matplotlib LineCollection
    contacts: np.ndarray  # (k,) rows of frame.contacts drawn
    values: np.ndarray  # (k,) their values
    segment_contacts: np.ndarray  # (s,) row of frame.contacts of each segment
    norm: Any
    colorbar: Any = None
    particles: Any = None


def _limits(frame: Frame, plane: Any, pad: float = 0.03,
            outlines: Any = None) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axes limits that hold every particle: its circle, or with ``outlines`` its polygon (so polyhedra fill the
    view rather than their bounding spheres)."""
    p = frame.particles
    if len(p) == 0:
        return (0.0, 1.0), (0.0, 1.0)
    if outlines is not None:
        pts = np.vstack(outline_polygons(frame, outlines, plane))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    else:
        xy = project(p.position, plane)
        r = np.asarray(p.radius, dtype=np.float64)[:, None]
        lo, hi = (xy - r).min(axis=0), (xy + r).max(axis=0)
    span = np.maximum(hi - lo, 1e-12)
    lo, hi = lo - pad * span, hi + pad * span
    return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))


def _setup_axes(ax, frame: Frame, plane: Any, limits=None, outlines: Any = None) -> None:
    _, labels = plane_basis(plane)
    ax.set_aspect("equal")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    (x0, x1), (y0, y1) = limits if limits is not None else _limits(frame, plane, outlines=outlines)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)


def draw_particles(
    ax, frame: Frame, *, plane: Any = "xy", outlines: Any = None, values: np.ndarray | None = None,
    cmap: Any = None, norm: Any = None, facecolor: Any = "none", edgecolor: Any = "0.6", linewidth: float = 0.5,
    zorder: float = 1.0,
):
    """Particle outlines (circles, or the ``outlines`` polygons: see the module docstring), optionally filled by
    ``values``. The one function that draws particles, in every figure of this module."""
    from matplotlib.collections import EllipseCollection, PolyCollection

    p = frame.particles
    if outlines is not None:
        coll = PolyCollection(outline_polygons(frame, outlines, plane), closed=True, zorder=zorder,
                              linewidths=linewidth)
    else:
        d = 2.0 * np.asarray(p.radius, dtype=np.float64)
        coll = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=project(p.position, plane),
                                 offset_transform=ax.transData, zorder=zorder, linewidths=linewidth)
    if values is not None:
        coll.set_array(np.asarray(values, dtype=np.float64))
        coll.set_cmap(cmap)
        if norm is not None:
            coll.set_norm(norm)
        coll.set_edgecolor(edgecolor)
    else:
        coll.set_facecolor(facecolor)
        coll.set_edgecolor(edgecolor)
    ax.add_collection(coll)
    return coll


def _drawable(values: np.ndarray, scale: str) -> np.ndarray:
    """The values a colour scale can show: the finite ones (positive ones for ``scale="log"``)."""
    if scale not in ("linear", "log"):
        raise ValueError(f"scale must be 'linear' or 'log', got {scale!r}")
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    return v[v > 0.0] if scale == "log" else v


def make_norm(values: np.ndarray, scale: str = "linear", vmin: float | None = None, vmax: float | None = None):
    """A matplotlib norm over the finite ``values`` (positive ones for ``scale="log"``); limits default to the
    data's minimum and maximum."""
    from matplotlib.colors import LogNorm, Normalize

    v = _drawable(values, scale)
    empty = (1.0, 10.0) if scale == "log" else (0.0, 1.0)  # limits when there is nothing to show
    lo = float(vmin) if vmin is not None else (float(v.min()) if v.size else empty[0])
    hi = float(vmax) if vmax is not None else (float(v.max()) if v.size else empty[1])
    return LogNorm(vmin=lo, vmax=hi) if scale == "log" else Normalize(vmin=lo, vmax=hi)


def _fraction(norm, v: np.ndarray) -> np.ndarray:
    if norm.vmax == norm.vmin:
        return np.ones_like(v)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.asarray(norm(v), dtype=np.float64)
    return np.clip(np.nan_to_num(f, nan=0.0), 0.0, 1.0)


def draw_network(
    ax,
    frame: Frame,
    quantity_name: str = "force",
    *,
    plane: Any = "xy",
    threshold: Any = None,
    scale: str = "linear",
    cmap: Any = NETWORK_CMAP,
    widen: bool = True,
    widths: tuple[float, float] = (MIN_CONTACT_WIDTH, 3.0),
    walls: bool = True,
    outlines: Any = None,
    particles: bool = True,
    vmin: float | None = None,
    vmax: float | None = None,
    norm: Any = None,
    colorbar: bool = True,
    title: str | None = None,
    limits: Any = None,
) -> NetworkArtists:
    """Draw one network of ``frame`` on ``ax`` (see the module docstring).

    ``threshold``: only contacts strictly above it are drawn (``"mean"`` gives the strong network; forms of
    ``tracdem.analysis.quantities.threshold_value``). ``scale``: ``"linear"`` or ``"log"`` colours (log drops
    values <= 0). The colour limits are the drawn values' minimum and maximum unless ``vmin`` / ``vmax`` or a
    ``norm`` is given. ``walls``: draw wall contacts (one segment). ``particles``: outlines underneath.
    ``widths``: line widths (pt) of the smallest and the largest value (``widen``); no line is thinner than
    ``MIN_CONTACT_WIDTH``.
    """
    from matplotlib.collections import LineCollection

    q = quantity(quantity_name)
    c = frame.contacts
    values = contact_values(frame, quantity_name)
    cj = np.asarray(c.j, dtype=np.int64)
    keep = above_threshold(values, threshold)
    if not walls:
        keep &= cj >= 0
    if scale == "log":
        keep &= values > 0.0
    rows = np.nonzero(keep)[0]
    vals = values[rows]
    if norm is None:
        norm = make_norm(vals, scale, vmin, vmax)

    x = np.asarray(frame.particles.position, dtype=np.float64).reshape(-1, 3)
    ri = particle_rows(frame, np.asarray(c.i, dtype=np.int64)[rows])
    jj = cj[rows]
    pt2 = project(np.asarray(c.point, dtype=np.float64).reshape(-1, 3)[rows], plane)
    xi2 = project(x[ri], plane) if rows.size else np.zeros((0, 2))
    pp = jj >= 0
    xj2 = np.zeros_like(pt2)
    if np.any(pp):
        xj2[pp] = project(x[particle_rows(frame, jj[pp])], plane)
    # per contact: centre i -> contact point, then (particle pairs) contact point -> centre j, in that order
    n_seg = 1 + pp.astype(np.int64)
    first = np.cumsum(n_seg) - n_seg
    segs = np.empty((int(n_seg.sum()), 2, 2), dtype=np.float64)
    segs[first, 0], segs[first, 1] = xi2, pt2
    segs[first[pp] + 1, 0], segs[first[pp] + 1, 1] = pt2[pp], xj2[pp]
    seg_of = np.repeat(np.arange(rows.size), n_seg)
    seg_rows = rows[seg_of]
    seg_vals = vals[seg_of]
    sv = np.asarray(seg_vals, dtype=np.float64)
    segs = list(segs) if segs.shape[0] == 0 else segs
    lw = widths[0] + (widths[1] - widths[0]) * _fraction(norm, sv) if widen else np.full(sv.shape, widths[0] + 0.6)
    lw = np.maximum(lw, MIN_CONTACT_WIDTH)
    lines = LineCollection(segs, cmap=cmap, norm=norm, linewidths=lw if sv.size else 1.0, zorder=3,
                           capstyle="round")
    lines.set_array(sv)
    ax.add_collection(lines)
    part = draw_particles(ax, frame, plane=plane, outlines=outlines) if particles else None
    _setup_axes(ax, frame, plane, limits, outlines)
    cb = None
    if colorbar:
        cb = ax.figure.colorbar(lines, ax=ax, shrink=0.85, label=q.axis_label)
    if title is None:
        strong = "" if threshold is None else f" > {threshold:g} {q.unit}" if not isinstance(threshold, str) \
            else f" above the {threshold}"
        title = f"{q.label} network{strong}\nt = {frame.time:.4g} s, {rows.size} contacts"
    if title:
        ax.set_title(title, fontsize="medium")
    return NetworkArtists(quantity=quantity_name, lines=lines, contacts=rows, values=vals,
                          segment_contacts=np.asarray(seg_rows, dtype=np.int64), norm=norm, colorbar=cb,
                          particles=part)


def draw_speed(
    ax, frame: Frame, *, plane: Any = "xy", outlines: Any = None, cmap: Any = "viridis", vmin: float | None = None,
    vmax: float | None = None, norm: Any = None, colorbar: bool = True, title: str | None = None,
    limits: Any = None,
):
    """Particles filled by their speed ``|v|`` (m/s), the paper's left column. Returns the collection."""
    v = speeds(frame)
    if norm is None:
        norm = make_norm(v, "linear", vmin, vmax)
    coll = draw_particles(ax, frame, plane=plane, outlines=outlines, values=v, cmap=cmap, norm=norm,
                          edgecolor="face", linewidth=0.2)
    _setup_axes(ax, frame, plane, limits, outlines)
    if colorbar:
        ax.figure.colorbar(coll, ax=ax, shrink=0.85, label="speed |v| (m/s)")
    if title is None:
        title = f"speed\nt = {frame.time:.4g} s, {len(frame.particles)} particles"
    if title:
        ax.set_title(title, fontsize="medium")
    return coll


def draw_chains(
    ax, frame: Frame, chains: Any, *, plane: Any = "xy", outlines: Any = None, cmap: Any = "tab20",
    linewidth: float = 2.5, particles: bool = True, title: str | None = None, limits: Any = None,
):
    """Draw the chains of a ``tracdem.analysis.chains.ChainSet`` as polylines through the particle centres (one
    colour per chain), over the particle outlines. Returns the LineCollection (one polyline per chain)."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    x = np.asarray(frame.particles.position, dtype=np.float64).reshape(-1, 3)
    lines = []
    for ch in chains:
        pts = project(x[particle_rows(frame, ch.particles)], plane)
        if ch.ring:
            pts = np.vstack([pts, pts[:1]])
        lines.append(pts)
    colours = plt.get_cmap(cmap)(np.arange(len(lines)) % 20) if lines else None
    lc = LineCollection(lines, colors=colours, linewidths=linewidth, zorder=3, capstyle="round",
                        joinstyle="round")
    ax.add_collection(lc)
    if particles:
        draw_particles(ax, frame, plane=plane, outlines=outlines)
    _setup_axes(ax, frame, plane, limits, outlines)
    if title is None:
        title = f"{getattr(chains, 'weighting', '')} chains: {len(lines)}\nt = {frame.time:.4g} s"
    if title:
        ax.set_title(title, fontsize="medium")
    return lc


# ---------------------------------------------------------------------------------------------- figures
def plot_networks(
    source: Any,
    quantities: Sequence[str] = NETWORKS,
    *,
    k: int = -1,
    speed: bool = False,
    plane: Any = "xy",
    threshold: Any = None,
    scale: str = "linear",
    outlines: Any = None,
    walls: bool = True,
    widen: bool = True,
    cmap: Any = NETWORK_CMAP,
    panel_size: float = 4.2,
    dpi: float = 100,
    suptitle: str | None = None,
):
    """One frame's networks side by side (optionally led by the speed picture), all with the same layout
    (shared axes limits) and each with its own colour bar. Returns the matplotlib Figure; the panels'
    ``NetworkArtists`` are in ``fig.network_artists``."""
    _, plt = _mpl()
    frame = load_frame(source, k)
    names = list(quantities)
    ncol = len(names) + (1 if speed else 0)
    xl, yl = _limits(frame, plane, outlines=outlines)
    aspect = (yl[1] - yl[0]) / max(xl[1] - xl[0], 1e-300)
    height = float(np.clip(panel_size * aspect, 0.5 * panel_size, 1.6 * panel_size)) + 0.9
    fig, axes = plt.subplots(1, ncol, figsize=(panel_size * ncol + 0.9 * ncol, height), dpi=dpi,
                             sharex=True, sharey=True, squeeze=False, layout="constrained")
    axes = axes[0]
    col = 0
    if speed:
        draw_speed(axes[0], frame, plane=plane, outlines=outlines, limits=(xl, yl))
        col = 1
    arts = []
    for name, ax in zip(names, axes[col:]):
        arts.append(draw_network(ax, frame, name, plane=plane, threshold=threshold, scale=scale, outlines=outlines,
                                 walls=walls, widen=widen, cmap=cmap, limits=(xl, yl)))
    if suptitle:
        fig.suptitle(suptitle)
    fig.network_artists = arts
    return fig


def _frame_list(source: Any, frames: Any) -> list[Frame]:
    if isinstance(source, Frame):
        return [source]
    if isinstance(source, (list, tuple)) and all(isinstance(f, Frame) for f in source):
        return list(source)
    if isinstance(source, (str, os.PathLike)):
        from tracdem.io.results import open_results

        with open_results(source) as res:
            return _frame_list(res, frames)
    n = len(source)
    idx = list(range(n)) if frames is None else [int(f) for f in frames]
    return [source.frame(i) for i in idx]


def robust_limits(values: np.ndarray, scale: str = "linear", percentile: float | None = 99.5) -> tuple:
    """Colour limits that a handful of extreme values cannot set: ``(lo, hi)`` with ``hi`` the ``percentile`` of
    the finite values (and, for ``scale="log"``, ``lo`` the ``100 - percentile`` of the positive ones; else the
    minimum). ``percentile=None``: minimum and maximum. Returns ``(None, None)`` when there are no values.

    Why: during a pouring, contacts a few steps old have areas of 1e-11 m^2 and forces that are almost all damping,
    so their tractions reach MPa while the settled network's are kPa; with min-max limits a sequence's traction row
    is one dark colour."""
    v = _drawable(values, scale)
    if not v.size:
        return None, None
    if percentile is None:
        return float(v.min()), float(v.max())
    hi = float(np.percentile(v, percentile))
    lo = float(np.percentile(v, 100.0 - percentile)) if scale == "log" else float(v.min())
    if hi <= lo:  # a few distinct values: keep them all
        lo, hi = float(v.min()), float(v.max())
    return lo, hi


def _extend(norm, values: np.ndarray, scale: str = "linear") -> str:
    """The colour bar's ``extend`` for ``values`` drawn with ``norm``: arrows where values lie beyond a limit."""
    v = _drawable(values, scale)
    below = bool(v.size and v.min() < norm.vmin)
    above = bool(v.size and v.max() > norm.vmax)
    return {(False, False): "neither", (True, False): "min", (False, True): "max"}.get((below, above), "both")


def sequence_norms(frames: Sequence[Frame], quantities: Sequence[str], *, threshold: Any = None,
                   scale: str = "linear", walls: bool = True, percentile: float | None = 99.5) -> dict[str, Any]:
    """Colour norms shared by all ``frames``: per contact quantity, limits over every frame's drawn values by
    ``robust_limits`` (``percentile=None``: minimum and maximum); ``"speed"``: minimum and maximum. Each norm
    carries the ``extend`` of its colour bar (arrows where drawn values lie beyond a limit)."""
    out: dict[str, Any] = {}
    for name in quantities:
        vals = []
        for fr in frames:
            v = contact_values(fr, name)
            keep = above_threshold(v, threshold)
            if not walls:
                keep &= np.asarray(fr.contacts.j) >= 0
            vals.append(v[keep])
        v = np.concatenate(vals) if vals else np.zeros(0)
        lo, hi = robust_limits(v, scale, percentile)
        out[name] = make_norm(v, scale, lo, hi)
        out[name].extend = _extend(out[name], v, scale)
    out["speed"] = make_norm(np.concatenate([speeds(fr) for fr in frames]) if frames else np.zeros(0))
    out["speed"].extend = "neither"  # speeds have no such outliers: minimum and maximum
    return out


def _union_limits(frames: Sequence[Frame], plane: Any, outlines: Any = None):
    lims = [_limits(fr, plane, outlines=outlines if callable(outlines) or outlines is None else None)
            for fr in frames if len(fr.particles)]
    if not lims:
        return (0.0, 1.0), (0.0, 1.0)
    return ((min(a[0][0] for a in lims), max(a[0][1] for a in lims)),
            (min(a[1][0] for a in lims), max(a[1][1] for a in lims)))


def plot_sequence(
    source: Any,
    frames: Any = None,
    quantities: Sequence[str] = ("force",),
    *,
    speed: bool = False,
    plane: Any = "xy",
    threshold: Any = None,
    scale: str = "linear",
    outlines: Any = None,
    walls: bool = True,
    cmap: Any = NETWORK_CMAP,
    panel_size: float = 3.2,
    dpi: float = 100,
    percentile: float | None = 99.5,
):
    """Frames over time as a row per quantity (``speed`` adds a first row of speed pictures), columns in time
    order, with one colour bar per row whose limits hold over the whole row: by default up to the 99.5th
    percentile of the row's values (``sequence_norms``; the bar's arrow marks values beyond, drawn in the end
    colour), ``percentile=None`` for minimum and maximum. ``source``: Results, a results folder, or a list of
    Frames; ``frames``: indices (default all)."""
    _, plt = _mpl()
    frs = _frame_list(source, frames)
    rows = (["speed"] if speed else []) + list(quantities)
    norms = sequence_norms(frs, quantities, threshold=threshold, scale=scale, walls=walls, percentile=percentile)
    xl, yl = _union_limits(frs, plane, outlines)
    aspect = (yl[1] - yl[0]) / max(xl[1] - xl[0], 1e-300)
    h = float(np.clip(panel_size * aspect, 0.4 * panel_size, 1.6 * panel_size)) + 0.6
    fig, axes = plt.subplots(len(rows), len(frs), figsize=(panel_size * len(frs) + 1.2, h * len(rows)), dpi=dpi,
                             sharex=True, sharey=True, squeeze=False, layout="constrained")
    import matplotlib.cm as cm

    for r, name in enumerate(rows):
        for col, fr in enumerate(frs):
            ax = axes[r, col]
            if name == "speed":
                draw_speed(ax, fr, plane=plane, outlines=outlines, norm=norms["speed"], colorbar=False,
                           title=f"t = {fr.time:.4g} s", limits=(xl, yl))
            else:
                draw_network(ax, fr, name, plane=plane, threshold=threshold, scale=scale, outlines=outlines,
                             walls=walls, cmap=cmap, norm=norms[name], colorbar=False,
                             title=f"t = {fr.time:.4g} s", limits=(xl, yl))
            if col:
                ax.set_ylabel("")
            if r < len(rows) - 1:
                ax.set_xlabel("")
        label = "speed |v| (m/s)" if name == "speed" else quantity(name).axis_label
        sm = cm.ScalarMappable(norm=norms[name], cmap="viridis" if name == "speed" else cmap)
        fig.colorbar(sm, ax=list(axes[r]), shrink=0.9, label=label,
                     extend=getattr(norms[name], "extend", "neither"))
    fig.sequence_norms = norms
    return fig


def save_figure(fig, path: str | os.PathLike, formats: Sequence[str] | None = None, *, dpi: float | None = None,
                close: bool = False) -> list[Path]:
    """Save ``fig`` to ``path`` (its suffix gives the format), or, with ``formats`` (e.g. ``("png", "svg")``), to
    ``path`` with each suffix. Returns the paths written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    targets = [path] if not formats else [path.with_suffix("." + f.lstrip(".")) for f in formats]
    for t in targets:
        fig.savefig(t, dpi=dpi)
    if close:
        _, plt = _mpl()
        plt.close(fig)
    return targets


def animation_writer(suffix: str) -> str | None:
    """``"ffmpeg"`` for .mp4 when ffmpeg is found, ``"pillow"`` for .gif when Pillow is installed, else None."""
    s = suffix.lower().lstrip(".")
    if s in ("mp4", "m4v", "mov", "webm"):
        return "ffmpeg" if shutil.which("ffmpeg") else None
    if s == "gif":
        import importlib.util

        return "pillow" if importlib.util.find_spec("PIL") is not None else None
    return None


def write_animation(
    source: Any,
    out: str | os.PathLike,
    quantity_name: str = "force",
    frames: Any = None,
    *,
    speed: bool = False,
    fps: float = 5.0,
    plane: Any = "xy",
    threshold: Any = None,
    scale: str = "linear",
    outlines: Any = None,
    walls: bool = True,
    cmap: Any = NETWORK_CMAP,
    panel_size: float = 5.0,
    dpi: float = 80,
) -> Path:
    """An animation of one network over the frames (with the speed picture beside it when ``speed``), colour
    limits fixed over all frames. ``out`` ending in ``.mp4`` needs ffmpeg, ``.gif`` needs Pillow; when the
    writer for ``out`` is missing, a GIF is written instead (with a warning) if Pillow is there, else a
    RuntimeError. Returns the path written."""
    _, plt = _mpl()
    import matplotlib.animation as animation
    import matplotlib.cm as cm

    out = Path(out)
    writer = animation_writer(out.suffix)
    if writer is None:
        if animation_writer(".gif") is None:
            raise RuntimeError(f"no animation writer for {out.suffix!r}: install ffmpeg (MP4) or Pillow (GIF)")
        warnings.warn(f"no writer for {out.suffix!r} (ffmpeg missing?): writing a GIF instead", stacklevel=2)
        out = out.with_suffix(".gif")
        writer = "pillow"
    frs = _frame_list(source, frames)
    if not frs:
        raise ValueError("no frames to animate")
    norms = sequence_norms(frs, [quantity_name], threshold=threshold, scale=scale, walls=walls)
    lims = _union_limits(frs, plane, outlines)
    ncol = 2 if speed else 1
    fig, axes = plt.subplots(1, ncol, figsize=(panel_size * ncol + 1.0, panel_size), dpi=dpi, squeeze=False,
                             layout="constrained")
    axes = axes[0]
    if speed:
        fig.colorbar(cm.ScalarMappable(norm=norms["speed"], cmap="viridis"), ax=axes[0], shrink=0.85,
                     label="speed |v| (m/s)")
    fig.colorbar(cm.ScalarMappable(norm=norms[quantity_name], cmap=cmap), ax=axes[-1], shrink=0.85,
                 label=quantity(quantity_name).axis_label)

    def draw(n: int):
        fr = frs[n]
        for ax in axes:
            ax.clear()
        if speed:
            draw_speed(axes[0], fr, plane=plane, outlines=outlines, norm=norms["speed"], colorbar=False,
                       limits=lims)
        draw_network(axes[-1], fr, quantity_name, plane=plane, threshold=threshold, scale=scale, outlines=outlines,
                     walls=walls, cmap=cmap, norm=norms[quantity_name], colorbar=False, limits=lims)
        return []

    anim = animation.FuncAnimation(fig, draw, frames=len(frs), interval=1000.0 / fps, blit=False)
    out.parent.mkdir(parents=True, exist_ok=True)
    w = animation.FFMpegWriter(fps=fps) if writer == "ffmpeg" else animation.PillowWriter(fps=fps)
    anim.save(str(out), writer=w, dpi=dpi)
    plt.close(fig)
    return out


def close(fig) -> None:
    """Close a figure made here."""
    _, plt = _mpl()
    plt.close(fig)


__all__ = [
    "CIRCLE_VERTICES", "MIN_CONTACT_WIDTH", "NetworkArtists", "animation_writer", "circle_polygon", "close",
    "convex_hull_2d", "draw_chains", "draw_network",
    "draw_particles",
    "draw_speed", "make_norm", "outline_polygons", "plane_basis", "plot_networks", "plot_sequence", "project",
    "save_figure", "sequence_norms", "shape_outlines", "write_animation",
]
