"""Hertz-Mindlin law for spheres (Di Renzo & Di Maio 2004, as LIGGGHTS ``hertz``; docs/physics.md,
"Spheres: Hertz-Mindlin"): ``F_n = 4/3 E* sqrt(R*) d^1.5 - c_n v_n``, ``k_t = 8 G* sqrt(R* d)``, damping from the
restitution. E* and G* come from the two materials' E and nu (a wall without a material is rigid). The stiffness
grows with the overlap, so ``dt = "auto"`` takes a tenth of the Rayleigh time. The ``@wp.func`` evaluation is
``tracdem.laws.spheres.sphere_contact_law``."""

from tracdem.laws.base import SPHERE_PAIRS, Law

LAW = Law(name="hertz", kind="normal", code=1, pair_types=SPHERE_PAIRS, history=2, stiffness=None,
          needs_moduli=True, stiffness_unit="-",
          summary="Hertz-Mindlin: F_n = 4/3 E* sqrt(R*) d^1.5 - c_n v_n, k_t = 8 G* sqrt(R* d), from E and nu",
          reference="Di Renzo & Di Maio (2004); LIGGGHTS hertz")
