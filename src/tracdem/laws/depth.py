"""The equivalent-depth law for polyhedra (docs/physics.md, "Polyhedra: equivalent-depth law"):
``F_n = k_n V / A - c_n v_n`` (the equivalent depth V / A; k_n, k_t in N/m). The ``@wp.func`` evaluation is
``tracdem.laws.polyhedra.polyhedron_contact_law``."""

from tracdem.laws.base import POLYHEDRON_PAIRS, Law


def _stiffness(model, scene) -> tuple[float, float]:
    return float(model.k_n), float(model.kt)


LAW = Law(name="depth", kind="normal", code=3, pair_types=POLYHEDRON_PAIRS, history=2, stiffness=_stiffness,
          summary="equivalent depth: F_n = k_n V / A - c_n v_n",
          reference="docs/physics.md")
