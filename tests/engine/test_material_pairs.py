"""Contact parameters per material pair and per material-wall pair (Scene.contact_for; docs/physics.md,
"Material pairs"), from the shipped glass/steel scenario.

Each probe is a pair of spheres (or a sphere on the box floor) at overlap d with a tangential relative speed
so large that the first step slides: with e = 0.5 the trial force ``k_t v_t dt + c_t v_t`` exceeds
``mu F_n`` many times over, and the contact then carries ``|F_t| = mu F_n+`` with ``F_n = k_n d`` (no normal
motion, so no normal damping). The ratio ``|F_t| / F_n`` of each probe is therefore its pair's mu to rounding.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tracdem.core.errors import ScenarioError
from tracdem.io.scenario import load_scenario
from tracdem.simulation import Simulation

ROOT = Path(__file__).resolve().parents[2]
MIXTURE = ROOT / "scenarios" / "glass-steel-mixture.toml"
R = 0.005
D = 1e-4


def test_the_scenario_names_each_pair():
    scene = load_scenario(MIXTURE).scene
    mu = {(p, a, b): scene.contact_for(p, a, b)[0].mu_s
          for p, a, b in (("sphere-sphere", "glass", "glass"), ("sphere-sphere", "steel", "steel"),
                          ("sphere-sphere", "glass", "steel"), ("sphere-sphere", "steel", "glass"),
                          ("sphere-wall", "glass", "steel"), ("sphere-wall", "steel", "steel"),
                          ("sphere-wall", "glass", None))}
    assert mu == {("sphere-sphere", "glass", "glass"): 0.3, ("sphere-sphere", "steel", "steel"): 0.7,
                  ("sphere-sphere", "glass", "steel"): 0.5, ("sphere-sphere", "steel", "glass"): 0.5,
                  ("sphere-wall", "glass", "steel"): 0.5, ("sphere-wall", "steel", "steel"): 0.7,
                  ("sphere-wall", "glass", None): 0.5}


def test_each_pair_uses_its_own_parameters(device):
    sc = load_scenario(MIXTURE)
    scene = sc.scene
    # probes on the floor of the box (y = 0), far below the inlets (y >= 0.15): three sliding sphere pairs at
    # height 0.05, and a glass and a steel sphere sliding on the floor
    probes = {("glass", "glass"): 0.02, ("steel", "steel"): 0.05, ("glass", "steel"): 0.08}
    first = scene.n_initial
    for (a, b), z in probes.items():
        scene.add_spheres([[0.03, 0.05, z]], R, material=a, velocities=[[2.5, 0.0, 0.0]])
        scene.add_spheres([[0.03, 0.05 + 2 * R - D, z]], R, material=b, velocities=[[-2.5, 0.0, 0.0]])
    scene.add_spheres([[0.07, R - D, 0.03]], R, material="glass", velocities=[[3.0, 0.0, 0.0]])
    scene.add_spheres([[0.07, R - D, 0.07]], R, material="steel", velocities=[[3.0, 0.0, 0.0]])
    sim = Simulation(scene, dt=1e-5, device=device)
    ct = sim.frame().contacts
    i, j = np.asarray(ct.i), np.asarray(ct.j)
    f, n = np.asarray(ct.force), np.asarray(ct.normal)
    fn = np.einsum("ij,ij->i", f, n)
    ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
    ratio = dict()
    for k in range(len(ct)):
        if i[k] >= first:
            ratio[(int(i[k]), int(j[k]))] = ft[k] / fn[k]
    floor = [k for k, w in enumerate(scene.walls) if w.name == "box.y-"]
    assert len(floor) == 1
    wall = -1 - floor[0]  # a wall contact's j
    expected = {(first, first + 1): 0.3, (first + 2, first + 3): 0.7, (first + 4, first + 5): 0.5,
                (first + 6, wall): 0.5, (first + 7, wall): 0.7}  # glass and steel on the steel floor
    assert set(expected) <= set(ratio), (ratio, expected)
    for key, mu in expected.items():
        assert ratio[key] == pytest.approx(mu, rel=1e-12), key
    # F_n = k_n d for every probe (no normal motion, so no normal damping)
    probes = [k for k in range(len(ct)) if i[k] >= first]
    np.testing.assert_allclose(fn[probes], 5000.0 * D, rtol=1e-9)


def test_a_pair_without_parameters_is_refused():
    text = MIXTURE.read_text()
    # without the default set, a glass-glass pair has no parameters
    a = text.index("[contact.particle_particle]")
    b = text.index("[[contact.pairs]]")
    with pytest.raises(ScenarioError) as e:
        from tracdem.io.scenario import parse_scenario

        parse_scenario(text[:a] + text[b:])
    assert e.value.field == "contact.particle_particle" and "'glass' against 'glass'" in str(e.value)
