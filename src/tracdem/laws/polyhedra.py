"""Contact laws for convex polyhedra, pure ``@wp.func`` of the overlap geometry (docs/physics.md, "Contact laws").

Inputs: overlap volume V (m^3), contact area A = |S| (m^2), unit normal n = S / |S| from i towards j, the
velocity of j's material point at the overlap centroid minus i's (m/s), ``w_rel = omega_j - omega_i``, histories.
Everything returned acts on j.

- ``volume`` (the paper's law): ``F_n = k_v V - c_n (v_rel . n)`` along n, ``k_v`` in N/m^3 (``p.k_n``), with the
  effective stiffness ``k_eff = k_v A`` for the damping ``c_n = 2 zeta sqrt(k_eff m*)``; tangential spring-slider
  with ``k_t,eff = k_t,v A`` (``p.k_t`` in N/m^3), ``c_t = damp_t c_n``.
- ``depth``: ``F_n = k_n V / A - c_n (v_rel . n)`` (the equivalent depth V / A; ``k_n``, ``k_t`` in N/m),
  ``c_n = 2 zeta sqrt(k_n m*)``.
- ``energy`` (beyond the paper, after Feng 2021, "An energy-conserving contact theory for discrete element
  modelling of arbitrarily shaped particles"): the normal force and its torques derive from the potential
  ``W(V) = k_v V^2 / (2 A_ref)``: ``F_j = W'(V) S`` (``S = -dV/dx_j``), and the torques come from the moment of
  the vector area ``G = sum_f A_f c_f x n_f`` over the overlap's faces on i: ``M_i = -W' G``,
  ``M_j = W' (G - (x_j - x_i) x S)`` (``tracdem.shapes.overlap.overlap_polyhedra_moment``), so that with e = 1 and
  mu = 0 the total energy is conserved for any shapes and contact kinds (the volume law, which puts ``k_v V`` at
  the overlap centroid, is not: it can gain or lose energy in edge and vertex contacts). ``A_ref`` (m^2) is the
  smaller of the two shapes' largest face areas, so that a flat face-to-face contact of equal cubes carries
  exactly ``k_v V`` as in the volume law. Damping (``k_eff = k_v A^2 / A_ref``, the face-to-face stiffness),
  friction and rolling act at the overlap centroid as in the volume law. The law returns the total force; the
  kernel applies the conservative part ``W' S`` with the torques above and the rest at the centroid.
Rolling resistance and Coulomb friction as for spheres (``tracdem.laws.friction``), with ``R_eff`` the reduced
bounding radius: both see the compressive normal force ``F_n+ = max(F_n, 0)`` only (the unclamped damping makes
``F_n`` attractive at the end of a contact, which presses nothing together and so carries no friction), and while
sliding the stored tangential displacement is the spring part alone, ``xi = -F_t / k_t`` (the damper's share stored
as well would come back from the spring at the next step's stiffness).
"""

from __future__ import annotations

import warp as wp

from tracdem.core.types import Real, Vec3
from tracdem.laws.friction import rolling_resistance, tangential_slider
from tracdem.laws.params import MODEL_DEPTH, MODEL_ENERGY, ContactParams

_MODEL_DEPTH = wp.constant(MODEL_DEPTH)
_MODEL_ENERGY = wp.constant(MODEL_ENERGY)


@wp.func
def polyhedron_contact_law(
    p: ContactParams,
    volume: Real,
    area: Real,
    n: Vec3,
    v_rel: Vec3,
    w_rel: Vec3,
    xi_old: Vec3,
    mr_old: Vec3,
    m_eff: Real,
    r_eff: Real,
    i_eff: Real,
    a_ref: Real,
    dt: Real,
):
    """Force (N) and rolling torque (N m) on j, new tangential history (m) and rolling spring torque (N m).
    ``a_ref`` (m^2) is used by the energy law only."""
    zero = Real(0.0)
    v_n = wp.dot(v_rel, n)
    f_el = zero
    k_eff = zero
    k_t = zero
    if p.model == _MODEL_DEPTH:
        f_el = p.k_n * volume / area
        k_eff = p.k_n
        k_t = p.k_t
    elif p.model == _MODEL_ENERGY:
        f_el = p.k_n * volume * area / a_ref
        k_eff = p.k_n * area * area / a_ref
        k_t = p.k_t * area
    else:
        f_el = p.k_n * volume
        k_eff = p.k_n * area
        k_t = p.k_t * area
    c_n = zero
    c_t = zero
    if p.zeta > zero:
        c_n = Real(2.0) * p.zeta * wp.sqrt(k_eff * m_eff)
        c_t = p.damp_t * c_n
    f_n = f_el - c_n * v_n
    fn_pos = wp.max(f_n, Real(0.0))
    xi, f_t = tangential_slider(p, fn_pos, v_rel - v_n * n, n, xi_old, k_t, c_t, dt)
    torque, spring = rolling_resistance(p, fn_pos, w_rel, n, mr_old, k_eff, r_eff, i_eff, dt)
    return f_n * n + f_t, torque, xi, spring
