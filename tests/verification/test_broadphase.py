"""Broad phase (collide/neighbors.py): the Verlet-list contact set against an all-pairs numpy reference.

Reference: spheres i < j touch when ``|x_j - x_i| < R_i + R_j`` (collide/geometry.py, ``d > 0``); a sphere touches
an infinite plane (point p, normal n) when ``(x - p) . n < R``. The contact table of ``Simulation.frame()`` must
list exactly these pairs, whatever the radii (ratio up to 3), the density (overlapping configurations, more pairs
than the list's first allocation), and after motion that forces many rebuilds (particles travel many skins, some
leave the cell grid's box, whose border cells then take them, and a converging cloud makes the list grow).

Tangential history: the list carries each pair's elastic tangential displacement over a rebuild (copied from the
old row), so a forced rebuild (``sim.request_rebuild()``) must not change any force: compared with an
identical run without forced rebuilds to rounding (rel 1e-12; the summation order can change with the row order).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracdem import ContactModel, Scene
from tracdem.simulation import Simulation

RHO = 2500.0
R0 = 0.002  # m, smallest radius; the largest is 3 R0


def _reference_pairs(pos: np.ndarray, rad: np.ndarray) -> set[tuple[int, int]]:
    diff = pos[None, :, :] - pos[:, None, :]
    dist2 = np.sum(diff * diff, axis=2)
    reach = rad[:, None] + rad[None, :]
    i, j = np.nonzero(np.triu(dist2 < reach * reach, k=1))
    return set(zip(i.tolist(), j.tolist()))


def _reference_walls(pos, rad, planes) -> set[tuple[int, int]]:
    out = set()
    for w, (p, n) in enumerate(planes):
        for i in np.flatnonzero((pos - p) @ n < rad):
            out.add((int(i), -1 - w))
    return out


def _engine_sets(fr) -> tuple[set, set]:
    ct = fr.contacts
    pair = ct.j >= 0
    pairs = {(min(a, b), max(a, b)) for a, b in zip(ct.i[pair].tolist(), ct.j[pair].tolist())}
    walls = set(zip(ct.i[~pair].tolist(), ct.j[~pair].tolist()))
    assert len(pairs) == int(np.sum(pair)) and len(walls) == int(np.sum(~pair))  # no duplicates
    return pairs, walls


def _scene(pos, rad, vel=None, walls=None) -> Scene:
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("glass", density=RHO)
    model = ContactModel(k_n=100.0, restitution=1.0)
    sc.set_contact("particle-particle", model)
    if walls is not None:
        sc.set_contact("particle-wall", model)
        sc.add_box(*walls, open_top=False)
    sc.add_spheres(pos, rad, material="glass", velocities=vel)
    return sc


def _cloud(rng, n: int, volume_fraction: float):
    rad = rng.uniform(R0, 3.0 * R0, n)
    side = (np.sum(4.0 / 3.0 * math.pi * rad**3) / volume_fraction) ** (1.0 / 3.0)
    return rng.uniform(0.0, side, (n, 3)), rad, side


@pytest.mark.parametrize("volume_fraction", [0.05, 0.3, 0.9, 3.0],
                         ids=["sparse", "medium", "dense-overlapping", "list-overflow"])
def test_contact_set_equals_all_pairs(device, volume_fraction):
    """volume_fraction is the summed sphere volume over the box volume (above 1: the spheres must overlap)."""
    rng = np.random.default_rng(int(volume_fraction * 1000))
    pos, rad, _ = _cloud(rng, 500, volume_fraction)
    sim = Simulation(_scene(pos, rad), dt=1e-5, force_dt=True, device=device)
    initial_capacity = sim.contacts.nbr.pair_capacity
    pairs, _ = _engine_sets(sim.frame())
    ref = _reference_pairs(pos, rad)
    print(f"phi={volume_fraction}: {len(ref)} touching pairs ({2 * len(ref) / 500:.1f} per particle),"
          f" list capacity {initial_capacity} -> {sim.contacts.nbr.pair_capacity}")
    assert len(ref) > 0
    assert pairs == ref
    if volume_fraction > 2.0:
        assert sim.contacts.nbr.pair_capacity > initial_capacity  # the list outgrew its first allocation


@pytest.mark.parametrize("case", ["free-expansion", "closed-box", "implosion"])
def test_contact_set_after_motion_and_rebuilds(device, case):
    walls = case != "free-expansion"
    rng = np.random.default_rng(len(case))
    n = 500
    pos, rad, side = _cloud(rng, n, 0.35)
    vel = rng.normal(0.0, 0.5, (n, 3))  # m/s; plus the push-apart of the initial overlaps
    if case == "implosion":  # converging on the centre: the list grows (reallocation) in the middle of the run
        vel += -80.0 * (pos - pos.mean(axis=0))
    box = (np.full(3, -0.2 * side), np.full(3, 1.2 * side)) if walls else None
    sim = Simulation(_scene(pos, rad, vel, box), dt=2e-5, device=device)
    planes = [(np.asarray(w.point, float), np.asarray(w.normal, float)) for w in sim.scene.walls]
    lo0, hi0 = sim.model.domain_lo.copy(), sim.model.domain_hi.copy()
    start = sim.state.pos.numpy().copy()
    sim.step()
    initial_capacity = sim.contacts.nbr.pair_capacity
    checked = 0
    for _ in range(20):
        sim.step(150)
        fr = sim.frame()
        x = fr.particles.position
        pairs, wall_set = _engine_sets(fr)
        assert pairs == _reference_pairs(x, fr.particles.radius)
        assert wall_set == _reference_walls(x, fr.particles.radius, planes)
        checked += len(pairs) + len(wall_set)
    travel = np.linalg.norm(sim.state.pos.numpy() - start, axis=1)
    outside = np.any((sim.state.pos.numpy() < lo0) | (sim.state.pos.numpy() > hi0), axis=1)
    print(f"{case}: {sim.contacts.nbr.builds} builds, median travel {np.median(travel) / sim.skin:.0f} skins,"
          f" {np.sum(outside)} particles outside the grid box, {checked} contacts checked, list capacity"
          f" {initial_capacity} -> {sim.contacts.nbr.pair_capacity}")
    assert checked > 100
    assert sim.contacts.nbr.builds >= 20
    assert np.median(travel) > 10.0 * sim.skin
    if case == "free-expansion":
        assert np.sum(outside) > 50  # the clamped border cells are exercised
    if case == "implosion":
        assert sim.contacts.nbr.pair_capacity > initial_capacity


K_SHEAR = 100.0  # N/m


def _sheared_cluster(device, rebuild_every: int | None, steps: int = 60):
    """Four overlapping spheres; the top pair slides sideways, so every contact loads its tangential spring
    (mu large: no sliding; e = 1: no damping, F_t = -k_t xi). Soft springs keep the cluster together for the whole
    run (it flies apart on the time scale sqrt(m / k_n) = 3.6 ms = 360 steps)."""
    r = 0.005
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("glass", density=RHO)
    sc.set_contact("particle-particle", ContactModel(k_n=K_SHEAR, restitution=1.0, friction_static=5.0))
    pos = [[0.0, 0.0, 0.0], [2 * r - 1e-5, 0.0, 0.0], [0.0, 2 * r - 1e-5, 0.0], [2 * r - 1e-5, 2 * r - 1e-5, 0.0]]
    vel = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.02], [0.0, 0.0, -0.02]]
    sc.add_spheres(pos, r, material="glass", velocities=vel)
    sim = Simulation(sc, dt=1e-5, device=device)
    history = []
    for k in range(steps):
        if rebuild_every and k % rebuild_every == rebuild_every - 1:
            sim.request_rebuild()
        ct = sim.frame().contacts
        order = np.lexsort((ct.j, ct.i))
        history.append((ct.i[order], ct.j[order], ct.force_tangential[order]))
        sim.step()
    return sim, history


def test_tangential_history_survives_rebuild(device):
    sim_a, ref = _sheared_cluster(device, None)
    sim_b, got = _sheared_cluster(device, 5)
    assert sim_b.contacts.nbr.builds > sim_a.contacts.nbr.builds + 10
    assert all(len(h[0]) == 4 for h in ref)  # the four sides of the square touch throughout (three sheared)
    for (ia, ja, fa), (ib, jb, fb) in zip(ref, got):
        assert np.array_equal(ia, ib) and np.array_equal(ja, jb)
        np.testing.assert_allclose(fb, fa, rtol=1e-12, atol=1e-12 * max(1e-300, float(np.max(np.abs(fa)))))
    # the springs really are loaded: at the end the sheared contacts carry about k_t * (relative slip) >> k_t v dt
    ft_end = np.max(np.linalg.norm(ref[-1][2], axis=1))
    assert ft_end > 20.0 * K_SHEAR * 0.02 * sim_a.dt
