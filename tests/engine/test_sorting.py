"""Reordering the particles in memory by cell (``Simulation(sort_every=...)``) changes nothing a user sees.

- The contact histories survive a reorder exactly: every pair's tangential displacement and rolling torque, put
  in a canonical orientation (from the smaller particle id to the larger: the stored one runs from the smaller
  slot, so it changes sign where a reorder swaps the two), and every wall history, are the same before and
  after a reorder with its list rebuild (a copy, no arithmetic).
- Frames and contact tables speak of particle ids: a run that reorders every few steps and one that never does
  give the same particles and the same contacts, with positions and forces equal up to the rounding of the
  different summation order (a few steps of a dense, frictional pile with rolling resistance).
- Resume equality with reordering on is in tests/engine/test_run.py.
"""

from __future__ import annotations

import numpy as np

from tracdem import ContactModel, Scene
from tracdem.simulation import Simulation


def _scene(seed: int = 3) -> Scene:
    rng = np.random.default_rng(seed)
    sc = Scene(gravity=(0.0, -9.81, 0.0))
    sc.add_material("glass", density=2500.0)
    pp = ContactModel(model="linear", k_n=5000.0, k_t=2500.0, restitution=0.5, friction_static=0.5,
                      rolling_friction=0.05)
    pw = ContactModel(model="linear", k_n=8000.0, k_t=4000.0, restitution=0.3, friction_static=0.8,
                      rolling_friction=0.05)
    sc.set_contact("particle-particle", pp)
    sc.set_contact("particle-wall", pw)
    sc.add_box((0.0, 0.0, 0.0), (0.06, 0.3, 0.06), open_top=True, up=1)
    g = np.stack(np.meshgrid(np.arange(5), np.arange(10), np.arange(5), indexing="ij"), axis=-1).reshape(-1, 3)
    pos = 0.006 + 0.0118 * g + rng.uniform(-0.0005, 0.0005, g.shape)
    pos = pos[rng.permutation(len(pos))]  # ids in random order in space: a reorder moves nearly every particle
    sc.add_spheres(pos, rng.uniform(0.0048, 0.0058, len(pos)), material="glass")
    return sc


def _canonical_pairs(sim: Simulation) -> dict[tuple[int, int], tuple[np.ndarray, np.ndarray]]:
    start, count = sim.contacts.nbr.start.numpy(), sim.contacts.nbr.count.numpy()
    total = int(start[-1] + count[-1])
    owner = np.repeat(np.arange(sim.capacity), count)[:total]
    j = sim.contacts.nbr.j.numpy()[:total]
    hist, rhist = sim.contacts.nbr.hist.numpy()[:total], sim.contacts.nbr.rhist.numpy()[:total]
    ids = sim.state.slot_id_np
    out = {}
    for k in range(total):
        a, b = int(ids[owner[k]]), int(ids[j[k]])
        sign = 1.0 if a < b else -1.0
        out[(min(a, b), max(a, b))] = (sign * hist[k], sign * rhist[k])
    return out


def test_histories_survive_a_reorder(device):
    sim = Simulation(_scene(), dt=2e-5, device=device, sort_every=0)
    sim.step(6000)  # the lattice has collapsed into a pile: many sticking and rolling contacts
    before = _canonical_pairs(sim)
    patches = sim.model.wallset.prim_patch
    walls_before = sim.contacts.wall_histories(sim.state.slot_id_np, patches)
    slots_before = sim.state.slot_id_np.copy()
    sim.sort_every = 1
    sim.rebuild()
    assert not np.array_equal(sim.state.slot_id_np, slots_before)  # the reorder did move particles
    after = _canonical_pairs(sim)
    nonzero = [k for k, (h, hr) in before.items() if np.any(h != 0.0)]
    rolling = [k for k, (h, hr) in before.items() if np.any(hr != 0.0)]
    assert len(nonzero) > 100 and len(rolling) > 100
    for key in set(nonzero) | set(rolling):  # a pair in contact is in both lists, with the same histories
        assert key in after
        np.testing.assert_array_equal(after[key][0], before[key][0])
        np.testing.assert_array_equal(after[key][1], before[key][1])
    for key, (h, hr) in after.items():  # pairs that are new to the list start from zero
        if key not in before:
            assert not np.any(h) and not np.any(hr)
    walls_after = sim.contacts.wall_histories(sim.state.slot_id_np, patches)
    touching = [k for k, (h, hr) in walls_before.items() if np.any(h != 0.0)]
    assert len(touching) > 10  # the pile's wall contacts
    for key in touching:  # each (particle, wall) history follows its particle to its new slot
        np.testing.assert_array_equal(walls_after[key][0], walls_before[key][0])
        np.testing.assert_array_equal(walls_after[key][1], walls_before[key][1])
    # the model arrays follow their particles
    np.testing.assert_array_equal(sim.model.radius.numpy(), sim.model.host["radius"][sim.state.slot_id_np])
    np.testing.assert_array_equal(sim.by_id("radius"), sim.model.host["radius"])


def test_reordering_run_matches_plain_run(device):
    frames = []
    for every in (0, 5):
        sim = Simulation(_scene(), dt=2e-5, device=device, sort_every=every)
        sim.step(6000)
        builds = sim.contacts.nbr.builds
        frames.append(sim.frame())
        if every:
            assert builds > 10 and sim.last_sort_step > 0  # reordered many times on the way
    a, b = frames
    np.testing.assert_array_equal(a.particles.id, b.particles.id)
    np.testing.assert_array_equal(a.particles.radius, b.particles.radius)
    np.testing.assert_allclose(b.particles.position, a.particles.position, rtol=0, atol=1e-7)
    for fr in (a, b):  # a pair is listed once, from the smaller id to the larger, whatever the slots
        pair = fr.contacts.j >= 0
        assert np.all(fr.contacts.i[pair] < fr.contacts.j[pair])
    ka = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(a.contacts.i, a.contacts.j))}
    kb = {(int(i), int(j)): k for k, (i, j) in enumerate(zip(b.contacts.i, b.contacts.j))}
    common = set(ka) & set(kb)
    assert len(common) >= 0.98 * max(len(ka), len(kb)) and len(common) > 200
    fa = np.array([a.contacts.force[ka[p]] for p in sorted(common)])
    fb = np.array([b.contacts.force[kb[p]] for p in sorted(common)])
    np.testing.assert_allclose(fb, fa, rtol=0, atol=1e-4 * np.abs(fa).max())


def test_reordering_polyhedra_keeps_shapes_with_their_particles(device):
    """Mixed shapes dropped in random order: the shape, mass and inertia of each slot follow its particle, so a
    reordering run ends where the plain one does (to rounding) and every particle keeps its own mass."""
    from scipy.spatial.transform import Rotation

    from tracdem.shapes import ConvexPolyhedron

    shapes = [ConvexPolyhedron.cube(0.01), ConvexPolyhedron.cuboid(0.02, 0.006, 0.012),
              ConvexPolyhedron.octahedron(0.012)]
    frames = []
    for every in (0, 3):
        rng = np.random.default_rng(11)
        sc = Scene(gravity=(0.0, -9.81, 0.0))
        sc.add_material("m", density=1500.0)
        law = ContactModel(model="volume", k_n=5e7, k_t=2.5e7, restitution=0.3, friction_static=0.5)
        sc.set_contact("particle-particle", law)
        sc.set_contact("particle-wall", law)
        sc.add_box((0.0, 0.0, 0.0), (0.06, 0.2, 0.06), open_top=True, up=1)
        g = np.stack(np.meshgrid(np.arange(3), np.arange(4), np.arange(3), indexing="ij"), axis=-1).reshape(-1, 3)
        pos = 0.012 + 0.018 * g + rng.uniform(-0.001, 0.001, g.shape)
        pos = pos[rng.permutation(len(pos))]
        for k, shape in enumerate(shapes):
            sel = pos[k::3]
            sc.add_polyhedra(shape, sel, material="m", velocities=np.tile([0.0, -0.5, 0.0], (len(sel), 1)),
                             orientations=Rotation.random(len(sel), random_state=rng).as_quat())
        sim = Simulation(sc, dt="auto", device=device, sort_every=every)
        sim.step(6000)  # thrown down at 0.5 m/s: they hit the floor and each other
        frames.append(sim.frame())
        if every:
            assert sim.contacts.nbr.builds > 5 and not np.array_equal(sim.state.slot_id_np, np.arange(sim.capacity))
            np.testing.assert_array_equal(sim.model.mass.numpy(), sim.model.host["mass"][sim.state.slot_id_np])
    a, b = frames
    assert len(a.contacts) > 10
    np.testing.assert_array_equal(a.particles.mass, b.particles.mass)
    np.testing.assert_allclose(b.particles.position, a.particles.position, rtol=0, atol=1e-7)
    np.testing.assert_allclose(b.particles.orientation, a.particles.orientation, rtol=0, atol=1e-6)
