"""The overlap-volume law for polyhedra (the traction-chain paper's law; docs/physics.md, "Polyhedra: overlap-volume
law"):
``F_n = k_v V - c_n v_n`` along the vector-area normal at the overlap centroid, effective stiffnesses ``k_v A``
and ``k_t,v A`` (k_v, k_t,v in N/m^3). The ``@wp.func`` evaluation is
``tracdem.laws.polyhedra.polyhedron_contact_law``."""

from tracdem.laws.base import POLYHEDRON_PAIRS, Law


def largest_face_area(scene) -> float:
    """The largest face area (m^2) of the scene's shapes: two such faces pressed flat are the stiffest contact."""
    return max(float(max(s.face_areas())) for s in scene.shapes)


def _stiffness(model, scene) -> tuple[float, float]:
    a_max = largest_face_area(scene)
    return float(model.k_n) * a_max, float(model.kt) * a_max


LAW = Law(name="volume", kind="normal", code=2, pair_types=POLYHEDRON_PAIRS, history=2, stiffness=_stiffness,
          stiffness_unit="N/m^3",
          summary="overlap volume: F_n = k_v V - c_n v_n at the overlap centroid, k_eff = k_v A",
          reference="the traction chain networks paper")
