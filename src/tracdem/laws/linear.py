"""Linear spring-dashpot law for spheres (Cundall & Strack 1979; LIGGGHTS ``hooke``; docs/physics.md, "Spheres:
linear spring-dashpot"). ``F_n = k_n d - c_n v_n``, ``c_n = 2 zeta sqrt(k_n m*)``, tangential spring-slider with
``k_t``, ``c_t = damp_t c_n``, Coulomb friction and rolling resistance (``tracdem.laws.friction``). The
``@wp.func`` evaluation is ``tracdem.laws.spheres.linear_contact_law``."""

from tracdem.laws.base import SPHERE_PAIRS, Law


def _stiffness(model, scene) -> tuple[float, float]:
    return float(model.k_n), float(model.kt)


LAW = Law(name="linear", kind="normal", code=0, pair_types=SPHERE_PAIRS, history=2, stiffness=_stiffness,
          summary="linear spring-dashpot: F_n = k_n d - c_n v_n; tangential spring-slider k_t, Coulomb friction",
          reference="Cundall & Strack (1979); LIGGGHTS hooke")
