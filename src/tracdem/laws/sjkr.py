"""Simplified JKR cohesion (LIGGGHTS ``cohesion sjkr``): an extra normal attraction ``F_c = k_c A``.

k_c (J/m^3 = N/m^2) is the cohesion energy density; A (m^2) the contact area of the pair: for spheres the
geometric area of the circle in which the two surfaces (or the sphere and the wall) intersect,
``pi (R_i^2 - h_i^2)`` (``tracdem.laws.spheres.sphere_contact_area``; with ``area = "hertz"`` the Hertzian
``pi R* d``), for polyhedra the overlap's vector area ``|S|``. The attraction pulls the two bodies together along
the contact normal, acts while they overlap (touch distance 0: the area vanishes at first contact) and is added
to the normal law's force after its Coulomb limit (``tracdem.laws.cohesion``).

Consequences (docs/physics.md, "Cohesion"): for equal spheres ``A ~ 2 pi R* d`` at small overlaps, so with the
linear law the net normal stiffness is ``k_n - 2 pi k_c R*`` (a pair with ``2 pi k_c R* > k_n`` collapses); with
Hertz-Mindlin ``F = 4/3 E* sqrt(R*) d^1.5 - k_c A(d)`` has an equilibrium overlap and a largest attraction, the
pull-off force, reached at ``d* ~ (pi k_c sqrt(R*) / E*)^2``. Scenario: ``cohesion = { model = "sjkr",
energy_density = 1e5 }`` in any contact set.
"""

from __future__ import annotations

from typing import Literal

import warp as wp

from tracdem.core.schema import Section, documented
from tracdem.core.types import Real
from tracdem.laws.base import ALL_PAIRS, Law


class Sjkr(Section):
    """``cohesion = { model = "sjkr", energy_density = ... }``."""

    model: Literal["sjkr"] = documented(unit="-", doc="cohesion law: \"sjkr\", simplified JKR (F_c = k_c A)")
    energy_density: float = documented(unit="J/m^3", doc="cohesion energy density k_c of F_c = k_c A", gt=0)


@wp.func
def sjkr_attraction(coh: wp.vec4d, area: Real, depth: Real):
    """``F_c = k_c A`` (N): ``coh[0]`` = k_c (J/m^3), ``area`` A (m^2); ``depth`` (m) is not used."""
    return coh[0] * area


LAW = Law(name="sjkr", kind="cohesion", code=1, pair_types=ALL_PAIRS, history=0,
          summary="simplified JKR cohesion: attraction F_c = k_c A (k_c in J/m^3, A the contact area)",
          reference="LIGGGHTS cohesion sjkr",
          schema=Sjkr, pack=lambda c: (float(c.energy_density),), attraction=sjkr_attraction)
