"""Frames and checkpoints fall at the steps nearest the multiples of their intervals, and intervals shorter than
the time step are refused (before: dt = "auto" was shrunk to the interval, so a 2 s run became 2e7 steps; an
explicit dt wrote a frame every step)."""

from __future__ import annotations

import numpy as np
import pytest

from tracdem import ContactModel, Scene
from tracdem.core.errors import ScenarioError
from tracdem.io.results import open_results
from tracdem.simulation import Simulation


def _scene() -> Scene:
    sc = Scene()
    sc.add_material("glass", density=2500.0)
    sc.set_contact("particle-particle", ContactModel(k_n=5000.0, restitution=0.5))
    sc.set_contact("particle-wall", ContactModel(k_n=5000.0, restitution=0.5))
    sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    sc.add_spheres([[0.0, 0.02, 0.0]], 0.005, material="glass")
    return sc


def test_output_interval_below_the_auto_step_is_refused():
    auto = Simulation(_scene()).dt
    with pytest.raises(ScenarioError) as e:
        Simulation(_scene(), output_interval=0.5 * auto)
    assert e.value.field == "simulation.output_interval" and "shorter than the time step" in str(e.value)
    assert Simulation(_scene(), output_interval=3.5 * auto).dt <= auto  # shortened to divide the interval


@pytest.mark.parametrize("key", ["output_interval", "checkpoint_interval"])
def test_intervals_below_an_explicit_step_are_refused(tmp_path, key):
    sim = Simulation(_scene(), dt=1e-5)
    kwargs = {"output_interval": 1e-3, key: 4e-6}
    with pytest.raises(ScenarioError) as e:
        sim.run(1e-3, out_dir=tmp_path / "out", vtk=False, **kwargs)
    assert e.value.field == f"simulation.{key}" and "1e-05" in str(e.value)
    assert sim.step_count == 0


def test_frames_fall_on_the_multiples_of_the_interval_without_drift(tmp_path, device):
    dt = 3e-5  # does not divide 0.01 s (333.33 steps)
    sim = Simulation(_scene(), dt=dt, device=device)
    sim.run(0.1, out_dir=tmp_path / "run", output_interval=0.01, vtk=False)
    with open_results(tmp_path / "run" / "results.h5") as res:
        t = np.asarray(res.times)
    assert t.size == 11  # 0, 0.01, ..., 0.1: no near-duplicate last frame
    np.testing.assert_allclose(t, 0.01 * np.arange(11), rtol=0, atol=0.5 * dt + 1e-15)
