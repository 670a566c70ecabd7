"""The cohesion laws of the registry behind one ``@wp.func``: the kernels call ``cohesion_attraction`` where a
scene has a cohesive pair (their ``cohesive`` variant), and it evaluates the pair's cohesion law (unrolled at
code generation over ``tracdem.laws.registry.COHESION_LAWS``; a pair without cohesion gets 0).

Convention: the attraction (N, >= 0 for an attraction) pulls the two bodies together along the contact normal:
the kernels add ``-F_c n`` to the force on j (``n`` from i to j). It is added after the normal law's Coulomb limit
was taken, so a cohesive contact under zero net load still has the friction of its repulsive part
(docs/physics.md, "Cohesion")."""

from __future__ import annotations

import warp as wp

from tracdem.core.types import Real
from tracdem.laws.params import ContactParams
from tracdem.laws.registry import COHESION_LAWS


@wp.func
def cohesion_attraction(p: ContactParams, area: Real, depth: Real):
    """Attraction (N) of the pair's cohesion law from the contact area (m^2) and depth (m); 0 without one."""
    f = Real(0.0)
    for m in range(wp.static(len(COHESION_LAWS))):
        if p.cohesion == wp.static(COHESION_LAWS[m].code):
            f = wp.static(COHESION_LAWS[m].attraction)(p.coh, area, depth)
    return f
