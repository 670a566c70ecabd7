"""Contact laws for spheres, each a pure ``@wp.func`` of pair geometry, relative motion, parameters and history.

Conventions: ``n`` is the unit normal from body i towards body j; ``d > 0`` the overlap (m); ``v_rel`` the
velocity of j's material point at the contact minus i's (m/s); ``w_rel = omega_j - omega_i`` (rad/s). Every
function returns quantities acting on **j**; the kernel applies the opposite to i. History ``xi`` is the elastic
tangential displacement (m), a 3-vector kept per contact.

Normal, linear spring-dashpot (LSD): ``F_n = k_n d - c_n (v_rel . n)``, ``c_n = 2 zeta sqrt(k_n m*)``,
``zeta = -ln e / sqrt(pi^2 + ln^2 e)``: an isolated normal impact rebounds with restitution e, duration
``pi / sqrt(k_n/m* (1 - zeta^2))``. No clamp of the (possibly attractive) damping force (docs/physics.md,
"Damping from the restitution coefficient"); friction and rolling resistance see only its compressive part
``F_n+ = max(F_n, 0)`` (an attractive force at the end of a damped contact presses nothing together, so it
carries no friction; ``|F_n|`` gave friction there).

Normal, Hertz-Mindlin (Di Renzo & Di Maio 2004, as in LIGGGHTS ``hertz``): ``F_n = 4/3 E* sqrt(R*) d^1.5
- c_n (v_rel . n)``, ``c_n = -2 sqrt(5/6) beta sqrt(S_n m*)``, ``S_n = 2 E* sqrt(R* d)``,
``beta = ln e / sqrt(ln^2 e + pi^2)``; tangential ``k_t = S_t = 8 G* sqrt(R* d)``,
``c_t = -2 sqrt(5/6) beta sqrt(S_t m*)``.

Tangential and rolling parts: ``tracdem.laws.friction`` (shared with the polyhedral laws).

Tangential spring-slider with history: ``xi`` is rotated into the current tangent plane (keeping its length),
incremented by ``v_t dt``, and ``F_t = -k_t xi - c_t v_t``; if ``|F_t| > mu_s F_n+`` the contact slides with
``|F_t| = mu_k F_n+`` and ``xi`` keeps the spring part alone, ``xi = -F_t / k_t`` (storing the damper's share as
well put damping into the spring, which with Hertz-Mindlin's ``k_t ~ d^(1/2)``, ``c_t ~ d^(1/4)`` turned friction
along the slip in a few % of the steps, ``tracdem.laws.friction``). Linear law:
``c_t = damp_t c_n`` (LIGGGHTS' ``gammat = gamman / 2`` is ``damp_t = 0.5``).

Rolling resistance: while the contact rolls, the constant directional torque
``M_r = -mu_r R_eff F_n+ w_roll / |w_roll|`` (``w_roll`` the part of ``w_rel`` in the tangent plane,
``R_eff = R*``). Regularisation at small ``w_roll``: the torque is the elastic-plastic spring of Ai et al. (2011,
"model C" without its damper; LIGGGHTS' ``epsd2``): ``M_r <- M_r - k_r w_roll dt``, kept in the tangent plane and
capped at ``mu_r R_eff F_n+``, with ``k_r = 2.25 k_n mu_r^2 R_eff^2`` (k_n the current normal stiffness), plus,
while the spring is below the cap, model C's viscous damper ``-c_r w_roll``, ``c_r = 2 zeta sqrt(k_r I_eff)``
with the contact's own damping ratio (none for e = 1). So a rolling contact feels the constant torque above, and
a contact at rest holds any torque below the cap (a sphere stays put on an incline it cannot roll down) instead
of creeping or chattering; its elastic rolling deflection is ``M / k_r``. The spring torque is history, kept per
contact like ``xi``; the returned torque includes the damper, the stored one does not.
"""

from __future__ import annotations

import warp as wp

from tracdem.core.types import Real, Vec3
from tracdem.laws.friction import rolling_resistance, tangential_slider
from tracdem.laws.params import MODEL_HERTZ, ContactParams

_MODEL_HERTZ = wp.constant(MODEL_HERTZ)
_SQRT_5_6 = wp.constant(Real(0.9128709291752769))
_PI = wp.constant(Real(3.141592653589793))


@wp.func
def sphere_contact_area(p: ContactParams, h_i: Real, r_i: Real, d: Real, r_star: Real):
    """Contact area (m^2): geometric ``pi (R_i^2 - h_i^2)`` (circle where the surfaces meet, ``h_i`` the distance
    from centre i to its plane) or Hertzian ``pi R* d``."""
    if p.area_model == 1:
        return _PI * r_star * d
    return _PI * wp.max(r_i * r_i - h_i * h_i, Real(0.0))


@wp.func
def sphere_contact_law(
    p: ContactParams,
    d: Real,
    n: Vec3,
    v_rel: Vec3,
    w_rel: Vec3,
    xi_old: Vec3,
    mr_old: Vec3,
    m_eff: Real,
    r_eff: Real,
    i_eff: Real,
    dt: Real,
):
    """Force (N) and rolling torque (N m) on j, and the new histories: tangential displacement xi (m) and rolling
    torque (N m). See the module docstring.

    Shapes: vectors are 3-vectors in the world frame; scalars SI (d m, m_eff kg, r_eff m, i_eff kg m^2, dt s).
    """
    if p.model != _MODEL_HERTZ:
        force, xi, fn_pos = linear_contact_law(p, d, n, v_rel, xi_old, m_eff, dt)
        torque, spring = rolling_resistance(p, fn_pos, w_rel, n, mr_old, p.k_n, r_eff, i_eff, dt)
        return force, torque, xi, spring
    v_n = wp.dot(v_rel, n)
    sqrt_rd = wp.sqrt(r_eff * d)
    s_n = Real(2.0) * p.e_star * sqrt_rd
    k_t = Real(8.0) * p.g_star * sqrt_rd
    f_el = Real(2.0) / Real(3.0) * s_n * d
    c_n = Real(-2.0) * _SQRT_5_6 * p.beta * wp.sqrt(s_n * m_eff)
    c_t = Real(-2.0) * _SQRT_5_6 * p.beta * wp.sqrt(k_t * m_eff)
    f_n = f_el - c_n * v_n
    fn_pos = wp.max(f_n, Real(0.0))
    xi, f_t = tangential_slider(p, fn_pos, v_rel - v_n * n, n, xi_old, k_t, c_t, dt)
    torque, spring = rolling_resistance(p, fn_pos, w_rel, n, mr_old, s_n, r_eff, i_eff, dt)
    return f_n * n + f_t, torque, xi, spring


@wp.func
def linear_contact_law(p: ContactParams, d: Real, n: Vec3, v_rel: Vec3, xi_old: Vec3, m_eff: Real, dt: Real):
    """The linear spring-dashpot normal force and the tangential spring-slider, without the rolling part: force on
    j (N), the new tangential history xi (m) and ``F_n+ = max(F_n, 0)`` (N), which the rolling part takes.
    :func:`sphere_contact_law` of a linear contact set is this plus ``rolling_resistance``; the contact kernel's
    variant for scenes whose particle pairs are all of one linear contact set without rolling resistance calls it
    directly. Shapes and units as in :func:`sphere_contact_law`."""
    zero = Real(0.0)
    v_n = wp.dot(v_rel, n)
    c_n = zero
    c_t = zero
    if p.zeta > zero:
        c_n = Real(2.0) * p.zeta * wp.sqrt(p.k_n * m_eff)
        c_t = p.damp_t * c_n
    f_n = p.k_n * d - c_n * v_n
    fn_pos = wp.max(f_n, Real(0.0))
    xi, f_t = tangential_slider(p, fn_pos, v_rel - v_n * n, n, xi_old, p.k_t, c_t, dt)
    return f_n * n + f_t, xi, fn_pos
