"""Measurements of granular flows in wall geometries: a rotating drum's dynamic angle of repose, a hopper's
discharge rate and Beverloo's law.

Everything is in SI units (m, kg, s; angles in degrees where said) and works on plain arrays, so that it serves
frames of a results file (``tracdem.io.results.open_results``), a running ``Simulation`` and synthetic data
alike. numpy only at import; scipy is imported inside :func:`beverloo_fit`. The module is imported on first use
(``from tracdem.analysis.walls import ...``); nothing else in the engine imports it.

* :func:`dynamic_angle_of_repose`: the free surface of a bed in a rotating drum, seen along the drum's axis.
  The particles are projected onto the cross-section, with a horizontal axis ``e_h = unit(up' x axis)`` and the
  vertical ``e_v = up'`` (``up'``: ``up`` less its component along the axis). The bed's horizontal extent
  ``[h_min, h_max]`` (particle surfaces included) is cut into ``bins`` equal bins after dropping
  ``exclude = 15 %`` of it at each end (the parts nearest the drum's wall, where the surface curves into the
  wall), the highest particle surface ``v + r`` is taken in each bin (at that particle's ``h``, not the bin's
  centre, which would lift the line by the slope times half a bin), and a straight line ``v = a h + b`` is
  fitted to those tops by least squares. The angle is ``atan(a)`` in degrees: positive when the surface rises
  along ``+e_h``. For a drum turning counter-clockwise about ``+z`` with gravity along ``-y``
  (``axis = z``, ``up = y``: ``e_h = +x``), the bed is carried up on the ``+x`` side and the angle is positive.
* :func:`mass_above`: the mass of the particles whose centres lie above a level (the mass still in a hopper).
* :func:`discharge`: the steady discharge rate W (kg/s) from the mass in a hopper against time: a straight line
  fitted by least squares to the samples taken between 20 % and 80 % discharged, i.e. where
  ``0.2 M_0 <= M_0 - M(t) <= 0.8 M_0``, ``M_0`` the largest mass of the curve and only samples from its time on
  (before the gate opens the mass is constant or still rising while a hopper is filled). The first 20 % leave
  while the flow starts (the gate opening, the arch forming); in the last 20 % the head has dropped into the
  cone and the flow slows: the middle of the curve is the steady part. ``W`` is minus the slope.
* :func:`beverloo_fit`: C and k of Beverloo's law ``W = C rho_b sqrt(g) (D - k d)^(5/2)`` (Beverloo, Leniger
  and van de Velde 1961; C about 0.58, k about 1.5 for spheres through a circular orifice in a flat bottom)
  from the rates of several outlet diameters, by least squares (``scipy.optimize.least_squares``) on the
  relative residuals ``(W_fit - W) / W``, started from the exact solution of the linearised law
  ``W^(2/5) = (C rho_b sqrt(g))^(2/5) (D - k d)`` (a straight line in D). With a single diameter only C can be
  found: k is held at 1.5 and the result says so (``k_fixed``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "BEVERLOO_K",
    "BeverlooFit",
    "DischargeFit",
    "ReposeFit",
    "beverloo_fit",
    "beverloo_rate",
    "discharge",
    "dynamic_angle_of_repose",
    "mass_above",
]

#: k of Beverloo's law held fixed when only one outlet diameter is given
BEVERLOO_K = 1.5


def _unit(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected three finite numbers, got {v!r}")
    n = float(np.linalg.norm(a))
    if n == 0.0:
        raise ValueError(f"{name}: must not be zero")
    return a / n


# ---------------------------------------------------------------------------------------------------------
# rotating drum


@dataclass(frozen=True)
class ReposeFit:
    """The free surface of a drum's bed (:func:`dynamic_angle_of_repose`).

    ``angle``: degrees to the horizontal, positive when the surface rises along ``horizontal``; ``slope`` and
    ``intercept`` of ``v = slope h + intercept`` (m/m, m) in the cross-section's coordinates (``h`` along
    ``horizontal``, ``v`` along ``vertical``, both from ``origin``); ``line``: the fitted surface's two end points
    (2, 3) in world coordinates (m), over the fitted range, on the plane through ``origin`` normal to the axis,
    for drawing; ``bin_centres`` and ``bin_tops`` (m): the fitted points, one per non-empty bin: the h of the
    bin's highest particle and its top v + r;
    ``h_range`` (m): the fitted range of h; ``rms``: the root-mean-square residual of the fit (m)."""

    angle: float
    slope: float
    intercept: float
    line: np.ndarray
    bin_centres: np.ndarray
    bin_tops: np.ndarray
    h_range: tuple[float, float]
    rms: float
    origin: np.ndarray
    horizontal: np.ndarray
    vertical: np.ndarray

    def project(self, points) -> np.ndarray:
        """World points (n, 3) as cross-section coordinates (n, 2): (h, v) in m."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.origin
        return np.column_stack([p @ self.horizontal, p @ self.vertical])

    def line_2d(self) -> np.ndarray:
        """The fitted surface's end points (2, 2) as (h, v), m."""
        h = np.asarray(self.h_range, dtype=np.float64)
        return np.column_stack([h, self.slope * h + self.intercept])


def dynamic_angle_of_repose(positions, radii, axis_point, axis, up, bins: int = 10,
                            exclude: float = 0.15) -> ReposeFit:
    """The dynamic angle of repose of a bed in a rotating drum (see the module docstring for the method).

    positions (n, 3) m: particle centres; radii: (n,) m or one number: how far each particle reaches above its
    centre (and to either side across the drum): the radius of a sphere; for a polyhedron its bounding radius
    will do, or, closer, the height of its highest vertex above its centre along ``up``; axis_point (3,) m and
    axis (3,): the drum's axis; up (3,): the upward direction (minus gravity), not along the axis; bins: the
    number of bins across the fitted width (at least 2); exclude: the fraction of the bed's width left out at
    each end (0 <= exclude < 0.5). Empty bins are skipped; at least two bins must hold particles. Pass only the
    bed's particles (for instance those touching something) to leave out particles in flight, which would set
    the top of their bins.

    Returns a :class:`ReposeFit`: ``.angle`` in degrees, ``.line`` (2, 3) m for drawing.
    """
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if len(x) == 0:
        raise ValueError("positions: no particles")
    r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(x),))
    bins = int(bins)
    if bins < 2:
        raise ValueError(f"bins: need at least 2, got {bins}")
    if not (0.0 <= float(exclude) < 0.5):
        raise ValueError(f"exclude: must be in [0, 0.5), got {exclude!r}")
    a = _unit(axis, "axis")
    u = _unit(up, "up")
    v_dir = u - (u @ a) * a
    if np.linalg.norm(v_dir) < 1e-9:
        raise ValueError("up: must not be along the axis")
    v_dir /= np.linalg.norm(v_dir)
    h_dir = np.cross(v_dir, a)
    o = np.asarray(axis_point, dtype=np.float64).reshape(3)
    p = x - o
    h, v = p @ h_dir, p @ v_dir
    lo, hi = float(np.min(h - r)), float(np.max(h + r))
    width = hi - lo
    if not width > 0.0:
        raise ValueError("positions: the bed has no width across the drum")
    h0, h1 = lo + exclude * width, hi - exclude * width
    edges = np.linspace(h0, h1, bins + 1)
    k = np.searchsorted(edges, h, side="right") - 1
    inside = (h >= h0) & (h <= h1)
    k = np.clip(k, 0, bins - 1)
    # the highest particle surface of each bin, at that particle's own h (a bin's centre would shift the line up
    # by slope x half a bin: the highest particle of a sloping surface sits at the bin's upper end)
    idx = np.flatnonzero(inside)
    top = (v + r)[idx]
    order = np.lexsort((-top, k[idx]))  # by bin, highest first
    kb = k[idx][order]
    first = np.r_[True, kb[1:] != kb[:-1]]
    best = idx[order][first]
    if len(best) < 2:
        raise ValueError(f"fewer than two of the {bins} bins hold particles: no line to fit")
    hc, vt = h[best], (v + r)[best]
    slope, intercept = np.polyfit(hc, vt, 1)
    rms = float(np.sqrt(np.mean((slope * hc + intercept - vt) ** 2)))
    ends = np.array([h0, h1])
    line = o + np.outer(ends, h_dir) + np.outer(slope * ends + intercept, v_dir)
    return ReposeFit(angle=math.degrees(math.atan(slope)), slope=float(slope), intercept=float(intercept),
                     line=line, bin_centres=hc, bin_tops=vt, h_range=(h0, h1), rms=rms, origin=o,
                     horizontal=h_dir, vertical=v_dir)


# ---------------------------------------------------------------------------------------------------------
# hopper


def mass_above(positions, masses, level: float = 0.0, up=(0.0, 0.0, 1.0)) -> float:
    """The mass (kg) of the particles whose centres lie above ``level`` (m) along ``up``: what is still in a
    hopper whose outlet is at that level."""
    x = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    m = np.broadcast_to(np.asarray(masses, dtype=np.float64), (len(x),))
    return float(np.sum(m[x @ _unit(up, "up") > float(level)]))


@dataclass(frozen=True)
class DischargeFit:
    """A steady discharge rate (:func:`discharge`): ``rate`` W (kg/s, positive while mass leaves);
    ``intercept`` (kg) of the fitted line ``M = intercept - rate t``; ``t_start``, ``t_end`` (s): the first and
    last fitted samples; ``n_points``; ``mass_initial`` M_0 (kg); ``rms`` (kg): the fit's residual. ``float()``
    gives the rate."""

    rate: float
    intercept: float
    t_start: float
    t_end: float
    n_points: int
    mass_initial: float
    rms: float

    def __float__(self) -> float:
        return float(self.rate)


def discharge(times, masses_inside, lo: float = 0.2, hi: float = 0.8) -> DischargeFit:
    """The steady discharge rate from the mass in a hopper ``masses_inside`` (kg) at ``times`` (s, increasing):
    minus the slope of a least-squares line through the samples between ``lo`` = 20 % and ``hi`` = 80 %
    discharged (module docstring). At least two samples must lie in that window (sample the run more often, or
    run it further, if not)."""
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    m = np.asarray(masses_inside, dtype=np.float64).reshape(-1)
    if t.shape != m.shape or len(t) < 2:
        raise ValueError(f"times and masses_inside: need two or more samples of the same length, got {t.shape} "
                         f"and {m.shape}")
    if np.any(np.diff(t) <= 0.0):
        raise ValueError("times: must increase strictly")
    if not (0.0 <= lo < hi <= 1.0):
        raise ValueError(f"lo, hi: need 0 <= lo < hi <= 1, got {lo}, {hi}")
    i0 = int(np.argmax(m))
    m0 = float(m[i0])
    if not m0 > 0.0:
        raise ValueError("masses_inside: no mass to discharge")
    out = (m0 - m) / m0
    sel = np.zeros(len(t), dtype=bool)
    sel[i0:] = (out[i0:] >= lo) & (out[i0:] <= hi)
    if sel.sum() < 2:
        raise ValueError(f"fewer than two samples between {lo:.0%} and {hi:.0%} discharged (the curve reaches "
                         f"{out[i0:].max():.1%}): sample more often or run further")
    slope, intercept = np.polyfit(t[sel], m[sel], 1)
    rms = float(np.sqrt(np.mean((slope * t[sel] + intercept - m[sel]) ** 2)))
    ts = t[sel]
    return DischargeFit(rate=float(-slope), intercept=float(intercept), t_start=float(ts[0]),
                        t_end=float(ts[-1]), n_points=int(sel.sum()), mass_initial=m0, rms=rms)


def beverloo_rate(D, C: float, k: float, rho_b: float, d: float, g: float = 9.81) -> np.ndarray:
    """Beverloo's rate ``W = C rho_b sqrt(g) (D - k d)^(5/2)`` (kg/s) for outlet diameters ``D`` (m); particle
    diameter ``d`` (m), bulk density ``rho_b`` (kg/m^3); 0 where ``D <= k d``."""
    D = np.asarray(D, dtype=np.float64)
    return C * rho_b * math.sqrt(g) * np.clip(D - k * d, 0.0, None) ** 2.5


@dataclass(frozen=True)
class BeverlooFit:
    """Beverloo's C and k fitted to measured rates (:func:`beverloo_fit`). ``residuals``: ``W_fit - W``
    (kg/s) per diameter; ``relative``: ``(W_fit - W) / W``; ``k_fixed``: True when k was held at 1.5 (one
    diameter only); ``note``: a sentence saying so (empty otherwise); ``D``, ``W``: the data (m, kg/s)."""

    C: float
    k: float
    residuals: np.ndarray
    relative: np.ndarray
    k_fixed: bool
    rho_b: float
    d: float
    g: float
    D: np.ndarray = field(repr=False)
    W: np.ndarray = field(repr=False)
    note: str = ""

    def rate(self, D) -> np.ndarray:
        """The fitted law's rate (kg/s) at outlet diameters ``D`` (m)."""
        return beverloo_rate(D, self.C, self.k, self.rho_b, self.d, self.g)


def beverloo_fit(D, W, rho_b: float, d: float, g: float = 9.81) -> BeverlooFit:
    """Fit C and k of ``W = C rho_b sqrt(g) (D - k d)^(5/2)`` to discharge rates ``W`` (kg/s) measured at outlet
    diameters ``D`` (m), for particles of diameter ``d`` (m) and bulk density ``rho_b`` (kg/m^3), by least
    squares on the relative residuals (module docstring). Two or more distinct diameters fit both C and k (two:
    exactly); one diameter fits C at k = 1.5 (``k_fixed``, ``note``)."""
    from scipy.optimize import least_squares

    D = np.asarray(D, dtype=np.float64).reshape(-1)
    W = np.asarray(W, dtype=np.float64).reshape(-1)
    if D.shape != W.shape or len(D) == 0:
        raise ValueError(f"D and W: need one rate per diameter, got {D.shape} and {W.shape}")
    if not (np.all(D > 0) and np.all(W > 0) and np.all(np.isfinite(D)) and np.all(np.isfinite(W))):
        raise ValueError("D and W: must be positive and finite")
    rho_b, d, g = float(rho_b), float(d), float(g)
    if not (rho_b > 0 and d > 0 and g > 0):
        raise ValueError("rho_b, d and g must be positive")
    s = rho_b * math.sqrt(g)
    if len(np.unique(D)) == 1:
        k = BEVERLOO_K
        if np.any(D <= k * d):
            raise ValueError(f"D = {D[0]} m is not larger than k d = {k * d} m: no flow in Beverloo's law")
        # least squares in the relative residuals C q - 1, q = rho_b sqrt(g) (D - k d)^2.5 / W: C = sum q / sum q^2
        q = s * (D - k * d) ** 2.5 / W
        c = float(np.sum(q) / np.sum(q * q))
        note = f"one outlet diameter only: k held at {k} (Beverloo's usual value), C fitted alone"
        fitted = beverloo_rate(D, c, k, rho_b, d, g)
        return BeverlooFit(C=c, k=k, residuals=fitted - W, relative=(fitted - W) / W, k_fixed=True, rho_b=rho_b,
                           d=d, g=g, D=D, W=W, note=note)
    # start: the straight line W^(2/5) = a (D - k d), a = (C s)^(2/5)
    y = W ** 0.4
    a, b = np.polyfit(D, y, 1)
    if a > 0:
        c0, k0 = a ** 2.5 / s, -b / (a * d)
    else:  # rates falling with D: no sensible start; take Beverloo's values
        c0, k0 = 0.58, BEVERLOO_K
    k_max = float(np.min(D)) / d
    k0 = min(k0, k_max * (1.0 - 1e-9))
    c0 = max(c0, 1e-12)

    def res(p):
        return p[0] * s * np.clip(D - p[1] * d, 0.0, None) ** 2.5 / W - 1.0

    sol = least_squares(res, x0=[c0, k0], bounds=([0.0, -np.inf], [np.inf, k_max]), x_scale=[c0, 1.0],
                        xtol=1e-15, ftol=1e-15, gtol=1e-15, method="trf")
    c, k = float(sol.x[0]), float(sol.x[1])
    fitted = beverloo_rate(D, c, k, rho_b, d, g)
    return BeverlooFit(C=c, k=k, residuals=fitted - W, relative=(fitted - W) / W, k_fixed=False, rho_b=rho_b,
                       d=d, g=g, D=D, W=W)
