"""tracdem.analysis.walls against synthetic data with known answers.

- A simple cubic lattice of spheres cut by a tilted plane (the drum's free surface) gives the plane's angle,
  whatever the drum's axis and the up direction, and the fitted line lies on the surface.
- A mass curve falling linearly between a plateau (gate closed) and a tail gives its slope as the discharge rate,
  from the samples between 20 % and 80 % discharged only.
- Rates made from Beverloo's law with C = 0.58, k = 1.5 at three diameters give back C and k to 1e-6; with one
  diameter, k is held at 1.5 and said so.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracdem.analysis.walls import (
    beverloo_fit,
    beverloo_rate,
    discharge,
    dynamic_angle_of_repose,
    mass_above,
)

R_DRUM = 0.1
RADIUS = 0.002


def tilted_bed(angle_deg: float, spacing: float = 2 * RADIUS, depth: float = 0.02):
    """Sphere centres (cross-section coordinates h, v and axial z) of a simple cubic lattice inside the drum's
    circle, below the line v = tan(angle) h - 0.03 less a radius: the top spheres' surfaces touch that line to
    within half a lattice step along v (the highest sphere in each bin is the one nearest the line)."""
    g = np.arange(-R_DRUM, R_DRUM + 1e-12, spacing)
    zz = np.arange(0.0, depth, spacing)
    h, v, z = np.meshgrid(g, g, zz, indexing="ij")
    h, v, z = h.ravel(), v.ravel(), z.ravel()
    slope = math.tan(math.radians(angle_deg))
    keep = (h**2 + v**2 <= (R_DRUM - RADIUS) ** 2) & (v + RADIUS <= slope * h - 0.03)
    return h[keep], v[keep], z[keep]


@pytest.mark.parametrize("angle", [0.0, 12.0, 27.5, -33.0])
def test_tilted_lattice_surface_gives_its_angle(angle):
    h, v, z = tilted_bed(angle, spacing=0.0005)  # a fine lattice: the top follows the line within 0.5 mm
    pos = np.column_stack([h, v, z])
    fit = dynamic_angle_of_repose(pos, RADIUS, axis_point=[0, 0, 0], axis=[0, 0, 1], up=[0, 1, 0], bins=12)
    assert fit.angle == pytest.approx(angle, abs=0.15)
    assert fit.line.shape == (2, 3)
    # the line's end points lie on the surface (within the lattice step) and inside the drum
    s = math.tan(math.radians(angle))
    assert np.allclose(fit.line[:, 1], s * fit.line[:, 0] - 0.03, atol=6e-4)
    assert np.all(np.hypot(fit.line[:, 0], fit.line[:, 1]) < R_DRUM)
    # the 15 % nearest the wall on each side are left out
    lo, hi = np.min(h - RADIUS), np.max(h + RADIUS)
    assert fit.h_range == pytest.approx((lo + 0.15 * (hi - lo), hi - 0.15 * (hi - lo)))


def test_angle_in_any_frame_and_with_radii_per_particle():
    """The same bed turned so that the axis is x and up is z, shifted: the same angle (e_h = up x axis)."""
    h, v, z = tilted_bed(20.0, spacing=0.001)
    c = np.array([0.3, -0.2, 1.0])
    # axis x, up z: e_h = z x x = y; a point (h, v, axial) sits at c + axial x + h y + v z
    pos = c + np.column_stack([z, h, v])
    r = np.full(len(h), RADIUS)
    fit = dynamic_angle_of_repose(pos, r, axis_point=c, axis=[2.0, 0, 0], up=[0, 0, 5.0], bins=10)
    assert fit.angle == pytest.approx(20.0, abs=0.3)
    assert np.allclose(fit.horizontal, [0, 1, 0]) and np.allclose(fit.vertical, [0, 0, 1])
    assert np.allclose(fit.project(fit.line), fit.line_2d())


def test_coarse_lattice_angle_and_errors():
    h, v, z = tilted_bed(30.0)  # lattice of touching spheres: steps of one diameter
    pos = np.column_stack([h, v, z])
    fit = dynamic_angle_of_repose(pos, RADIUS, [0, 0, 0], [0, 0, 1], [0, 1, 0])
    assert fit.angle == pytest.approx(30.0, abs=2.0)
    with pytest.raises(ValueError, match="up"):
        dynamic_angle_of_repose(pos, RADIUS, [0, 0, 0], [0, 0, 1], [0, 0, 1])
    with pytest.raises(ValueError, match="bins"):
        dynamic_angle_of_repose(pos, RADIUS, [0, 0, 0], [0, 0, 1], [0, 1, 0], bins=1)
    with pytest.raises(ValueError, match="no particles"):
        dynamic_angle_of_repose(np.zeros((0, 3)), RADIUS, [0, 0, 0], [0, 0, 1], [0, 1, 0])


def test_mass_above():
    pos = np.array([[0, 0, 0.1], [0, 0, -0.1], [0, 0, 0.0], [0, 0, 0.2]])
    assert mass_above(pos, [1.0, 2.0, 4.0, 8.0]) == 9.0
    assert mass_above(pos, 1.0, level=0.15) == 1.0
    assert mass_above(pos, 1.0, level=0.0, up=[0, 0, -1]) == 1.0


def test_discharge_rate_of_a_linear_curve():
    """Plateau of 2 kg until the gate opens at 0.5 s, then 0.25 kg/s until 1 % is left, then a slow tail:
    W = 0.25 kg/s exactly from the window 20-80 % discharged (0.4 to 1.6 kg out: 2.1 s to 6.9 s)."""
    t = np.linspace(0.0, 10.0, 1001)
    m = np.where(t < 0.5, 2.0, 2.0 - 0.25 * (t - 0.5))
    tail = m < 0.02
    m[tail] = 0.02 * np.exp(-(t[tail] - 8.42))
    fit = discharge(t, m)
    assert fit.rate == pytest.approx(0.25, rel=1e-12)
    assert float(fit) == fit.rate
    assert fit.mass_initial == 2.0
    assert fit.t_start == pytest.approx(2.1, abs=0.011) and fit.t_end == pytest.approx(6.9, abs=0.011)
    assert fit.intercept == pytest.approx(2.0 + 0.25 * 0.5, rel=1e-12)
    assert fit.rms < 1e-12


def test_discharge_ignores_filling_and_needs_the_window():
    t = np.linspace(0.0, 3.0, 301)
    m = np.where(t < 1.0, 1.5 * t, np.maximum(1.5 - 0.75 * (t - 1.0), 0.0))  # filled until 1 s, then emptied
    fit = discharge(t, m)
    assert fit.rate == pytest.approx(0.75, rel=1e-12)
    assert fit.t_start >= 1.0
    with pytest.raises(ValueError, match="fewer than two samples"):
        discharge([0.0, 1.0, 2.0], [1.0, 0.95, 0.9])
    with pytest.raises(ValueError, match="increase"):
        discharge([0.0, 0.0, 2.0], [1.0, 0.5, 0.1])


def test_beverloo_fit_recovers_c_and_k():
    rho_b, d = 1500.0, 0.004
    D = np.array([0.024, 0.030, 0.036])
    W = beverloo_rate(D, 0.58, 1.5, rho_b, d)
    fit = beverloo_fit(D, W, rho_b, d)
    assert fit.C == pytest.approx(0.58, abs=1e-6)
    assert fit.k == pytest.approx(1.5, abs=1e-6)
    assert not fit.k_fixed and fit.note == ""
    assert np.all(np.abs(fit.residuals) < 1e-9) and np.all(np.abs(fit.relative) < 1e-8)
    assert np.allclose(fit.rate(D), W, rtol=1e-8)
    # other values, other g, noisy data: close, and the residuals are W_fit - W
    W2 = beverloo_rate(D, 0.7, 2.2, 1600.0, 0.003, g=9.0)
    f2 = beverloo_fit(D, W2, 1600.0, 0.003, g=9.0)
    assert (f2.C, f2.k) == (pytest.approx(0.7, abs=1e-6), pytest.approx(2.2, abs=1e-6))
    Wn = W * np.array([1.02, 0.99, 1.01])
    f3 = beverloo_fit(D, Wn, rho_b, d)
    assert np.allclose(f3.residuals, f3.rate(D) - Wn)
    assert 0.4 < f3.C < 0.8 and 0.5 < f3.k < 2.5


def test_beverloo_one_diameter_holds_k():
    rho_b, d = 1500.0, 0.004
    W = float(beverloo_rate(0.03, 0.6, 1.5, rho_b, d))
    fit = beverloo_fit([0.03], [W], rho_b, d)
    assert fit.k_fixed and fit.k == 1.5 and "k held at 1.5" in fit.note
    assert fit.C == pytest.approx(0.6, rel=1e-12)
    with pytest.raises(ValueError, match="not larger"):
        beverloo_fit([0.005], [0.01], rho_b, d)
    with pytest.raises(ValueError, match="one rate per diameter"):
        beverloo_fit([0.02, 0.03], [0.01], rho_b, d)
