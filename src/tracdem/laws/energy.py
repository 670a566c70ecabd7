"""The energy-conserving law for polyhedra (after Feng 2021; docs/physics.md, "Polyhedra: energy-conserving law"):
force and torques from the potential ``W(V) = k_v V^2 / (2 A_ref)``, so that with e = 1 and mu = 0 the energy is
conserved for any contact kind. The ``@wp.func`` evaluation is ``tracdem.laws.polyhedra.polyhedron_contact_law``
(total force) with the conservative torques applied in ``tracdem.collide.polyhedra``."""

from tracdem.laws.base import POLYHEDRON_PAIRS, Law
from tracdem.laws.volume import largest_face_area


def _stiffness(model, scene) -> tuple[float, float]:
    a_max = largest_face_area(scene)
    return float(model.k_n) * a_max, float(model.kt) * a_max


LAW = Law(name="energy", kind="normal", code=4, pair_types=POLYHEDRON_PAIRS, history=2, stiffness=_stiffness,
          stiffness_unit="N/m^3",
          summary="energy-conserving: W(V) = k_v V^2 / (2 A_ref), F = W'(V) S, torques from the vector-area moment",
          reference="Feng (2021), Comput. Methods Appl. Mech. Engrg. 373, 113454")
