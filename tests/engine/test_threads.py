"""Threads: the results are bitwise the same for T = 1, 2, 3 and 5 threads (spheres with plane and mesh walls and
rolling resistance, reordering in memory; polyhedra with walls; inlets; a run resumed on another thread count),
and the thread count comes from the argument, the scenario, the command line or $TRACDEM_THREADS."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tracdem import ContactModel, Inlet, Scene, Simulation
from tracdem.engine.threads import RangeBalance, available_cores, balanced_ranges, ranges_for, thread_count

COUNTS = (1, 2, 3, 5)


def _spheres(mesh: bool = True) -> Scene:
    sc = Scene()
    sc.add_material("g", density=2500.0)
    sc.particle_particle = sc.particle_wall = ContactModel(k_n=1e4, restitution=0.5, friction_static=0.4,
                                                           rolling_friction=0.02)
    sc.add_box((0.0, 0.0, 0.0), (0.1, 0.4, 0.1))
    v = np.array([[0, 0.1, 0], [0.1, 0.1, 0], [0.1, 0.1, 0.1], [0, 0.1, 0.1]], float)
    if mesh:
        sc.add_mesh(np.vstack([v, [[0.05, 0.13, 0.05]]]), triangles=[[0, 4, 1], [1, 4, 2], [2, 4, 3], [3, 4, 0]],
                    two_sided=True)  # a tent in the middle of the box: the spheres fall on it and around it
    rng = np.random.default_rng(3)
    g = np.arange(0.01, 0.095, 0.012)
    pos = np.array([[x, y, z] for x in g for y in np.arange(0.14, 0.25, 0.012) for z in g])
    sc.add_spheres(pos + rng.uniform(-1e-3, 1e-3, pos.shape), 0.005, material="g")
    return sc


def _state(sim: Simulation) -> np.ndarray:
    return np.concatenate([sim.by_id(k).ravel() for k in ("pos", "vel", "omega", "quat")])


def _same_for_every_count(make, steps: int, device, **kw) -> list[Simulation]:
    sims = []
    ref = None
    for t in COUNTS:
        sim = Simulation(make(), device=device, threads=t, **kw)
        sim.step(steps)
        s = _state(sim)
        if ref is None:
            ref = s
        assert np.array_equal(s, ref), f"{t} threads differ from 1"
        sims.append(sim)
    return sims


def test_spheres_with_walls_and_reordering_are_the_same_bits_for_any_thread_count(device):
    sims = _same_for_every_count(_spheres, 5000, device, dt=1e-5, sort_every=400)
    assert sims[0].contacts.nbr.builds > 5 and sims[0].last_sort_step is not None
    assert sims[0].frame().contacts.triangle.max() >= 0  # the mesh carries some of them
    if device == "cpu":
        assert [s.threads for s in sims] == list(COUNTS)


def test_contact_tables_are_the_same_bits_for_any_thread_count(device):
    """The frames' contact records too: with threads, a pair crossing from one thread's range into a later one is
    recorded by the first phase, the others by their own range's thread."""
    def packed() -> Scene:  # a lattice of touching spheres (overlaps of 2 % of the diameter) on the floor
        sc = Scene()
        sc.add_material("g", density=2500.0)
        sc.particle_particle = sc.particle_wall = ContactModel(k_n=1e4, restitution=0.5, friction_static=0.4,
                                                               rolling_friction=0.02)
        sc.add_box((0.0, 0.0, 0.0), (0.1, 0.4, 0.1))
        g = 0.0051 + 0.0098 * np.arange(9)
        pos = np.array([[x, y, z] for x in g for y in g for z in g])
        sc.add_spheres(pos + np.random.default_rng(5).uniform(-1e-4, 1e-4, pos.shape), 0.005, material="g")
        return sc

    tables = []
    for t in COUNTS:
        sim = Simulation(packed(), device=device, threads=t, dt=1e-5)
        sim.step(5)
        frames = [sim.frame()]
        sim.step(200)
        frames.append(sim.frame())
        tables.append([(f.contacts.i, f.contacts.j, f.contacts.point, f.contacts.force, f.contacts.area,
                        f.particles.position) for f in frames])
    assert len(tables[0][1][0]) > 100  # a bed's worth of contacts
    for t, tab in zip(COUNTS[1:], tables[1:]):
        for f_ref, f in zip(tables[0], tab):
            assert all(np.array_equal(a, b) for a, b in zip(f_ref, f)), f"{t} threads record other contacts"


def test_polyhedra_are_the_same_bits_for_any_thread_count(device):
    from tracdem.shapes.polyhedron import ConvexPolyhedron

    def make():
        sc = Scene()
        sc.add_material("g", density=2500.0)
        sc.particle_particle = sc.particle_wall = ContactModel(model="volume", k_n=1e9, restitution=0.5,
                                                               friction_static=0.4)
        sc.add_box((0.0, 0.0, 0.0), (0.06, 0.3, 0.06))
        g = np.arange(0.008, 0.055, 0.011)
        pos = np.array([[x, y, z] for x in g for y in (0.01, 0.021, 0.032) for z in g])
        sc.add_polyhedra(ConvexPolyhedron.cube(0.008), pos, material="g")
        return sc

    _same_for_every_count(make, 300, device, dt=5e-6)


def test_inlets_are_the_same_bits_for_any_thread_count(device):
    def make():
        sc = Scene()
        sc.add_material("g", density=2500.0)
        sc.particle_particle = sc.particle_wall = ContactModel(k_n=1e4, restitution=0.5, friction_static=0.4)
        sc.add_box((0.0, 0.0, 0.0), (0.1, 0.4, 0.1))
        sc.add_inlet(Inlet(lo=(0.01, 0.2, 0.01), hi=(0.09, 0.3, 0.09), radius=(0.004, 0.006), rate=20000.0,
                           total=200, material="g", velocity=(0.0, -0.5, 0.0)))
        return sc

    sims = _same_for_every_count(make, 3000, device, dt=1e-5)
    assert sims[0].n_active == 200


def test_resume_on_another_thread_count_is_the_same_run(tmp_path: Path, device):
    straight = Simulation(_spheres(mesh=False), dt=1e-5, device=device, threads=1)
    straight.run(0.02, out_dir=tmp_path / "a", output_interval=0.01)
    first = Simulation(_spheres(mesh=False), dt=1e-5, device=device, threads=2)
    first.run(0.01, out_dir=tmp_path / "b", output_interval=0.01)
    again = Simulation.from_checkpoint(tmp_path / "b", device=device, threads=3)
    again.run(0.02, out_dir=tmp_path / "b", output_interval=0.01, resume=True)
    assert np.array_equal(_state(again), _state(straight))


def test_thread_count_sources(monkeypatch):
    monkeypatch.delenv("TRACDEM_THREADS", raising=False)
    assert thread_count(None, "cpu") == available_cores()
    assert thread_count(None, "cpu", particles=100) == 1  # a small scene: one thread by default
    assert thread_count(None, "cpu", particles=10**6) == available_cores()
    assert thread_count(3, "cpu", particles=100) == 3  # asked for: as asked
    monkeypatch.setenv("TRACDEM_THREADS", "3")
    assert thread_count(None, "cpu") == 3
    assert thread_count(2, "cpu") == 2  # the argument (scenario, --threads) over the environment
    for bad in (0, -1, "two", 1.5):
        with pytest.raises(ValueError):
            thread_count(bad, "cpu")


def test_bad_thread_counts_are_refused_naming_the_field(tmp_path: Path):
    from typer.testing import CliRunner

    from cli_cases import SMALL
    from tracdem.cli import app
    from tracdem.core.errors import ScenarioError
    from tracdem.io.scenario import parse_scenario

    with pytest.raises(ScenarioError, match="simulation.threads"):
        Simulation(_spheres(), dt=1e-5, threads=0)
    with pytest.raises(ScenarioError, match="simulation.threads"):
        parse_scenario(SMALL.replace("[simulation]", "[simulation]\nthreads = 0"))
    assert parse_scenario(SMALL.replace("[simulation]", "[simulation]\nthreads = 2")).run.threads == 2
    path = tmp_path / "case.toml"
    path.write_text(SMALL)
    result = CliRunner().invoke(app, ["run", str(path), "--threads", "none", "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "--threads" in result.output and "Traceback" not in result.output
    result = CliRunner().invoke(app, ["run", str(path), "--threads", "2", "--out", str(tmp_path / "o"),
                                      "--no-vtk"])
    assert result.exit_code == 0, result.output


def test_balanced_ranges_cover_every_index_once():
    w = np.array([1, 1, 10, 1, 1, 1, 10, 1, 0.05, 0.05], float)
    for parts in (1, 2, 3, 5, 20):
        r = balanced_ranges(w, parts)
        assert r[0][0] == 0 and r[-1][1] == len(w) and all(a < b for a, b in r)
        assert all(r[k][1] == r[k + 1][0] for k in range(len(r) - 1))
        assert len(r) <= parts
    two = balanced_ranges(w, 2)
    sums = [w[a:b].sum() for a, b in two]
    assert max(sums) <= 0.5 * w.sum() + w.max()


def test_sweeps_share_the_cores_between_workers_and_threads():
    from tracdem.sweep.dispatch import split_cores

    assert split_cores(4, cores=2) == (2, 1)  # as many workers as cores when there are enough variants
    assert split_cores(1, cores=8) == (1, 8)  # one variant: every core its threads
    assert split_cores(3, cores=8) == (3, 2)  # 3 x 2 <= 8
    assert split_cores(10, workers=2, cores=8) == (2, 4)
    assert split_cores(10, threads=4, cores=8) == (2, 4)
    for n in range(1, 12):
        w, t = split_cores(n, cores=8)
        assert w * t <= 8 and w >= 1 and t >= 1


def test_default_threads_split_a_filling_scene_into_fewer_ranges():
    assert ranges_for(4, 100, polyhedra=True, explicit=False) == 1
    assert ranges_for(4, 450, polyhedra=True, explicit=False) == 3
    assert ranges_for(4, 100, polyhedra=True, explicit=True) == 4  # an explicit count is used as given
    assert ranges_for(4, 7999, polyhedra=False, explicit=False) == 3
    assert ranges_for(4, 10**6, polyhedra=False, explicit=False) == 4


def test_range_balance_moves_the_cut_towards_the_slower_range():
    bal = RangeBalance(100)
    w = np.ones(100)
    assert bal.ranges(w, 2) == [(0, 50), (50, 100)]
    bal.add(0, 3.0)  # the first range took three times as long for the same weight
    bal.add(1, 1.0)
    bal.update()
    (a, b), (c, d) = bal.ranges(w, 2)
    assert b < 50 and (a, d) == (0, 100) and b == c
    # the cut moves by half the ratio (a square root) at a time: cost sqrt(1.5) against sqrt(0.5)
    assert abs(b - 25.0 * (1.0 + np.sqrt(0.5 / 1.5))) <= 1.0  # half the weight, 50 (c0 + c1) / 2, below b
    bal.reset()
    assert bal.ranges(w, 2) == [(0, 50), (50, 100)]
