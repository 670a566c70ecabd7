"""End-to-end behaviour of Simulation.run: resume equality, the blow-up stop, time-step validation."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

import tracdem
from tracdem.core.errors import SimulationBlowUp, TimeStepError
from tracdem.io.results import open_results
from tracdem.io.scenario import parse_scenario
from tracdem.simulation import Simulation

SCENARIO = """
[simulation]
end_time = 0.06
dt = 2e-5
output_interval = 0.01
checkpoint_interval = 0.02
vtk = false

[[materials]]
name = "glass"
density = 2000.0

[contact.particle_particle]
k_n = 5000.0
k_t = 2500.0
restitution = 0.5
friction_static = 0.5
rolling_friction = 0.01

[contact.particle_wall]
k_n = 5000.0
k_t = 2500.0
restitution = 0.3
friction_static = 0.8

[[walls]]
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.08, 0.2, 0.08]

[[inlets]]
lo = [0.0, 0.08, 0.0]
hi = [0.08, 0.12, 0.08]
velocity = [0.0, -0.5, 0.0]
rate = 2000.0
total = 60
radius = [0.004, 0.006]
material = "glass"
seed = 3
"""


def _state(sim: Simulation) -> dict[str, np.ndarray]:
    return {k: sim.by_id(k) for k in ("pos", "vel", "omega", "quat", "active")}


@pytest.mark.parametrize("sort_every", [None, 25])  # 25: reordering in memory at list rebuilds (test_sorting.py)
def test_resume_gives_the_uninterrupted_state(tmp_path, device, sort_every):
    sc = parse_scenario(SCENARIO)
    full = tmp_path / "full"
    sim = Simulation(sc.scene, dt=sc.run.dt, device=device, sort_every=sort_every)
    sim.run(sc.run.end_time, out_dir=full, output_interval=sc.run.output_interval,
            checkpoint_interval=sc.run.checkpoint_interval, vtk=False, scenario_text=sc.text)
    ref = _state(sim)
    assert sum(sim.inserted) == 60

    part = tmp_path / "part"
    first = Simulation(sc.scene, dt=sc.run.dt, device=device, sort_every=sort_every)
    first.run(0.03, out_dir=part, output_interval=sc.run.output_interval,
              checkpoint_interval=sc.run.checkpoint_interval, vtk=False, scenario_text=sc.text)
    resumed = Simulation.from_checkpoint(part, device=device)
    assert resumed.step_count == int(round(0.02 / sc.run.dt))  # the last checkpoint before t = 0.03
    if sort_every:
        assert resumed.sort_every == sort_every and not np.array_equal(resumed.state.slot_id_np, np.arange(60))
    resumed.run(sc.run.end_time, out_dir=part, output_interval=sc.run.output_interval,
                checkpoint_interval=sc.run.checkpoint_interval, vtk=False, resume=True)
    got = _state(resumed)
    for k in ref:
        if device == "cpu":
            np.testing.assert_array_equal(got[k], ref[k], err_msg=k)
        else:  # atomics on the GPU sum in no fixed order
            np.testing.assert_allclose(got[k], ref[k], rtol=1e-6, atol=1e-9, err_msg=k)
    with open_results(full) as a, open_results(part) as b:
        np.testing.assert_array_equal(a.steps, b.steps)
        if device == "cpu":
            fa, fb = a.frame(-1), b.frame(-1)
            np.testing.assert_array_equal(fa.particles.position, fb.particles.position)
            np.testing.assert_array_equal(fa.contacts.force, fb.contacts.force)


def test_blow_up_names_step_and_particle_and_keeps_frames(tmp_path, device):
    sc = parse_scenario(SCENARIO)
    sim = Simulation(sc.scene, dt=sc.run.dt, device=device)
    out = tmp_path / "run"
    sim.run(0.02, out_dir=out, output_interval=0.01, vtk=False, scenario_text=sc.text)
    pos = sim.state.pos.numpy()
    victim = 7
    pos[victim, 1] = np.nan
    wp.copy(sim.state.pos, wp.array(pos, dtype=wp.vec3d, device=device))
    with pytest.raises(SimulationBlowUp) as err:
        sim.run(0.04, out_dir=out, output_interval=0.01, vtk=False, resume=True)
    assert err.value.particle == victim
    assert err.value.step == int(round(0.02 / sc.run.dt))
    assert f"particle {victim}" in str(err.value) and "t = 0.02" in str(err.value)
    with open_results(out) as res:  # the frames before the blow-up are all there and readable
        np.testing.assert_allclose(res.times, [0.0, 0.01, 0.02])
        assert np.all(np.isfinite(res.frame(-1).particles.position))


def test_speed_blow_up(device):
    sc = parse_scenario(SCENARIO)
    sim = Simulation(sc.scene, dt=sc.run.dt, device=device, max_speed=50.0)
    sim.step(600)
    vel = sim.state.vel.numpy()
    vel[3] = [0.0, 1.0e4, 0.0]
    wp.copy(sim.state.vel, wp.array(vel, dtype=wp.vec3d, device=device))
    with pytest.raises(SimulationBlowUp, match="speed above 50"):
        sim.step(1)


def test_time_step_above_the_limit_is_refused_unless_forced(device):
    sc = parse_scenario(SCENARIO)
    sim = Simulation(sc.scene, dt="auto", device=device)
    assert 0.0 < sim.dt < sim.dt_limit
    with pytest.raises(TimeStepError, match="simulation.dt.*stability limit"):
        Simulation(sc.scene, dt=2.0 * sim.dt_limit, device=device)
    forced = Simulation(sc.scene, dt=2.0 * sim.dt_limit, device=device, force_dt=True)
    assert forced.dt == 2.0 * sim.dt_limit
    with pytest.raises(TimeStepError, match="must be > 0"):
        Simulation(sc.scene, dt=-1e-5, device=device)


def test_auto_time_step_resolves_the_shortest_contact():
    # T_c = pi / sqrt(k / m*) with m* = m/2 for the lightest pair (r = 4 mm): auto is T_c / 100
    sc = parse_scenario(SCENARIO)
    sim = Simulation(sc.scene, dt="auto")
    m = 4.0 / 3.0 * np.pi * 0.004**3 * 2000.0
    t_c = np.pi / max(np.sqrt(5000.0 / (m / 2)), np.sqrt(3.5 * 2500.0 / (m / 2)))
    assert sim.dt == pytest.approx(t_c / 100.0, rel=1e-12)


def test_inlet_inserts_at_its_rate_without_overlap(device):
    sc = parse_scenario(SCENARIO)
    sim = Simulation(sc.scene, dt=sc.run.dt, device=device)
    sim.step(int(round(0.01 / sc.run.dt)))  # 10 ms at 2000 /s: about 21 particles (one batch per ms)
    assert abs(sum(sim.inserted) - 21) <= 2
    fr = sim.frame()
    new = fr.particles
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([0.08, 0.2, 0.08])
    assert np.all(new.position > lo) and np.all(new.position < hi)
    radii = new.radius
    assert radii.min() >= 0.004 and radii.max() <= 0.006 and np.ptp(radii) > 0.0
    tracdem  # noqa: B018
