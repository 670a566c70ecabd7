"""The sphere contact kernels' compiled variants, and the captured step graph, compute the same step.

The ``linear`` variants (one material, linear law, no rolling resistance: ``linear_contact_law`` on the one
parameter set; for the walls, ``linear_contact_law`` without the rolling part) and the general variants (parameter
lookup per pair, ``sphere_contact_law``) evaluate the same pure functions in the same order, so a run of each
must agree bit for bit: positions, velocities, spins and the tangential histories after a few hundred steps of a
polydisperse, frictional, damped pile in a box, with the contact tables of a record step equal too.
"""

from __future__ import annotations

import numpy as np

from tracdem import ContactModel, Scene
from tracdem.simulation import Simulation


def _scene() -> Scene:
    rng = np.random.default_rng(5)
    sc = Scene(gravity=(0.0, -9.81, 0.0))
    sc.add_material("glass", density=2500.0)
    model = ContactModel(model="linear", k_n=5000.0, k_t=2500.0, restitution=0.5, friction_static=0.5)
    sc.set_contact("particle-particle", model)
    sc.set_contact("particle-wall", ContactModel(model="linear", k_n=8000.0, k_t=4000.0, restitution=0.3,
                                                 friction_static=0.8))
    sc.add_box((0.0, 0.0, 0.0), (0.06, 0.2, 0.06), open_top=True, up=1)
    g = np.stack(np.meshgrid(np.arange(5), np.arange(8), np.arange(5), indexing="ij"), axis=-1).reshape(-1, 3)
    pos = 0.006 + 0.012 * g + rng.uniform(-0.001, 0.001, g.shape)
    sc.add_spheres(pos, rng.uniform(0.004, 0.0058, len(pos)), material="glass",
                   velocities=rng.normal(0.0, 0.05, g.shape))
    return sc


def test_linear_variant_equals_general(device):
    runs = []
    for linear in (True, False):
        sim = Simulation(_scene(), dt=2e-5, device=device)
        assert sim.model.linear_pairs and sim.model.linear_walls  # the scene qualifies for the fast variants
        sim.model.linear_pairs = linear
        sim.model.linear_walls = linear
        sim.step(5000)  # 0.1 s: the lattice collapses into a pile
        fr = sim.frame()
        runs.append((fr, {k: getattr(sim.state, k).numpy().copy() for k in ("pos", "vel", "omega")},
                     sim.contacts.nbr.hist.numpy().copy()))
    (fa, sa, ha), (fb, sb, hb) = runs
    assert len(fa.contacts) > 150  # a pile with many contacts, not a gas
    for k in sa:
        np.testing.assert_array_equal(sa[k], sb[k])
    np.testing.assert_array_equal(ha, hb)
    for name in ("i", "j", "force", "point", "area", "depth"):
        np.testing.assert_array_equal(getattr(fa.contacts, name), getattr(fb.contacts, name))


def test_step_graph_equals_launches(device):
    """Plain steps replay one captured graph of the two launches; with it off the same run must agree bit for bit
    (rebuilds and inlet insertions, which fall back to launches, included)."""
    from tracdem.scene.model import Inlet

    runs = []
    for graph in (True, False):
        sc = _scene()
        sc.add_inlet(Inlet(lo=(0.005, 0.15, 0.005), hi=(0.055, 0.19, 0.055), rate=2000.0, total=40, radius=0.005,
                           material="glass", velocity=(0.0, -0.5, 0.0), seed=2))
        sim = Simulation(sc, dt=2e-5, device=device)
        sim.use_step_graph = graph
        sim.step(3000)
        assert sum(sim.inserted) == 40 and sim.contacts.nbr.builds > 5
        runs.append({k: sim.by_id(k) for k in ("pos", "vel", "omega", "quat")})
    for k in runs[0]:
        np.testing.assert_array_equal(runs[0][k], runs[1][k], err_msg=k)


def test_recorded_commands_are_reused_only_on_the_same_arrays(device):
    """A rebuild swaps the list between two array sets: the commands recorded on a set (and the step graph of
    them) are taken again when it comes back, so a flowing bed does not record and capture anew at every rebuild.
    A command is never reused once an array it holds was replaced: the run then goes on in the new array."""
    sim = Simulation(_scene(), dt=2e-5, device=device)
    seen = set()
    graphs = set()
    builds = sim.contacts.nbr.builds
    for _ in range(3000):
        sim.step()
        if sim.contacts.nbr.builds != builds:
            builds = sim.contacts.nbr.builds
            sim.step()  # a plain step after the rebuild: records (or reuses) the commands and the graph
            seen.add(id(sim.commands[("forces", False)]))
            graphs.add(id(sim.commands["step_graph"]))
    assert sim.contacts.nbr.builds > 10  # the lattice collapses: many rebuilds
    assert len(seen) <= 2 and len(graphs) <= 2  # one per array set of the list (one per rebuild without reuse)

    # a replaced array (same values, new memory): the next steps must run on it, with commands recorded anew
    ref = Simulation(_scene(), dt=2e-5, device=device)
    ref.step(sim.step_count)
    old_cmd = sim.commands[("forces", False)]
    import warp as wp

    sim.state.vel_pred = wp.clone(sim.state.vel_pred)
    sim.forget_commands()
    sim.step(200)
    ref.step(200)
    assert sim.commands[("forces", False)] is not old_cmd
    for k in ("pos", "vel", "omega", "vel_pred"):  # vel_pred: a stale command would have gone on in the old one
        np.testing.assert_array_equal(getattr(sim.state, k).numpy(), getattr(ref.state, k).numpy(), err_msg=k)
