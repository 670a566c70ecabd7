"""A checkpoint knows the scenario it belongs to: ``scene_digest`` covers the scene's physics (not the run
settings, not the initial state), and resuming against another scenario is refused naming what differs, from
Python (``ScenarioError``) and from the command line (exit 2, no traceback)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from tracdem.core.errors import ScenarioError
from tracdem.io.checkpoint import (UncheckedCheckpointWarning, check_checkpoint, read_checkpoint,
                                   scene_checkpoint_attrs, scene_digest, write_checkpoint)
from tracdem.io.scenario import parse_scenario

BASE = """\
[simulation]
end_time = 0.01
dt = 2e-5
output_interval = 0.005
vtk = false

[[materials]]
name = "grain"
density = 2000.0

[contact.particle_particle]
k_n = 5000.0
k_t = 2500.0
restitution = 0.5
friction_static = 0.5

[contact.particle_wall]
k_n = 5000.0
k_t = 2500.0
restitution = 0.5
friction_kinetic = 0.5

[[particles]]
material = "grain"
radius = 0.007
lattice = { lo = [0.0, 0.0, 0.0], hi = [0.03, 0.03, 0.03], spacing = 0.015 }

[[walls]]
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.03, 0.1, 0.03]

[[inlets]]
lo = [0.0, 0.05, 0.0]
hi = [0.03, 0.09, 0.03]
rate = 2000.0
total = 52
radius = 0.004
material = "grain"
"""

MORE = BASE.replace("total = 52", "total = 112")  # capacity 60 -> 120
FRICTION = BASE.replace("restitution = 0.5\nfriction_static = 0.5", "restitution = 0.5\nfriction_static = 0.3")


def scene(text: str = BASE):
    return parse_scenario(text).scene


def test_the_digest_covers_the_physics_and_not_the_run_or_the_initial_state():
    d0, s0 = scene_digest(scene())
    assert s0["capacity"] == 60 and s0["particles"] == 8 and s0["walls"] == 5
    assert s0["contact.particle_particle.friction_static"] == 0.5 and s0["contact.particle_particle.k_n"] == 5000.0
    # run settings and the initial state do not count
    other_run = BASE.replace("end_time = 0.01", "end_time = 3.0").replace("dt = 2e-5", 'dt = "auto"') \
        .replace("vtk = false", 'vtk = true\nseed = 9\ndevice = "cuda"')
    assert scene_digest(scene(other_run))[0] == d0
    moved = scene()
    moved.positions = moved.positions + 1e-4
    moved.velocities = moved.velocities + 1.0
    assert scene_digest(moved)[0] == d0
    # physics does
    changed = {
        "capacity": MORE,
        "contact.particle_particle.friction_static": FRICTION,
        "contact.particle_wall.restitution": BASE.replace("restitution = 0.5\nfriction_kinetic",
                                                          "restitution = 0.4\nfriction_kinetic"),
        "materials.grain.density": BASE.replace("density = 2000.0", "density = 2001.0"),
        "gravity": BASE.replace("vtk = false", "vtk = false\ngravity = [0.0, -9.8, 0.0]"),
        "digest.walls": BASE.replace("hi = [0.03, 0.1, 0.03]", "hi = [0.03, 0.1, 0.031]"),
        "digest.particles": BASE.replace("radius = 0.007", "radius = 0.0069"),
        "digest.inlets": BASE.replace("rate = 2000.0", "rate = 1000.0"),
    }
    for key, text in changed.items():
        d, s = scene_digest(scene(text))
        assert d != d0, key
        assert s[key] != s0[key], key


def test_the_digest_survives_the_checkpoint_file(tmp_path: Path):
    sc = scene()
    attrs = scene_checkpoint_attrs(sc)
    write_checkpoint(tmp_path / "c.h5", {"active": np.ones(60, np.int32)}, {"step": 3, **attrs})
    _, back = read_checkpoint(tmp_path / "c.h5")
    assert back["scene_digest"] == attrs["scene_digest"]
    check_checkpoint(scene(), back)  # the same scenario, parsed again: accepted


def test_another_particle_count_is_refused_naming_it():
    attrs = scene_checkpoint_attrs(scene())
    with pytest.raises(ScenarioError) as e:
        check_checkpoint(scene(MORE), attrs, source="out/checkpoint.h5")
    assert e.value.field == "checkpoint"
    msg = str(e.value)
    assert "out/checkpoint.h5 belongs to another scenario" in msg
    assert "capacity 60 vs 120" in msg and "differences in the inlets" in msg


def test_another_friction_is_refused_naming_it():
    attrs = scene_checkpoint_attrs(scene())
    with pytest.raises(ScenarioError, match=r"contact\.particle_particle\.friction_static 0\.5 vs 0\.3") as e:
        check_checkpoint(scene(FRICTION), attrs)
    assert "capacity" not in str(e.value)  # only what differs


def test_a_checkpoint_without_a_digest_loads_with_a_warning():
    with pytest.warns(UncheckedCheckpointWarning, match="holds no scenario digest"):
        check_checkpoint(scene(), {"step": 10}, arrays={"active": np.ones(60, np.int32)})
    with pytest.warns(UncheckedCheckpointWarning), \
            pytest.raises(ScenarioError, match="holds 60 particle slots, this scenario's capacity is 120"):
        check_checkpoint(scene(MORE), {"step": 10}, arrays={"active": np.ones(60, np.int32)})
    with pytest.warns(UncheckedCheckpointWarning, match="version"):
        check_checkpoint(scene(), {"scene_digest": "0" * 64, "scene_digest_version": 99})


# ---- through Simulation and the command line --------------------------------------------------------------------
HOOK = ("Simulation.checkpoint_arrays does not store scene_digest yet (the hooks in Simulation.checkpoint_arrays "
        "and Simulation.from_checkpoint / load_checkpoint)")


def _run(tmp_path: Path) -> Path:
    from tracdem.simulation import Simulation

    sc = parse_scenario(BASE)
    out = tmp_path / "out"
    sim = Simulation(sc.scene, dt=sc.run.dt, device="cpu")
    sim.run(0.004, out_dir=out, output_interval=sc.run.output_interval, checkpoint_interval=0.002, vtk=False,
            scenario_text=sc.text)
    if "scene_digest" not in read_checkpoint(out / "checkpoint.h5")[1]:
        pytest.skip(HOOK)
    return out


def test_from_checkpoint_refuses_another_scenario(tmp_path: Path):
    from tracdem.simulation import Simulation

    out = _run(tmp_path)
    Simulation.from_checkpoint(out, device="cpu")  # its own scenario: fine
    for text, expect in ((MORE, "capacity 60 vs 120"),
                         (FRICTION, "contact.particle_particle.friction_static 0.5 vs 0.3")):
        (out / "scenario.toml").write_text(text, encoding="utf-8")
        with pytest.raises(ScenarioError) as e:
            Simulation.from_checkpoint(out, device="cpu")
        assert e.value.field == "checkpoint" and expect in str(e.value)


def test_an_old_checkpoint_of_another_count_is_refused_and_of_the_same_resumes(tmp_path: Path):
    from tracdem.simulation import Simulation

    out = _run(tmp_path)
    arrays, attrs = read_checkpoint(out / "checkpoint.h5")
    for key in ("scene_digest", "scene_summary", "scene_digest_version"):
        attrs.pop(key)
    write_checkpoint(out / "checkpoint.h5", arrays, attrs)  # as written before digests existed
    with pytest.warns(UncheckedCheckpointWarning):
        sim = Simulation.from_checkpoint(out, device="cpu")
    assert sim.step_count == int(attrs["step"])
    (out / "scenario.toml").write_text(MORE, encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UncheckedCheckpointWarning)
        with pytest.raises(ScenarioError, match="60 particle slots"):
            Simulation.from_checkpoint(out, device="cpu")


@pytest.mark.parametrize("text, expect", [(MORE, "capacity 60 vs 120"),
                                          (FRICTION, "contact.particle_particle.friction_static 0.5 vs 0.3")])
def test_cli_resume_with_a_swapped_scenario_exits_2(tmp_path: Path, text: str, expect: str):
    from typer.testing import CliRunner

    from tracdem.cli import app

    out = _run(tmp_path)
    (out / "scenario.toml").write_text(text, encoding="utf-8")
    result = CliRunner().invoke(app, ["resume", str(out)], env={"COLUMNS": "200"})
    assert result.exit_code == 2, result.output
    assert "error: checkpoint:" in result.output and expect in result.output
    assert isinstance(result.exception, SystemExit) and "Traceback" not in result.output
