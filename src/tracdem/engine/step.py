"""One step, flowing one way, as the list of its launches:

    (between steps, when due) reorder -> rebuild: neighbour list, walls in reach, record capacity
    contact kernels: pair geometry -> contact law -> force and torque sums (spheres: pairs, then walls;
                     polyhedra and mixed scenes: one kernel for pairs and walls, dispatched per pair type)
    integrate_bodies: leapfrog translation and rotation; zeroes the sums; raises the rebuild / blow-up flags

``contact_launches`` and ``integrate_launch`` return ``(key, make)`` entries, ``make()`` giving
``(kernel, inputs, outputs)``: the runner records each launch once per array set (``Simulation._command``) and
replays a plain step as one captured graph. Nothing here allocates inside a step or reads back to the host.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import warp as wp

from tracdem.collide.polyhedra import POLYHEDRON_CONTACTS
from tracdem.collide.spheres import SPHERE_CONTACTS, SPHERE_WALL_CONTACTS, near_walls
from tracdem.core.bundles import BodyArrays, PairList, StateArrays, WallRows, fill
from tracdem.engine.contacts import Contacts
from tracdem.engine.model import Model
from tracdem.engine.state import State
from tracdem.integrate.rigid import integrate_bodies

Launch = tuple[object, Callable[[], tuple]]


def bundles(model: Model, state: State, contacts: Contacts) -> tuple:
    """The kernels' array bundles (``tracdem.core.bundles``) of the current arrays: bodies, state, pair list,
    wall rows."""
    nbr = contacts.nbr
    return (fill(BodyArrays(), model), fill(StateArrays(), state),
            fill(PairList(), nbr, {"start": "start", "count": "count", "j": "j", "hist": "hist", "rhist": "rhist"}),
            fill(WallRows(), contacts, {"hist": "wall_hist", "rhist": "wall_rhist", "mask": "wall_mask",
                                        "near": "wall_near"}))


def _pairs(model: Model, state: State, contacts: Contacts, dt: float, record: bool):
    """The contact kernel of the particle pairs (and, for polyhedra and mixed scenes, of the walls)."""
    m, c = model, contacts
    bodies, st, pairs, wrows = bundles(model, state, contacts)
    tables = m.params.tables
    if m.polyhedra:
        return POLYHEDRON_CONTACTS[(m.small_shapes, m.cohesive, m.mixed)], [
            bodies, m.shape_table, m.n_materials, tables["polyhedron-polyhedron"], tables["polyhedron-wall"],
            tables["sphere-sphere"], tables["sphere-polyhedron"], tables["sphere-wall"], m.walls, st, pairs, wrows,
            dt, int(m.rolling), 1 if record else 0, c.pair_rec, c.wall_rec, c.pair_kind, c.wall_kind], []
    return SPHERE_CONTACTS[(bool(record), m.rolling, m.linear_pairs, m.cohesive)], [
        bodies, m.n_materials, tables["sphere-sphere"], st, pairs, dt, c.pair_rec, m.params.touch], []


def _walls(model: Model, state: State, contacts: Contacts, dt: float, record: bool):
    """The sphere-wall kernel, a launch of its own: inside the pair kernel the wall loop slowed the pair loop
    by 30-40 % (settled beds of 1,000-8,000 spheres; ``tracdem.collide.spheres``)."""
    m = model
    bodies, st, _, wrows = bundles(model, state, contacts)
    return SPHERE_WALL_CONTACTS[(bool(record), m.linear_walls, m.cohesive)], [
        bodies, m.n_materials, m.params.tables["sphere-wall"], m.walls, st, wrows, dt, contacts.wall_rec,
        m.params.touch], []


def contact_launches(model: Model, state: State, contacts: Contacts, dt: float, record: bool) -> list[Launch]:
    """The contact launches of a step, in order: the contact kernel, and for sphere scenes with walls the
    sphere-wall kernel (polyhedra and mixed scenes meet the walls in their contact kernel)."""
    out: list[Launch] = [(("forces", record), lambda: _pairs(model, state, contacts, dt, record))]
    if model.n_walls and not model.polyhedra:
        out.append((("walls", record), lambda: _walls(model, state, contacts, dt, record)))
    return out


def integrate_launch(model: Model, state: State, dt: float, skin: float, max_speed: float) -> Launch:
    """The integrator: leapfrog over every active particle; flags a rebuild when a particle has moved more than
    ``skin / 2`` since the list was built, and a blow-up beyond ``max_speed`` or the sanity box."""
    m = model
    return ("integrate", lambda: (integrate_bodies, [
        fill(BodyArrays(), m), fill(StateArrays(), state), m.gravity, dt, 0.5 * skin, max_speed, m.sanity_lo,
        m.sanity_hi], []))


def reorder(model: Model, state: State, contacts: Contacts) -> wp.array | None:
    """Store the active particles in order of their cell (memory locality for the contact kernel: up to 3x at
    64k spheres inserted in random order), keeping the set of active slots (inlets fill their own reserved
    slots). Every reordered array of the state, the contacts' wall rows and the model's per-particle arrays are
    permuted; returns ``src`` (new slot -> old slot) for the neighbour list's history carry-over, or None when
    the order is already right. Between steps only, before a rebuild."""
    order = contacts.nbr.cell_order(state.pos, state.active)
    slots = np.flatnonzero(state.active.numpy() != 0)
    src = np.arange(state.capacity, dtype=np.int32)
    src[slots] = order
    if np.array_equal(src[slots], slots):
        return None
    src_wp = wp.array(src, dtype=wp.int32, device=state.device)
    state.reorder(src_wp, src)
    contacts.reorder(src_wp)
    model.arrange(state.slot_id_np)
    return src_wp


def rebuild(model: Model, state: State, contacts: Contacts, reach_skin: float, src: wp.array | None) -> None:
    """A new neighbour list (the histories carried over, through ``src`` after a reordering), the walls in reach
    of each particle, and pair records for the list's capacity. Between steps."""
    wp.copy(state.x_ref, state.pos)
    contacts.nbr.build(state.pos, model.radius, state.active, src)
    wp.launch(near_walls, dim=state.capacity, inputs=[state.pos, model.radius, state.active, model.walls,
                                                      reach_skin], outputs=[contacts.wall_near],
              device=state.device)
    contacts.fit_records()
