"""What a contact law declares: the ``Law`` record that each law module exports as ``LAW``.

A law is one module of ``tracdem.laws`` plus one line in ``tracdem.laws.registry``. The record tells the rest of
the engine everything it needs about the law without naming it anywhere else:

- ``name`` (the scenario's ``model = "..."`` or ``cohesion = { model = "..." }``), ``kind`` and ``code`` (the
  integer stored in ``ContactParams.model`` for a normal law, ``ContactParams.cohesion`` for a cohesion law);
- ``pair_types``: the pair types whose geometry the law takes (``PAIR_TYPES``): sphere laws take a distance and
  serve sphere-sphere, sphere-polyhedron (on the polyhedron's closest feature) and sphere-wall contacts;
  polyhedron laws take an overlap volume and serve polyhedron-polyhedron and polyhedron-wall contacts;
- ``history``: 3-vectors of history kept per contact (tangential displacement, rolling spring torque);
- ``stiffness``: the stiffest normal and tangential spring (N/m) the law can form in a scene, for ``dt = "auto"``
  (``None``: stiffness grows with the overlap, the Rayleigh time is used instead, as for Hertz-Mindlin);
- ``touch_distance``: how far apart (m) two surfaces begin to interact (0: at contact; a cohesive law with a
  reach beyond contact returns its range, and the neighbour list and the kernels widen their reach by it);
- normal laws: ``stiffness_unit`` of ``k_n``/``k_t`` and ``needs_moduli`` (E and nu of the materials);
- cohesion laws (an extra normal attraction added to the force of the pair's normal law, after its Coulomb limit
  is taken): ``schema``, the pydantic model of the law's sub-table (field units and docs with the fields),
  ``pack`` (schema -> up to ``COHESION_SLOTS`` floats in ``ContactParams.coh``) and ``attraction``, a pure
  ``@wp.func (coh: wp.vec4d, area: Real, depth: Real) -> Real``: the attraction magnitude (N) pulling the two
  bodies together, from the contact area A (m^2) and the depth d (m, > -touch_distance).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

#: every pair type of the engine: the two bodies of a contact (walls are planes and polygons)
PAIR_TYPES = ("sphere-sphere", "sphere-polyhedron", "polyhedron-polyhedron", "sphere-wall", "polyhedron-wall")
SPHERE_PAIRS = frozenset({"sphere-sphere", "sphere-polyhedron", "sphere-wall"})
POLYHEDRON_PAIRS = frozenset({"polyhedron-polyhedron", "polyhedron-wall"})
ALL_PAIRS = frozenset(PAIR_TYPES)
#: floats a cohesion law may keep in ``ContactParams.coh``
COHESION_SLOTS = 4


def _no_reach(params: Any) -> float:
    return 0.0


@dataclass(frozen=True)
class Law:
    """A contact law's declaration (see the module docstring)."""

    name: str
    kind: str  # "normal" or "cohesion"
    code: int
    pair_types: frozenset
    summary: str
    reference: str
    history: int = 0
    stiffness: Callable[[Any, Any], tuple[float, float]] | None = None
    touch_distance: Callable[[Any], float] = _no_reach
    stiffness_unit: str = "N/m"
    needs_moduli: bool = False
    schema: type | None = None
    pack: Callable[[Any], tuple[float, ...]] | None = None
    attraction: Any = None

    def serves(self, pair_type: str) -> bool:
        return pair_type in self.pair_types
