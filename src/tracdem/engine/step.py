"""One step, flowing one way, as the list of its launches:

    (between steps, when due) reorder -> rebuild: neighbour list, wall rows, record capacity
    move_walls (moving walls only): each wall's pose at the step's time, an exact function of time
    contact kernels: pair geometry -> contact law -> the forces and torques summed in one fixed order (spheres:
                     pairs, then walls; polyhedra and mixed scenes: one kernel for pairs and walls, dispatched
                     per pair type); how, is the force mode (``force_mode``): directly, by threads that own
                     ranges of particles, or through each pair's slot and
    gather_forces:   each particle's force and torque, its slots summed in the fixed order (no atomics)
    integrate_bodies: leapfrog translation and rotation; raises the rebuild / blow-up flags

``contact_launches`` and ``integrate_launch`` return ``(key, make)`` entries, ``make()`` giving
``(kernel, inputs, outputs)``: the runner records each launch once per array set (``Simulation._command``) and
replays a plain step as one captured graph. Nothing here allocates inside a step or reads back to the host.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import warp as wp

from tracdem.collide.gather import gather_crossing, gather_forces
from tracdem.collide.polyhedra import POLYHEDRON_CONTACTS
from tracdem.collide.spheres import CROSS, DIRECT, OWNED, SLOTS, SPHERE_CONTACTS, SPHERE_WALL_CONTACTS
from tracdem.engine.contacts import Contacts
from tracdem.engine.model import PARTICLE_ARRAYS, Model
from tracdem.engine.state import State
from tracdem.integrate.rigid import INTEGRATE
from tracdem.walls.motion import move_walls

Launch = tuple[object, Callable[[], tuple]]

#: how each launch of a step is split over threads (``tracdem.engine.threads``): by list pairs, by wall rows, by
#: particles; None: one launch (tiny, or with atomics). "crossing", "initial": the parts of the pair ranges that
#: hold pairs crossing into a later range, that receive pairs from an earlier one (``threads.owned_ranges``)
SPLIT = {"move_walls": None, "forces": "pairs", "walls": "walls", "gather": "particles", "integrate": "particles",
         "cross": "crossing", "init": "initial"}

#: the force modes of a step (``force_mode``)
MODES = ("direct", "slots", "owned")

#: the launches of an "owned" step's first phase (the rest follow after a barrier)
FIRST_PHASE = ("move_walls", "cross")


def split_of(key, mode: str = "slots") -> str | None:
    """The ranges a split launch runs over; in an "owned" step every split launch after the first phase runs over
    the pair ranges, so that a thread integrates the particles whose sums it completed."""
    name = key[0] if isinstance(key, tuple) else key
    split = SPLIT[name]
    if mode == "owned" and split is not None and name not in ("cross", "init"):
        return "pairs"
    return split


def bind(kernel, values: dict) -> list:
    """The kernel's arguments in its declared order, each taken from ``values`` by its name: launches are made by
    name, not by matching thirty positions by hand. (Kernels keep flat array arguments rather than ``wp.struct``
    bundles: Warp specialises the strides of contiguous top-level array arguments to constants, not those of arrays
    inside a struct, and struct bundles measured 10-17 % slower on settled sphere beds: benchmarks/README.md.)"""
    names = [a.label for a in kernel.adj.args]
    missing = [n for n in names if n not in values]
    if missing:
        raise TypeError(f"{kernel.key}: no value for the arguments {missing}")
    return [values[n] for n in names]


def arrays(model: Model, state: State, contacts: Contacts | None = None) -> dict:
    """Every array a step's kernel may take, by the name the kernels give it: the model's per-particle arrays, the
    state's (``vel_pred``/``omega_pred``: the predictions the contact laws read), and with ``contacts`` the pair
    list, the wall rows and the records."""
    out = {name: getattr(model, name) for name in PARTICLE_ARRAYS}
    out.update({f.name: getattr(state, f.name) for f in state.FIELDS})
    out.update(offset=0, hi=state.capacity, flags=state.flags, clock=state.clock, n_materials=model.n_materials, walls=model.walls,
               motion=model.motion, table=model.shape_table, touch=model.params.touch, rolling=int(model.rolling))
    if contacts is not None:
        nbr, c = contacts.nbr, contacts
        rows = c.walls
        out.update(pair_start=nbr.start, pair_count=nbr.count, pair_j=nbr.j, pair_hist=nbr.hist,
                   pair_rhist=nbr.rhist, wall_start=rows.start, wall_count=rows.count, wall_prim=rows.prim,
                   wall_patch=rows.patch, wall_plane=rows.plane,
                   wall_hist=rows.hist, wall_rhist=rows.rhist, pair_rec=c.pair_rec, wall_rec=c.wall_rec,
                   pair_kind_out=c.pair_kind, wall_kind_out=c.wall_kind, wall_prim_out=c.wall_prim,
                   pair_f=c.pair_f, pair_t=c.pair_t, pair_on=c.pair_on, pair_ti=c.pair_ti, own_f=c.own_f, own_t=c.own_t, wall_f=c.wall_f,
                   wall_t=c.wall_t, in_start=nbr.in_start, in_count=nbr.in_count, in_pos=nbr.in_pos, in_slot=nbr.in_slot,
                   walls_apart=int(bool(model.n_walls) and not model.polyhedra))
    return out


def _pairs(model: Model, state: State, contacts: Contacts, dt: float, record: bool, mode: int):
    """The contact kernel of the particle pairs (and, for polyhedra and mixed scenes, of the walls); ``mode``: the
    sphere kernel's (``tracdem.collide.spheres``: DIRECT, SLOTS, CROSS, OWNED)."""
    m = model
    tables = m.params.tables
    values = arrays(model, state, contacts)
    values.update(dt=dt, record=1 if record else 0)
    if m.polyhedra:
        kernel = POLYHEDRON_CONTACTS[(m.small_shapes, m.cohesive, m.mixed)]
        values.update(pp=tables["polyhedron-polyhedron"], pw=tables["polyhedron-wall"], pp_ss=tables["sphere-sphere"],
                      pp_sp=tables["sphere-polyhedron"], pw_s=tables["sphere-wall"])
    else:
        kernel = SPHERE_CONTACTS[(bool(record), m.rolling, m.linear_pairs, m.cohesive, mode)]
        values.update(pp=tables["sphere-sphere"])
    return kernel, bind(kernel, values), []


def _walls(model: Model, state: State, contacts: Contacts, dt: float, record: bool, slots: bool):
    """The sphere-wall kernel, a launch of its own: inside the pair kernel the wall loop slowed the pair loop
    by 30-40 % (settled beds of 1,000-8,000 spheres; ``tracdem.collide.spheres``)."""
    m = model
    kernel = SPHERE_WALL_CONTACTS[(bool(record), m.linear_walls, m.cohesive, bool(slots))]
    values = arrays(model, state, contacts)
    values.update(dt=dt, pw=m.params.tables["sphere-wall"])
    return kernel, bind(kernel, values), []


def _move_walls(model: Model, state: State, dt: float):
    return move_walls, bind(move_walls, dict(arrays(model, state), dt=dt)), [], model.n_walls


def force_mode(model: Model, threads: int, device) -> str:
    """How the contact kernels sum the forces, each way in the same fixed order (so with the same bits):

    - "direct": one CPU thread, sphere scenes: the kernels add to the sums in a serial loop, no gather;
    - "owned": several CPU threads, sphere scenes: each thread owns a range of particles; a first phase
      computes the pairs that cross into a later range (to their slots), then each thread adds its range's pairs
      to the sums directly, after the crossing pairs' parts, and integrates its range (no gather, no slots for
      the pairs inside a range: the slots' memory traffic cost a third of a sphere step);
    - "slots": a GPU, or polyhedra: every pair's force to its slot, summed by the gather (a polyhedron pair's
      clipping dwarfs its slot)."""
    if model.polyhedra or not wp.get_device(device).is_cpu:
        return "slots"
    return "owned" if threads > 1 else "direct"


def contact_launches(model: Model, state: State, contacts: Contacts, dt: float, record: bool,
                     mode: str = "slots") -> list[Launch]:
    """The launches of a step before the integrator, in order: the walls' poses (when a wall moves), the contact
    kernel, and for sphere scenes with walls the sphere-wall kernel (polyhedra and mixed scenes meet the walls
    in their contact kernel); "slots" (``force_mode``) ends with the gather, "owned" starts with the crossing
    pairs (``FIRST_PHASE``, then a barrier) and the sums' first terms (``gather_crossing``). ``make()`` may
    return a fourth value, the launch's dimension (default: one thread per particle slot)."""
    if mode not in MODES:
        raise ValueError(f"force mode {mode!r} is not one of {MODES}")
    out: list[Launch] = []
    if model.moving_walls:
        out.append((("move_walls",), lambda: _move_walls(model, state, dt)))
    pair_mode = {"direct": DIRECT, "slots": SLOTS, "owned": OWNED}[mode]
    if mode == "owned":
        out.append((("cross", record), lambda: _pairs(model, state, contacts, dt, record, CROSS)))
        out.append((("init",), lambda: _init(model, state, contacts)))
    out.append((("forces", record), lambda: _pairs(model, state, contacts, dt, record, pair_mode)))
    if model.n_walls and not model.polyhedra:
        out.append((("walls", record), lambda: _walls(model, state, contacts, dt, record, mode == "slots")))
    if mode == "slots":
        out.append((("gather",), lambda: _gather(model, state, contacts)))
    return out


def _init(model: Model, state: State, contacts: Contacts):
    return gather_crossing, bind(gather_crossing, arrays(model, state, contacts)), []


def _gather(model: Model, state: State, contacts: Contacts):
    return gather_forces, bind(gather_forces, arrays(model, state, contacts)), []


def integrate_launch(model: Model, state: State, contacts: Contacts, dt: float, skin: float, max_speed: float,
                     gather: bool = False) -> Launch:
    """The integrator: leapfrog over every active particle; flags a rebuild when a particle has moved more than
    ``skin / 2`` since the list was built, and a blow-up beyond ``max_speed`` or the sanity box. ``gather``: it
    also sums the contacts' force slots itself (``tracdem.collide.gather``; the threads' plain steps), in place
    of the gather launch."""
    kernel = INTEGRATE[bool(gather)]

    def make():
        values = arrays(model, state, contacts)
        values.update(gravity=model.gravity, dt=dt, half_skin=0.5 * skin, max_speed=max_speed,
                      box_lo=model.sanity_lo, box_hi=model.sanity_hi)
        return kernel, bind(kernel, values), []

    return (("integrate", bool(gather)), make)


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


def rebuild(model: Model, state: State, contacts: Contacts, reach_skin: float, src: wp.array | None,
            dt: float, launcher=None, wall_launcher=None) -> None:
    """A new neighbour list and new wall rows (the histories carried over, through ``src`` after a reordering),
    and records for the lists' capacities. Between steps. ``launcher(kernel, args)``: runs the list's pair
    kernel over the threads' ranges (``tracdem.engine.threads``), ``wall_launcher`` the wall rows' kernel, else
    one launch each (the incoming lists' sort, a few entries a particle, gained nothing split: measured)."""
    wp.copy(state.x_ref, state.pos)
    contacts.nbr.build(state.pos, model.radius, state.active, src, pair_launch=launcher)
    if model.n_walls:
        if model.moving_walls:  # the poses at the current step's time
            wp.launch(move_walls, dim=model.n_walls, inputs=[model.motion, state.clock, dt], device=state.device)
        contacts.walls.build(state.pos, model.radius, state.active, model.walls, model.motion, src,
                             launch=wall_launcher)
    contacts.fit_records()
