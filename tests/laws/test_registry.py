"""The contact-law registry is the one place laws are named: the scenario schema, Scene.validate, dt = "auto" and
the docs' law table all follow it."""

from __future__ import annotations

import typing
from pathlib import Path

import pytest

from tracdem import ContactModel, Scene
from tracdem.core.errors import ScenarioError
from tracdem.integrate.timestep import time_step_limits
from tracdem.laws.base import PAIR_TYPES
from tracdem.laws.registry import COHESION, LAWS, NORMAL, laws_serving, laws_table

ROOT = Path(__file__).resolve().parents[2]


def test_docs_law_table_is_the_registry():
    assert laws_table() in (ROOT / "docs" / "physics.md").read_text()


def test_schema_choices_come_from_the_registry():
    from tracdem.io.scenario import ContactSection

    assert set(typing.get_args(ContactSection.model_fields["model"].annotation)) == set(NORMAL)


def test_every_pair_type_has_a_normal_law():
    for ptype in PAIR_TYPES:
        assert laws_serving(ptype), ptype
    assert all(law.kind in ("normal", "cohesion") for law in LAWS)
    assert all(law.history <= 2 for law in LAWS)  # the contact list keeps two 3-vectors of history per contact


@pytest.mark.parametrize("name", sorted(NORMAL))
def test_validation_and_time_step_of_each_normal_law(name):
    law = NORMAL[name]
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("m", density=2500.0, youngs_modulus=1e7, poisson_ratio=0.3)
    model = ContactModel(model=name, restitution=0.5) if law.needs_moduli else \
        ContactModel(model=name, k_n=5e7 if law.stiffness_unit == "N/m^3" else 5e3, restitution=0.5)
    sc.set_contact("particle-particle", model)
    if law.serves("sphere-sphere"):
        sc.add_spheres([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0]], 0.005, material="m")
    else:
        from tracdem.shapes.polyhedron import ConvexPolyhedron

        sc.add_polyhedra(ConvexPolyhedron.cube(0.01), [[0.0, 0.0, 0.0], [0.03, 0.0, 0.0]], material="m")
    sc.validate()
    auto, limit, why = time_step_limits(sc)
    assert 0.0 < auto < limit
    assert ("Rayleigh" in why) == (law.stiffness is None)


def test_unknown_law_and_cohesion_are_refused():
    with pytest.raises(ScenarioError) as e:
        ContactModel(model="nonesuch", k_n=1.0).validate("contact.particle_particle")
    assert e.value.field == "contact.particle_particle.model"
    for name in NORMAL:
        assert repr(name) in str(e.value)
    with pytest.raises(ScenarioError) as e:
        ContactModel(k_n=1.0, cohesion={"model": "nonesuch"}).validate("contact.particle_particle")
    assert e.value.field == "contact.particle_particle.cohesion.model"
    assert all(law.schema is not None for law in COHESION.values())
