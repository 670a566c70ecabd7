"""Tangential spring-slider and rolling resistance, shared by the sphere and polyhedron contact laws.

Both are pure ``@wp.func`` of the contact's compressive normal force ``F_n+ = max(F_n, 0)`` (``fn_pos``),
relative motion, stiffnesses and history; conventions as in ``tracdem.laws.spheres`` (quantities act on j; ``n``
from i to j; SI units).

Coulomb limit and rolling cap use ``F_n+``, not ``|F_n|``: the unclamped normal force turns attractive at the end
of a damped contact (the damping outgrows the spring as the overlap closes; docs/physics.md, "Damping from the
restitution coefficient"), and an attractive force
presses nothing together, so it carries no friction; ``|F_n|`` there gave friction (and rolling torque) where none
belongs: on an oblique impact sliding throughout, 3 % (e = 0.5) and 9 % (e = 0.2) more tangential impulse than
``mu`` times the compressive normal impulse (tests/verification/test_oblique_impact.py).

Tangential (docs/physics.md, "Tangential friction"): the stored elastic displacement ``xi`` (m) is rotated into
the current tangent plane
keeping its length (projected, then scaled by ``1 / sqrt(1 - x)``, ``x = (xi . n)^2 / |xi|^2``; for the usual
``x < 1e-4`` by the series ``1 + x/2 + 3x^2/8 + 5x^3/16``, exact to rounding and without a square root and a
second division: 1-3 % of a settled sphere bed's step), incremented by ``v_t dt``; ``F_t = -k_t xi - c_t v_t``; if
``|F_t| > mu_s F_n+`` the contact slides with ``|F_t| = mu_k F_n+`` along the trial force, and ``xi`` stores the
spring part alone, ``xi = -F_t / k_t`` (``xi = 0`` without a spring). Storing ``-(F_t + c_t v_t) / k_t`` instead
(the spring and the damper giving that force) puts the damping force into the spring: the next step's spring then
returns it scaled by ``k_t' / k_t`` while the damper adds ``-c_t' v_t``, and where the two ratios differ (Hertz-
Mindlin, ``k_t ~ d^(1/2)``, ``c_t ~ d^(1/4)``) the stored part outgrows the damping: on the same impact friction
pointed along the slip in 7 % (e = 0.5) and 10 % (e = 0.2) of the contact steps, and the tangential impulse fell
8 % and 34 % short of ``mu`` times the compressive normal impulse, depending on the slip speed. The linear law
(constant ``k_t``, ``c_t``) was not affected.

Rolling: elastic-plastic spring with a damper (Ai et al. 2011, model C; LIGGGHTS ``epsd``): the spring torque
``M <- M - k_r w_roll dt`` (kept in the tangent plane, ``k_r = 2.25 k_n mu_r^2 R_eff^2``) is capped at
``mu_r R_eff F_n+`` (the constant directional torque of a rolling contact); below the cap a viscous term
``-2 zeta sqrt(k_r I_eff) w_roll`` is added. See ``tracdem.laws.spheres`` for the reasons.
"""

from __future__ import annotations

import warp as wp

from tracdem.core.types import Real, Vec3
from tracdem.laws.params import MODEL_HERTZ, ContactParams

_MODEL_HERTZ = wp.constant(MODEL_HERTZ)
_SQRT_5_6 = wp.constant(Real(0.9128709291752769))
_SMALL_TILT = wp.constant(Real(1.0e-4))  # x = (xi . n)^2 / |xi|^2 below which the rotation's length factor is a series


@wp.func
def tangential_slider(p: ContactParams, fn_pos: Real, v_t: Vec3, n: Vec3, xi_old: Vec3, k_t: Real, c_t: Real,
                      dt: Real):
    """New tangential history xi (m) and tangential force on j (N); ``fn_pos = max(F_n, 0)`` (N). Nothing to do
    without friction."""
    zero = Real(0.0)
    xi = Vec3(zero, zero, zero)
    f_t = Vec3(zero, zero, zero)
    if p.mu_s > zero:
        l2_old = wp.length_sq(xi_old)
        if l2_old > zero:
            c = wp.dot(xi_old, n)
            xi = xi_old - c * n
            c2 = c * c
            if c2 < _SMALL_TILT * l2_old:
                # the usual case, the tangent plane tilted by a small angle since the last step: the length
                # factor 1 / sqrt(1 - x), x = c^2 / |xi_old|^2 < 1e-4, by its series to x^3 (error below 3e-17)
                x = c2 / l2_old
                xi = xi * (Real(1.0) + x * (Real(0.5) + x * (Real(0.375) + x * Real(0.3125))))
            else:
                l2_new = wp.length_sq(xi)
                if l2_new > zero:
                    xi = xi * wp.sqrt(l2_old / l2_new)
        xi = xi + v_t * dt
        f_t = -k_t * xi - c_t * v_t
        ft2 = wp.length_sq(f_t)
        f_lim = p.mu_s * fn_pos
        if ft2 > f_lim * f_lim:
            f_t = f_t * (p.mu_k * fn_pos / wp.sqrt(ft2))
            # sliding: the spring part alone is stored (the damper's share is not elastic displacement)
            if k_t > zero:
                xi = -f_t / k_t
            else:
                xi = Vec3(zero, zero, zero)
    return xi, f_t


@wp.func
def rolling_resistance(p: ContactParams, fn_pos: Real, w_rel: Vec3, n: Vec3, mr_old: Vec3, k_tan: Real,
                       r_eff: Real, i_eff: Real, dt: Real):
    """Rolling torque on j (N m) and the new spring torque (history, N m); ``fn_pos = max(F_n, 0)`` (N)."""
    zero = Real(0.0)
    torque = Vec3(zero, zero, zero)
    spring = Vec3(zero, zero, zero)
    if p.mu_r > zero:
        w_roll = w_rel - wp.dot(w_rel, n) * n
        k_r = Real(2.25) * k_tan * p.mu_r * p.mu_r * r_eff * r_eff
        spring = mr_old - wp.dot(mr_old, n) * n - k_r * dt * w_roll
        m_max = p.mu_r * r_eff * fn_pos
        m_abs = wp.length(spring)
        if m_abs > m_max:
            spring = spring * (m_max / m_abs)
            torque = spring
        else:
            zeta_r = p.zeta
            if p.model == _MODEL_HERTZ:
                zeta_r = -p.beta * _SQRT_5_6
            torque = spring - Real(2.0) * zeta_r * wp.sqrt(k_r * i_eff) * w_roll
    return torque, spring
