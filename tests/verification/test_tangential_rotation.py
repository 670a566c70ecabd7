"""The tangential history's rotation into the new tangent plane keeps its length (physics.md).

``tangential_slider`` projects the stored displacement onto the current tangent plane and scales it back to its
old length, for small tilts (``x = (xi . n)^2 / |xi|^2 < 1e-4``, every step of a resting or rolling contact) by a
series of ``1 / sqrt(1 - x)`` and for larger ones by the square root. Reference: numpy's projection and
renormalisation in float64. The series' truncation error is below 3e-17 and each path has a few roundings, so
the result must match the reference within 8 eps in length and direction, on both sides of the switch and far
from it (tilts from 1e-9 rad to 1.2 rad), with no slip (mu large) and no increment (v_t = 0).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from tracdem.core.types import Real, Vec3
from tracdem.laws.friction import tangential_slider
from tracdem.laws.params import ContactParams

EPS = np.finfo(np.float64).eps


@wp.kernel
def _rotate(p: ContactParams, xi_old: wp.array(dtype=Vec3), n: wp.array(dtype=Vec3), out: wp.array(dtype=Vec3)):
    k = wp.tid()
    zero = Real(0.0)
    xi, f_t = tangential_slider(p, Real(1.0e6), Vec3(zero, zero, zero), n[k], xi_old[k], Real(2500.0), zero,
                                Real(1.0e-5))
    out[k] = xi


def test_rotation_keeps_length_and_direction(device):
    rng = np.random.default_rng(3)
    m = 4000
    # a unit normal, a tangent vector, and a history tilted out of the tangent plane by angles over 9 decades
    n = rng.normal(size=(m, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = rng.normal(size=(m, 3))
    t -= np.sum(t * n, axis=1, keepdims=True) * n
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    tilt = 10.0 ** rng.uniform(-9.0, np.log10(1.2), m)
    tilt[:4] = [0.0099, 0.01, 0.0101, 0.0100001]  # around the switch, x = 1e-4 (tilt 0.01 rad)
    length = 10.0 ** rng.uniform(-9.0, -3.0, m)  # m
    xi_old = length[:, None] * (np.cos(tilt)[:, None] * t + np.sin(tilt)[:, None] * n)
    proj = xi_old - np.sum(xi_old * n, axis=1, keepdims=True) * n
    ref = proj * (np.linalg.norm(xi_old, axis=1) / np.linalg.norm(proj, axis=1))[:, None]

    p = ContactParams()
    p.mu_s = 1.0
    p.mu_k = 1.0
    p.k_t = 2500.0
    out = wp.zeros(m, dtype=Vec3, device=device)
    wp.launch(_rotate, dim=m, inputs=[p, wp.array(xi_old, dtype=Vec3, device=device),
                                      wp.array(n, dtype=Vec3, device=device)], outputs=[out], device=device)
    got = out.numpy()
    err = np.linalg.norm(got - ref, axis=1) / length
    assert err.max() < 8 * EPS, (err.max() / EPS, tilt[np.argmax(err)])
    # the length is kept and the result lies in the tangent plane
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), length, rtol=8 * EPS, atol=0.0)
    assert np.max(np.abs(np.sum(got * n, axis=1)) / length) < 8 * EPS
    # both paths were taken
    assert np.any(tilt < 0.0099) and np.any(tilt > 0.0101)
