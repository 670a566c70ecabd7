"""Time-step limits of the explicit integrator, from the stiffest possible contact.

Linear spring-dashpot: the stiffest oscillator is a contact of stiffness k between two of the lightest particles,
``omega = sqrt(k / m*)`` with ``m* = m_min / 2`` (pairs) or ``m_min`` (walls); the tangential spring also turns the
sphere, which adds ``R^2 / I = 5/2`` to the inverse mass: ``omega_t = sqrt(3.5 k_t / m*)``. The shortest contact
lasts ``T_c = pi / omega_max``.

- ``dt = "auto"`` takes ``T_c / 100``. The restitution of an isolated impact then errs by at most
  ``2 zeta omega_0 dt + (omega_0 dt)^2`` (omega_0 = sqrt(k_n / m*)): the damping force jumps on at first touch and
  off at separation, and a step misplaces each jump by up to one step (tests/verification/test_impact.py,
  measured over entry phases: within 0.5 % for e = 0.5, up to 1.9 % for e = 0.1). Where the restitution of
  strongly damped contacts must be within 1 %, take ``dt <= 0.005 / (zeta omega_0)``.
- The limit: an explicit dt above ``T_c / 8`` is refused (unless forced). Leapfrog is stable for
  ``omega dt < 2``, that is ``dt < 0.64 T_c`` for one spring; a particle held by ``z`` springs vibrates up to
  ``sqrt(z)`` times faster, and ``T_c / 8`` keeps ``omega dt < 2`` for ``z <= 26`` (more than the 12 neighbours
  of a monodisperse packing) and damping ratios up to 1.

Polyhedra: the stiffest possible contact of the volume law is ``k_eff = k_v A_max`` with ``A_max`` the largest
face area of any shape (two faces pressed flat); the depth law's is ``k_n``. The tangential factor is
``1 + m r_b^2 / I_min`` (r_b the bounding radius) instead of 3.5.

Hertz-Mindlin: stiffness grows with the overlap; the estimate is the Rayleigh time
``T_R = pi R_min sqrt(rho / G) / (0.1631 nu + 0.8766)``, ``G = E / (2 (1 + nu))``, of the softest-wave material:
auto takes ``0.1 T_R`` and the limit is ``0.3 T_R`` (LIGGGHTS warns above 0.2 T_R).
"""

from __future__ import annotations

import math

import numpy as np

from tracdem.scene.model import ContactModel, Scene

AUTO_STEPS_PER_CONTACT = 100.0
LIMIT_STEPS_PER_CONTACT = 8.0
HERTZ_AUTO_FRACTION = 0.1
HERTZ_LIMIT_FRACTION = 0.3


def _min_mass(scene: Scene) -> float:
    """The lightest particle the run can hold (kg): spheres 4/3 pi r^3 rho, polyhedra V rho."""
    ms = []
    for k in range(scene.n_initial):
        rho = scene.materials[int(scene.particle_material[k])].density
        s = int(scene.particle_shape[k])
        ms.append(rho * (scene.shapes[s].volume if s >= 0 else 4.0 / 3.0 * math.pi * scene.radii[k] ** 3))
    for inlet in scene.inlets:
        rho = scene.materials[scene.material_index(inlet.material)].density
        ms.append(rho * (inlet.shape.volume if inlet.shape is not None
                         else 4.0 / 3.0 * math.pi * inlet.radius_range()[0] ** 3))
    return min(ms)


def _linear_omega(model: ContactModel, m_star: float, scene: Scene | None = None) -> float:
    """The fastest angular frequency (rad/s) of a contact of this set, from its law's stiffest springs
    (``Law.stiffness``)."""
    k_n, k_t = model.law.stiffness(model, scene)
    rot = 3.5  # a sphere: 1 + m R^2 / I
    if scene is not None and scene.has_polyhedra:
        poly = max(1.0 + s.volume * s.bounding_radius**2 / float(np.min(s.inertia)) for s in scene.shapes)
        poly = 1.0 + (poly - 1.0) / float(scene.inertia_factor)
        rot = max(rot, poly) if scene.has_spheres else poly
    return max(math.sqrt(k_n / m_star), math.sqrt(rot * k_t / m_star))


def rayleigh_time(scene: Scene) -> float:
    t = math.inf
    r_min = scene.min_radius()
    for m in scene.materials:
        if m.youngs_modulus is None or m.poisson_ratio is None:
            continue
        g = m.youngs_modulus / (2.0 * (1.0 + m.poisson_ratio))
        t = min(t, math.pi * r_min * math.sqrt(m.density / g) / (0.1631 * m.poisson_ratio + 0.8766))
    return t


def _contact_sets(scene: Scene) -> list[tuple[ContactModel, bool, str]]:
    """Every distinct parameter set the scene's contacts use, whether it is a wall contact, and where it is."""
    out, seen = [], set()
    for ptype, a, b in scene.present_pairs():
        model, where = scene.contact_for(ptype, a, b)
        wall = ptype.endswith("-wall")
        key = (id(model), wall)
        if key not in seen:
            seen.add(key)
            out.append((model, wall, where))
    return out


def time_step_limits(scene: Scene) -> tuple[float, float, str]:
    """(auto dt, largest accepted dt, a sentence on where they come from), in s."""
    m_min = _min_mass(scene)
    auto, limit, why = math.inf, math.inf, ""
    for model, wall, where in _contact_sets(scene):
        name = where.replace("contact.", "").replace("particle_particle", "particle-particle").replace(
            "particle_wall", "particle-wall")
        if model.law.stiffness is not None:
            t_c = math.pi / _linear_omega(model, m_min if wall else m_min / 2.0, scene)
            a, lim = t_c / AUTO_STEPS_PER_CONTACT, t_c / LIMIT_STEPS_PER_CONTACT
            text = f"{name} contact duration T_c = {t_c:.4g} s (auto T_c/100, limit T_c/8)"
        else:
            t_r = rayleigh_time(scene)
            a, lim = HERTZ_AUTO_FRACTION * t_r, HERTZ_LIMIT_FRACTION * t_r
            text = f"Rayleigh time T_R = {t_r:.4g} s (auto 0.1 T_R, limit 0.3 T_R)"
        if lim < limit:
            auto, limit, why = a, lim, text
    return auto, limit, why
