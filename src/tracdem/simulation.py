"""The runner: it turns a ``Scene`` into the engine's three kinds of data once and advances them.

The data (``tracdem.engine``): a ``Model`` (static: radius, mass, inertia, material, shape, the parameter tables
per pair type, the walls), a ``State`` (positions, velocities, orientations, angular velocities, active flags,
force sums: in and out of each step) and ``Contacts`` (the neighbour list with its histories, the wall
histories, the per-contact output records). A step, read top to bottom, with nothing going back
(``tracdem.engine.step``):

    (between steps) inlets insert particles; the neighbour list is rebuilt when the integrator flagged it
    contact kernels(model, state, contacts, dt)   # pair geometry -> law -> history update -> force/torque sums
    integrate_bodies(model, state, dt)            # leapfrog; zeroes the sums; raises rebuild / blow-up flags

``Simulation`` holds them and does what is not physics: inlets, recorded commands and the step graph, output
frames, checkpoints, progress. Output receives numpy snapshots (``frame()``) and never calls back into the
physics.

Time: ``time = step * dt`` exactly (no accumulated rounding). Velocities are half-step velocities (leapfrog).
Output frame ``k`` at step ``s`` holds the positions ``x_s``, the velocities ``v_{s-1/2}`` and the contact forces
evaluated at ``x_s``. Checkpoints hold the state at the start of a step and everything the step reads (the
state's checkpointed arrays, the contacts' list and histories, the inlet random generators), so that a resumed
run repeats an uninterrupted one bit for bit on the CPU.
"""

from __future__ import annotations

import json
import math
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import warp as wp

from tracdem.core.errors import ScenarioError, SimulationBlowUp, TimeStepError
from tracdem.core.frame import Frame, ParticleFrame
from tracdem.core.types import Quat, Real, Vec3
from tracdem.engine import Contacts, Model, State
from tracdem.engine import step as engine_step
from tracdem.engine.threads import (WALL_BUILD_SPLIT, RangeBalance, ThreadPool, balanced_ranges, given_count,
                                    owned_ranges, ranges_for, record_ranges, thread_count)
from tracdem.integrate.timestep import time_step_limits
from tracdem.scene.model import Scene
from tracdem.walls.motion import MotionSchedule, move_walls

wp.set_module_options({"enable_backward": False})  # forward kernels only: faster compiles

CHECKPOINT_NAME = "checkpoint.h5"
STATIC_UNITS = {"radius": "m", "mass": "kg", "material": "-", "wall_point": "m", "wall_normal": "-",
                "material_density": "kg/m^3", "particle_shape": "-", "shape_vertices": "m",
                "shape_vertex_start": "-", "shape_volume": "m^3"}


_KEEP_COMMANDS = 2  # recorded commands (and step graphs) kept per key: the list's two alternating array sets


def wall_loads(scene: Scene, contacts) -> tuple[np.ndarray, np.ndarray]:
    """Per wall: the total force (N) of the contacts on it and their torque (N m) about its torque point."""
    from tracdem.scene.model import torque_point

    n = len(scene.walls)
    force, torque = np.zeros((n, 3)), np.zeros((n, 3))
    on = contacts.j < 0
    if n and np.any(on):
        w = (-1 - contacts.j[on]).astype(np.int64)
        f = contacts.force[on]
        pts = np.array([torque_point(x) for x in scene.walls]).reshape(-1, 3)
        np.add.at(force, w, f)
        np.add.at(torque, w, np.cross(contacts.point[on] - pts[w], f))
    return force, torque


def wall_load_names(n_walls: int) -> list[str]:
    """The per-frame scalars of the walls' loads in results.h5 (``/frames/extra``): ``wall{k}_force_{x,y,z}``
    (N) and ``wall{k}_torque_{x,y,z}`` (N m, about the wall's torque point)."""
    return [f"wall{k}_{q}_{a}" for k in range(n_walls) for q in ("force", "torque") for a in "xyz"]


def wall_load_scalars(scene: Scene, contacts) -> dict[str, float]:
    force, torque = wall_loads(scene, contacts)
    out = {}
    for k in range(len(scene.walls)):
        for q, v in (("force", force[k]), ("torque", torque[k])):
            for a, x in zip("xyz", v):
                out[f"wall{k}_{q}_{a}"] = float(x)
    return out


def _signature(v: Any) -> Any:
    """What a recorded launch depends on: arrays by identity (with their pointer and shape), structs by their
    fields, lists by their items, other values by value. Equal signatures mean the same launch."""
    t = type(v)
    if t is int or t is float or t is bool:
        return v
    if isinstance(v, wp.array):
        return (id(v), v.ptr, v.shape)
    if t is list or t is tuple:
        return tuple([_signature(x) for x in v])
    cls = getattr(v, "_cls", None)
    if cls is not None and hasattr(cls, "vars"):  # a wp.struct instance
        return (id(cls), tuple([_signature(getattr(v, name)) for name in cls.vars]))
    try:
        hash(v)
    except TypeError:
        return (t.__name__, repr(v))
    return (t.__name__, v)


def _take_recent(entries: list, match: Callable[[Any], bool], make: Callable[[], Any]) -> Any:
    """The entry of ``entries`` (newest first) that ``match`` accepts, else a new one from ``make()``; it becomes
    the newest, and only the ``_KEEP_COMMANDS`` newest are kept."""
    hit = next((e for e in entries if match(e)), None)
    if hit is None:
        hit = make()
    else:
        entries.remove(hit)
    entries.insert(0, hit)
    del entries[_KEEP_COMMANDS:]
    return hit


def _on_schedule(step: int, every: float) -> bool:
    """``step`` is the step nearest a multiple k * ``every`` (a float number of steps, >= 1)."""
    return int(round(round(step / every) * every)) == step


@dataclass
class Progress:
    """What a progress callback receives."""

    time: float  # s, simulated
    end_time: float  # s
    step: int
    steps_per_second: float
    n_particles: int
    n_contacts: int


@wp.kernel
def _insert_particles(
    ids: wp.array(dtype=wp.int32),
    new_pos: wp.array(dtype=Vec3),
    new_vel: wp.array(dtype=Vec3),
    new_quat: wp.array(dtype=Quat),
    active: wp.array(dtype=wp.int32),
    pos: wp.array(dtype=Vec3),
    vel: wp.array(dtype=Vec3),
    omega: wp.array(dtype=Vec3),
    vel_pred: wp.array(dtype=Vec3),
    omega_pred: wp.array(dtype=Vec3),
    quat: wp.array(dtype=Quat),
):
    k = wp.tid()
    i = ids[k]
    pos[i] = new_pos[k]
    vel[i] = new_vel[k]
    vel_pred[i] = new_vel[k]
    omega[i] = Vec3(Real(0.0), Real(0.0), Real(0.0))
    omega_pred[i] = Vec3(Real(0.0), Real(0.0), Real(0.0))
    quat[i] = new_quat[k]
    active[i] = 1


#: a threaded plain step's jobs are captured as CPU graphs once this many steps have run on one plan
CAPTURE_AFTER = 16


class _Replay:
    """A captured graph with a recorded command's ``launch()``."""

    def __init__(self, graph):
        self.graph = graph

    def launch(self) -> None:
        wp.capture_launch(self.graph)


class Simulation:
    """A running DEM simulation of a ``Scene``.

    dt: s, or "auto" (see ``tracdem.integrate.timestep``); an explicit dt above the stability limit raises
    ``TimeStepError`` unless ``force_dt``. device: "cpu" (default) or "cuda"/"cuda:0". skin: neighbour-list skin
    (m), default 0.2 r_max. max_speed: m/s above which the run stops as a blow-up. seed: offsets the inlets' seeds.
    output_interval: s; with dt = "auto" the step is shortened to divide it, so that frames fall on its multiples.
    sort_every: steps between reorderings of the particles in memory by cell of the neighbour grid (at the next
    list rebuild; 0 = never; default: every 1000 steps from 16,384 particles up, never below, where the arrays
    fit the caches). Particle ids never change: the device arrays (``state.pos``, ``model.radius``...) are in
    slot order, ``state.slot_id`` maps a slot to its particle id, and frames, contacts and checkpoints speak of
    particle ids (``by_id`` gives an array in id order).

    The engine's data: ``model`` (``tracdem.engine.Model``), ``state`` (``State``), ``contacts`` (``Contacts``).
    """

    def __init__(self, scene: Scene, *, dt: float | str = "auto", device: str | None = None,
                 force_dt: bool = False, skin: float | None = None, seed: int = 0, max_speed: float = 1000.0,
                 output_interval: float | None = None, sort_every: int | None = None, threads: int | None = None):
        scene.validate()
        self.scene = scene
        self.device = wp.get_device(device or "cpu")
        auto, limit, why = time_step_limits(scene)
        self.dt_limit = limit
        if isinstance(dt, str):
            if dt != "auto":
                raise ScenarioError("simulation.dt", f"must be a number of seconds or 'auto', got {dt!r}")
            dt = auto
            if output_interval:
                if not float(output_interval) >= auto:
                    raise ScenarioError("simulation.output_interval",
                                        f"{float(output_interval):.4g} s is shorter than the time step dt = 'auto' = "
                                        f"{auto:.4g} s (a frame every step would be the most); give an "
                                        f"output_interval of at least {auto:.4g} s, or an explicit dt")
                # shorten the step so that output frames fall on whole steps at exact multiples of the interval
                dt = float(output_interval) / math.ceil(float(output_interval) / auto - 1e-9)
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0.0):
            raise TimeStepError("simulation.dt", f"must be > 0, got {dt!r}")
        if dt > limit and not force_dt:
            raise TimeStepError("simulation.dt", f"{dt:.4g} s is above the stability limit {limit:.4g} s from the "
                                f"{why}; use dt = 'auto' ({auto:.4g} s) or force it (--force-dt)")
        self.dt = dt
        self.seed = int(seed)
        self.max_speed = float(max_speed)
        self.model = Model(scene, self.device, seed=self.seed)
        try:
            #: CPU threads the step's kernels are split over (``tracdem.engine.threads``): results do not depend on it
            self.threads = thread_count(threads, self.device, self.model.capacity, self.model.polyhedra)
            self._threads_given = given_count(threads) is not None
        except ValueError as e:
            raise ScenarioError("simulation.threads", str(e)) from None
        self._pool = ThreadPool(self.threads) if self.threads > 1 else None
        self._ranges: dict[str, list] = {}
        self._balance = RangeBalance(self.model.capacity)  # the pair ranges' weights, corrected by the threads' times
        #: how the contact kernels sum the forces (``engine.step.force_mode``: direct, owned ranges, or slots)
        self._mode = engine_step.force_mode(self.model, self.threads, self.device)
        self.capacity = self.model.capacity
        self.skin = float(skin) if skin is not None else 0.2 * self.model.r_max
        if self.skin <= 0.0:
            raise ScenarioError("simulation.skin", f"must be > 0, got {skin!r}")
        self.state = State(self.capacity, self.device, positions=scene.positions, velocities=scene.velocities,
                           angular_velocities=scene.angular_velocities, orientations=scene.orientations)
        # the list reaches the skin plus the longest touch distance of a cohesive law beyond contact
        self.reach_skin = self.skin + self.model.params.touch
        self.contacts = Contacts(self.capacity, self.model.n_walls, self.model.domain_lo, self.model.domain_hi,
                                 self.model.r_max, self.reach_skin, self.device)
        self.sort_every = int(sort_every) if sort_every is not None else (1000 if self.capacity >= 16384 else 0)
        if self.sort_every < 0:
            raise ScenarioError("simulation.sort_every", f"must be >= 0, got {sort_every!r}")
        self._last_sort_step: int | None = None  # the first list build sorts when sorting is on
        self.inserted = [0 for _ in scene.inlets]
        self._inlet_rng = [np.random.default_rng([self.seed, int(i.seed), k, 1]) for k, i in enumerate(scene.inlets)]
        self._insert_every = max(1, int(round(1.0e-3 / self.dt)))
        self.step_count = 0
        self.use_step_graph = True  # plain steps replay one captured graph (``_step_graph``); False: launches
        self._needs_rebuild = True
        self._forces_done = False
        self._recorded = False
        #: the recorded commands of the current array set by key (and ``"step_graph"``), made on first use and
        #: forgotten when arrays may have been replaced (a rebuild, an insertion, a checkpoint load): inspection
        self.commands: dict = {}
        self._cmd_cache: dict = {}  # key -> [(signature, command, arguments)], newest first (``_command``)
        self._graphs: list = []  # [([the step's commands], graph)], newest first (``_step_graph``)
        self._flags_view = self.state.flags.numpy() if self.device.is_cpu else None  # zero-copy view on the CPU
        self._last_frame_time: float | None = None
        self.n_contacts = 0
        self._wall_schedule = MotionSchedule(self.model.wallset.speeds, self.model.wallset.tables)
        self._wall_rebuild_step: int | None = None

    # ---- properties ----------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.step_count * self.dt

    @property
    def n_active(self) -> int:
        return int(self.scene.n_initial + sum(self.inserted))

    @property
    def rebuild_due(self) -> bool:
        """The neighbour list is rebuilt before the next step's forces (a particle moved more than skin / 2, an
        inlet inserted, or the run just started or resumed)."""
        return self._needs_rebuild

    @property
    def last_sort_step(self) -> int | None:
        """The step of the last reordering of the particles in memory (None: none yet)."""
        return self._last_sort_step

    # ---- between steps -------------------------------------------------------------------------------------
    def request_rebuild(self) -> None:
        """Rebuild the neighbour list before the next step's forces, as if a particle had moved half a skin (the
        histories carry over: the forces do not change)."""
        self._needs_rebuild = True

    def rebuild(self) -> None:
        """Rebuild the neighbour list now, between steps, reordering the particles in memory first when a
        reordering is due (``sort_every``)."""
        if self._forces_done:
            raise RuntimeError("the list is rebuilt between steps, not after this step's forces")
        self._rebuild()

    def forget_commands(self) -> None:
        """Drop the recorded commands of the current step, to be made anew from the current arrays (call it after
        replacing an array of ``state``, ``model`` or ``contacts`` from outside)."""
        self.commands.clear()

    def _sort_due(self) -> bool:
        return self.sort_every > 0 and (self._last_sort_step is None
                                        or self.step_count - self._last_sort_step >= self.sort_every)

    def _rebuild(self) -> None:
        src = None
        if self._sort_due():
            src = engine_step.reorder(self.model, self.state, self.contacts)
            self._last_sort_step = self.step_count
            if src is not None:
                self._balance.reset()  # the weights belong to the old slots
        launcher = wall_launcher = None
        if self._pool is not None:
            act = self.state.active.numpy()
            n_act = int(np.count_nonzero(act))
            parts = balanced_ranges(act + 0.05, self._parts(n_act))
            pool = self._pool
            if len(parts) > 1:
                launcher = lambda kernel, args: pool.launch(kernel, args, parts, self.device)  # noqa: E731
                if n_act >= WALL_BUILD_SPLIT:
                    wall_launcher = launcher

        engine_step.rebuild(self.model, self.state, self.contacts, self.reach_skin, src, self.dt, launcher,
                            wall_launcher)
        if self._pool is not None:
            self._make_ranges()
        self._needs_rebuild = False
        # moving walls: the list holds while no wall point has moved half a skin (a bound from the motions' speeds)
        n_valid = self._wall_schedule.steps_valid(0.5 * self.skin, self.dt, self.time)
        self._wall_rebuild_step = None if n_valid is None else self.step_count + n_valid
        self.commands.clear()

    def _parts(self, active: int) -> int:
        """The ranges a step is split into (``threads.ranges_for``: fewer while few particles are in, with the
        default thread count)."""
        return ranges_for(self.threads, active, self.model.polyhedra, self._threads_given)

    def _make_ranges(self) -> None:
        """The threads' index ranges of each kind of launch, balanced by work (after a list build)."""
        act = self.state.active.numpy().astype(np.float64)
        parts = self._parts(int(np.count_nonzero(act)))
        self._balance.update()  # the last ranges' measured times correct the weights
        light = 0.05 * (act == 0)  # an inactive slot returns at once
        pairs = self.contacts.nbr.count.numpy() * (4.0 if self.model.polyhedra else 1.0)
        if self.model.polyhedra:  # a polyhedron's walls are clipped in the same kernel
            pairs = pairs + 4.0 * self.contacts.walls.count.numpy()
        self._ranges = {"pairs": self._balance.ranges(act + pairs + light, parts)}
        if self._mode == "owned":  # every split launch runs over the pair ranges (``step.split_of``)
            self._ranges.update(owned_ranges(self.contacts.nbr, self._ranges["pairs"]))
        else:
            self._ranges.update(
                walls=balanced_ranges(0.2 * act + self.contacts.walls.count.numpy() + light, parts),
                particles=balanced_ranges(act + light, parts))

    def _split_commands(self, key, make) -> list:
        """The recorded commands of a split launch, one per thread's range (made anew after each list build)."""
        ck = (key, "ranges")
        cmds = self.commands.get(ck)
        if cmds is None:
            made = make()
            kernel, inputs, outputs = made[:3]
            split = engine_step.split_of(key, self._mode)
            if split is None:
                dim = made[3] if len(made) > 3 else self.capacity
                cmds = [wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=self.device,
                                  record_cmd=True)]
            else:
                cmds = record_ranges(kernel, inputs, outputs, self._ranges[split], self.device)
            self.commands[ck] = cmds
        return cmds

    def _threaded(self, phases: list[list]) -> None:
        """Run phases of (key, make) launches: in each phase, thread t runs range t of every split launch in
        order; serial launches run first, on the main thread; a barrier ends each phase."""
        self._run_plan(self._plan(phases))

    def _plan(self, phases: list[list], capture: bool = False) -> list[tuple[list, list]]:
        """Each phase's serial commands and its threads' jobs (a job: range t of every split launch, in order;
        ``capture``: a job of several launches replays them as one captured CPU graph, one call instead of about
        10 us of Python per launch, the same kernels on the same arrays)."""
        if not self._ranges:
            self._make_ranges()
        plan = []
        for phase in phases:
            serial, split_cmds = [], []
            for key, make in phase:
                cmds = self._split_commands(key, make)
                if engine_step.split_of(key, self._mode) is None:
                    serial.extend(cmds)
                else:
                    split_cmds.append(cmds)
            n = max((len(c) for c in split_cmds), default=0)
            # the phase of the contact kernels is timed, range by range, to balance the next ranges
            timed = any(key[0] == "forces" for key, _ in phase) and all(
                engine_step.split_of(key, self._mode) in (None, "pairs", "crossing", "initial") for key, _ in phase)
            balance = self._balance

            def job(t, lists=split_cmds):
                mine = [cmds[t] for cmds in lists if t < len(cmds) and cmds[t] is not None]
                if capture and len(mine) > 1:
                    with wp.ScopedCapture(device=self.device) as cap:
                        for c in mine:
                            c.launch()
                    graph = cap.graph
                    mine = [_Replay(graph)]

                def run():
                    t0 = _time.perf_counter()
                    for c in mine:
                        c.launch()
                    if timed:
                        balance.add(t, _time.perf_counter() - t0)
                return run, bool(mine)

            # a job that has nothing to run is left out (the CROSS phase of the last range: none)
            plan.append((serial, [run for run, some in (job(t) for t in range(n)) if some]))
        return plan

    def _run_plan(self, plan: list[tuple[list, list]]) -> None:
        for serial, jobs in plan:
            for c in serial:
                c.launch()
            self._pool.run(jobs)

    def _insertion_step(self) -> bool:
        """Inlets are looked at on this step (every millisecond of simulated time)."""
        return bool(self.scene.inlets) and self.step_count % self._insert_every == 0

    def _insert_due(self) -> None:
        if not self._insertion_step():
            return
        t = self.time
        for k, inlet in enumerate(self.scene.inlets):
            if t < inlet.start or self.inserted[k] >= inlet.total:
                continue
            due = min(int(inlet.total), int(math.floor(inlet.rate * (t - inlet.start))) + 1)
            if due > self.inserted[k]:
                self._insert_batch(k, due - self.inserted[k])

    def _insert_batch(self, k: int, n_new: int) -> None:
        inlet = self.scene.inlets[k]
        lo, hi = np.asarray(inlet.lo, float), np.asarray(inlet.hi, float)
        first = self.model.inlet_slots[k] + self.inserted[k]
        radii = self.model.host["radius"][first: first + n_new]
        # existing particles that reach into the inlet box (a host read between steps, once per batch)
        st, r_max = self.state, self.model.r_max
        n_act = self.capacity
        pos = st.pos.numpy()[:n_act]
        act = st.active.numpy()[:n_act].astype(bool)
        near = act & np.all((pos > lo - 2 * r_max) & (pos < hi + 2 * r_max), axis=1)
        n_near = int(np.count_nonzero(near))
        placed_p = np.empty((n_near + len(radii), 3))  # the particles in the way, then the ones placed here
        placed_r = np.empty(n_near + len(radii))
        placed_p[:n_near] = pos[near]
        placed_r[:n_near] = self.model.host["radius"][st.slot_id_np[:n_act]][near]
        n_placed = n_near
        rng = self._inlet_rng[k]
        new_pos = []
        for r in radii:
            ok = False
            for _ in range(200):
                c = rng.uniform(lo + r, hi - r)
                if n_placed:
                    dd = np.linalg.norm(placed_p[:n_placed] - c, axis=1)
                    if np.any(dd < placed_r[:n_placed] + r):
                        continue
                ok = True
                break
            if not ok:
                break  # the inlet is full: the rest stay due and are tried at the next insertion
            new_pos.append(c)
            placed_p[n_placed] = c
            placed_r[n_placed] = r
            n_placed += 1
        m = len(new_pos)
        if m == 0:
            return
        d = self.device
        ids = wp.array(np.arange(first, first + m, dtype=np.int32), dtype=wp.int32, device=d)
        vel = np.tile(np.asarray(inlet.velocity, float), (m, 1))
        quat = np.tile([0.0, 0.0, 0.0, 1.0], (m, 1))
        if inlet.shape is not None and inlet.random_orientation:
            # uniform random rotations (Shoemake), from the inlet's own generator
            u1, u2, u3 = rng.random((3, m))
            quat = np.stack([np.sqrt(1 - u1) * np.sin(2 * np.pi * u2), np.sqrt(1 - u1) * np.cos(2 * np.pi * u2),
                             np.sqrt(u1) * np.sin(2 * np.pi * u3), np.sqrt(u1) * np.cos(2 * np.pi * u3)], axis=1)
        wp.launch(_insert_particles, dim=m, inputs=[ids, wp.array(np.asarray(new_pos), dtype=Vec3, device=d),
                                                     wp.array(vel, dtype=Vec3, device=d),
                                                     wp.array(quat, dtype=Quat, device=d)],
                  outputs=[st.active, st.pos, st.vel, st.omega, st.vel_pred, st.omega_pred, st.quat],
                  device=d)
        self.inserted[k] += m
        self._needs_rebuild = True

    def _command(self, key, make):
        """The recorded command of ``key`` (4-11 us a launch instead of 24-79 us of argument packing on the CPU).
        ``make()`` returns ``(kernel, inputs, outputs)``. After ``self.commands.clear()`` (a rebuild, an insertion, a
        checkpoint load: arrays may have been replaced) the arguments are made again and compared by
        ``_signature``; a command recorded on the same arrays is reused, else one is recorded. A flowing bed
        rebuilds its list every 10-25 steps, and re-recording with a new step graph each time cost 12 % of the
        demo slide box."""
        cmd = self.commands.get(key)
        if cmd is None:
            made = make()
            kernel, inputs, outputs = made[:3]
            dim = made[3] if len(made) > 3 else self.capacity
            # a rebuild swaps the list between two array sets: a command recorded on the same arrays before is
            # taken again (recording packs every argument; kept with the arrays, so their memory stays theirs)
            sig = (id(kernel), dim, _signature(inputs), _signature(outputs))
            hit = _take_recent(self._cmd_cache.setdefault(key, []), lambda e: e[0] == sig, lambda: (
                sig, wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=self.device,
                               record_cmd=True), (kernel, inputs, outputs)))
            cmd = self.commands[key] = hit[1]
        return cmd

    def _launch(self, key, make) -> None:
        self._command(key, make).launch()

    def _step_graph(self):
        """One plain step (contact forces without records, then the integrator) as a captured graph: replayed in
        well under a microsecond instead of two command launches (about 10 us each on the CPU: 5-10 % of a step
        at 1,000 spheres). The same kernels on the same arrays, so the same results to the bit."""
        g = self.commands.get("step_graph")
        if g is None:
            cmds = [self._command(key, make) for key, make in self._force_launches(False)]
            cmds.append(self._command(*self._integrate_launch()))

            def capture():  # about 1 ms on the CPU: graphs of the same commands are kept
                with wp.ScopedCapture(device=self.device) as cap:
                    for cmd in cmds:
                        cmd.launch()
                return cmds, cap.graph

            hit = _take_recent(self._graphs, lambda e: len(e[0]) == len(cmds) and all(
                a is b for a, b in zip(e[0], cmds)), capture)
            g = self.commands["step_graph"] = hit[1]
        return g

    def _advance(self) -> None:
        """One whole step without records: by the step graph when nothing has to happen on the host first (no
        insertion due, no list rebuild), else launch by launch; with threads, two phases over the threads'
        ranges (contacts | gather and integrate)."""
        if self._pool is not None and not self._forces_done:
            self._insert_due()
            if self._needs_rebuild:
                self._rebuild()
            # the plan is forgotten with the commands (a rebuild, an insertion); after CAPTURE_AFTER steps on it, its
            # jobs are captured as graphs (a capture costs about as much as 20 steps' launches save)
            kept = self.commands.get("threaded_step")  # [plan, steps on it, captured]
            if kept is None or (kept[1] == CAPTURE_AFTER and not kept[2]):
                first, rest = self._phases(self._force_launches(False))
                if self._mode == "owned":  # each thread integrates the particles whose sums it completed
                    phases = [first, rest + [self._integrate_launch()]]
                else:  # the gather inside the integrator: one pass over the particles (the same sums, the same bits)
                    phases = [first, [self._integrate_launch(gather=bool(rest))]]
                capture = kept is not None and self.use_step_graph
                kept = [self._plan(phases, capture=capture), 0, capture]
                self.commands["threaded_step"] = kept
            kept[1] += 1
            self._run_plan(kept[0])
            self._recorded = False
            self._after_integrate()
            return
        if not self.use_step_graph or self._forces_done or self._needs_rebuild or self._insertion_step():
            self._compute_forces(False)
            self._integrate()
            return
        wp.capture_launch(self._step_graph())
        self._recorded = False
        self._after_integrate()

    def _force_launches(self, record: bool) -> list:
        return engine_step.contact_launches(self.model, self.state, self.contacts, self.dt, record, self._mode)

    def _phases(self, launches: list) -> tuple[list, list]:
        """The force launches of a threaded step in its two phases (a barrier between): "owned", the walls' poses
        and the crossing pairs, then the rest; "slots", the contact kernels, then the gather."""
        if self._mode == "owned":
            first = [e for e in launches if e[0][0] in engine_step.FIRST_PHASE]
        else:
            first = [e for e in launches if e[0][0] != "gather"]
        return first, [e for e in launches if not any(e is f for f in first)]

    def _integrate_launch(self, gather: bool = False):
        return engine_step.integrate_launch(self.model, self.state, self.contacts, self.dt, self.skin,
                                            self.max_speed, gather)

    def _compute_forces(self, record: bool) -> None:
        if self._forces_done:
            return
        self._insert_due()
        if self._needs_rebuild:
            self._rebuild()
        if self._pool is not None:
            self._threaded(list(self._phases(self._force_launches(record))))
        else:
            for key, make in self._force_launches(record):
                self._launch(key, make)
        self._forces_done = True
        self._recorded = record

    def _integrate(self) -> None:
        if self._pool is not None:
            self._threaded([[self._integrate_launch()]])
        else:
            self._launch(*self._integrate_launch())
        self._after_integrate()

    def _after_integrate(self) -> None:
        """The integrator's flags: blow-up (raises), list rebuild due; then the step count."""
        self._forces_done = False
        flags = self._flags_view if self.device.is_cpu else self.state.flags.numpy()
        if flags[1] != 0:
            particle = int(self.state.slot_id_np[int(flags[1]) - 1])
            reason = {1: "a NaN or infinite value", 2: f"a speed above {self.max_speed} m/s",
                      3: "a position far outside the domain"}.get(int(flags[2]), "an invalid state")
            last = self._last_frame_time
            raise SimulationBlowUp(
                f"blow-up at step {self.step_count} (t = {self.time:.6g} s): particle {particle} reached {reason}; "
                f"last good frame: {'none' if last is None else f't = {last:.6g} s'}",
                step=self.step_count, particle=particle, last_good_time=last)
        if flags[0] != 0:
            self._needs_rebuild = True
            self.state.flags.zero_()
        self.step_count += 1
        if self._wall_rebuild_step is not None and self.step_count >= self._wall_rebuild_step:
            self._needs_rebuild = True

    def step(self, n: int = 1) -> None:
        """Advance n steps."""
        for _ in range(int(n)):
            self._advance()

    # ---- snapshots -----------------------------------------------------------------------------------------
    def frame(self) -> Frame:
        """Snapshot of the current step: particle state and the contact table (computes the step's forces)."""
        if not self._forces_done:
            self._compute_forces(True)
        elif not self._recorded:
            raise RuntimeError("the forces of this step were computed without records")
        st, host = self.state, self.model.host
        slots, ids = st.active_slots()
        quat = st.quat.numpy()[slots].copy()
        pf = ParticleFrame(
            id=ids, position=st.pos.numpy()[slots].copy(), velocity=st.vel.numpy()[slots].copy(),
            angular_velocity=st.omega.numpy()[slots].copy(), orientation=quat, radius=host["radius"][ids].copy(),
            mass=host["mass"][ids].copy(), material=host["material"][ids].copy())
        ws = self.model.wallset
        contacts = self.contacts.table(st.slot_id_np, kinds=self.model.polyhedra, prim_wall=ws.prim_wall,
                                       prim_local=ws.prim_local)
        self.n_contacts = len(contacts)
        ke = 0.5 * float(np.sum(pf.mass * np.sum(pf.velocity**2, axis=1)))
        ke += self._rotational_energy(ids, quat, pf.angular_velocity)
        return Frame(step=self.step_count, time=self.time, particles=pf, contacts=contacts, kinetic_energy=ke)

    def wall_pose(self, wall: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Wall ``wall``'s pose at the current time as the device computes it (``tracdem.walls.motion``):
        (R (3, 3), c (3,), u (3,)) with a reference point X at x = R (X - c) + c + u."""
        from scipy.spatial.transform import Rotation

        m = self.model.motion
        if self.scene.walls[wall].motion is not None:
            wp.launch(move_walls, dim=self.model.n_walls, inputs=[m, self.state.clock, self.dt], device=self.device)
        q = m.rot.numpy()[wall]
        return Rotation.from_quat(q).as_matrix(), m.center0.numpy()[wall].copy(), m.shift.numpy()[wall].copy()

    def wall_vertices(self, wall: int) -> np.ndarray:
        """The world positions (n, 3) of a polygon's or a mesh's vertices at the current time (device pose)."""
        r, c, u = self.wall_pose(wall)
        return (np.asarray(self.scene.walls[wall].vertices, float) - c) @ r.T + c + u

    def wall_loads(self, frame: Frame | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The force (n_walls, 3) N that the particles exert on each wall and its torque (n_walls, 3) N m about
        the wall's torque point (``tracdem.scene.model.torque_point``), from a frame's contacts (default: this
        step's)."""
        return wall_loads(self.scene, (frame or self.frame()).contacts)

    def by_id(self, name: str) -> np.ndarray:
        """A per-particle array of the state (``"pos"``, ``"vel"``, ``"omega"``, ``"quat"``, ``"active"``...) or
        of the model (``"radius"``, ``"mass"``...) on the host, in particle-id order (the device arrays are in
        slot order; see ``sort_every``)."""
        if hasattr(self.state, name):
            return self.state.by_id(name)
        return self.model.host[name].copy()

    def _rotational_energy(self, ids: np.ndarray, quat: np.ndarray, omega: np.ndarray) -> float:
        """0.5 w_b . I w_b summed over ``ids`` (w_b the angular velocity in the body frame)."""
        from scipy.spatial.transform import Rotation

        if ids.size == 0:
            return 0.0
        w_b = Rotation.from_quat(quat).inv().apply(omega)
        return 0.5 * float(np.sum(self.model.host["inertia"][ids] * w_b * w_b))

    def kinetic_energy(self) -> float:
        st = self.state
        slots, ids = st.active_slots()
        v = st.vel.numpy()[slots]
        return 0.5 * float(np.sum(self.model.host["mass"][ids] * np.sum(v * v, axis=1))) + self._rotational_energy(
            ids, st.quat.numpy()[slots], st.omega.numpy()[slots])

    # ---- checkpoints ---------------------------------------------------------------------------------------
    def checkpoint_arrays(self) -> tuple[dict[str, np.ndarray], dict]:
        if self._forces_done:
            raise RuntimeError("checkpoints are taken at the start of a step")
        arrays = self.state.checkpoint_arrays()
        arrays.update(self.contacts.checkpoint_arrays())
        attrs = {"step": int(self.step_count), "dt": float(self.dt), "seed": self.seed,
                 "needs_rebuild": bool(self._needs_rebuild), "inserted": json.dumps(self.inserted),
                 "inlet_rng": json.dumps([r.bit_generator.state for r in self._inlet_rng]),
                 "skin": self.skin, "max_speed": self.max_speed, "sort_every": self.sort_every,
                 "last_sort_step": -1 if self._last_sort_step is None else int(self._last_sort_step)}
        from tracdem.io.checkpoint import scene_checkpoint_attrs

        attrs.update(scene_checkpoint_attrs(self.scene))  # which scenario it belongs to (checked on resume)
        return arrays, attrs

    def save_checkpoint(self, path: Path) -> None:
        from tracdem.io.checkpoint import write_checkpoint

        arrays, attrs = self.checkpoint_arrays()
        write_checkpoint(Path(path), arrays, attrs)
        self._last_checkpoint_step = self.step_count  # what a run stopped for want of space says it kept

    def _space_message(self, out_dir: Path) -> str:
        """What a run that stopped for want of space kept in ``out_dir`` (the frames flushed before and the last
        complete checkpoint stay readable: the writers flush every frame and replace checkpoints atomically)."""
        last = self._last_frame_time
        frames = "no complete frame" if last is None else f"every frame up to t = {last:.6g} s"
        step = getattr(self, "_last_checkpoint_step", None)
        if step is None:
            checkpoint, then = "no checkpoint", "run it again"
        else:
            checkpoint = f"{CHECKPOINT_NAME} at t = {step * self.dt:.6g} s (step {step}), the last complete one"
            then = f"continue with: tracdem resume {out_dir}"
        return (f"no space left on the device (or in the quota) to write the run's outputs; the run stopped at "
                f"t = {self.time:.6g} s. Kept: results.h5 with {frames}; {checkpoint}. Free some space, then "
                f"{then}")

    def load_checkpoint(self, path: Path, *, check: bool = True) -> None:
        """Load a checkpoint of this simulation's scenario; one of another scenario raises ``ScenarioError``
        ("checkpoint") naming what differs (``check=False``: already checked)."""
        from tracdem.io.checkpoint import check_checkpoint, read_checkpoint

        arrays, attrs = read_checkpoint(Path(path))
        if check:
            check_checkpoint(self.scene, attrs, arrays=arrays, source=Path(path))
        self.state.load(arrays)
        self.model.arrange(self.state.slot_id_np)
        self.contacts.load(arrays, self.model.walls)
        last = int(attrs.get("last_sort_step", -1))
        self._last_sort_step = None if last < 0 else last
        self.commands.clear()
        self._flags_view = self.state.flags.numpy() if self.device.is_cpu else None
        self.step_count = int(attrs["step"])
        self._ranges = {}
        self.state.clock = wp.array(np.array([self.step_count], np.int64), dtype=wp.int64, device=self.device)
        self._last_checkpoint_step = self.step_count
        self.dt = float(attrs["dt"])
        self._needs_rebuild = bool(attrs["needs_rebuild"])
        self.inserted = list(json.loads(attrs["inserted"]))
        for rng, state in zip(self._inlet_rng, json.loads(attrs["inlet_rng"])):
            rng.bit_generator.state = state
        self._forces_done = False

    @classmethod
    def from_checkpoint(cls, out_dir: Path, *, device: str | None = None,
                        threads: int | None = None) -> "Simulation":
        """Rebuild the simulation of a results folder (its scenario.toml) and load its checkpoint (``threads``:
        any count: the results do not depend on it)."""
        from tracdem.io.checkpoint import check_checkpoint, read_checkpoint
        from tracdem.io.scenario import load_scenario

        out_dir = Path(out_dir)
        scenario = load_scenario(out_dir / "scenario.toml")
        arrays, attrs = read_checkpoint(out_dir / CHECKPOINT_NAME)
        # refuse a checkpoint of another scenario before building anything (ScenarioError naming the difference)
        check_checkpoint(scenario.scene, attrs, arrays=arrays, source=out_dir / CHECKPOINT_NAME)
        del arrays
        sim = cls(scenario.scene, dt=float(attrs["dt"]), device=device or scenario.run.device, force_dt=True,
                  skin=float(attrs["skin"]), seed=int(attrs["seed"]), max_speed=float(attrs["max_speed"]),
                  sort_every=int(attrs["sort_every"]) if "sort_every" in attrs else None,
                  threads=threads if threads is not None else scenario.run.threads)
        sim.load_checkpoint(out_dir / CHECKPOINT_NAME, check=False)
        sim.scenario = scenario
        return sim

    # ---- running -------------------------------------------------------------------------------------------
    def _static_output(self) -> tuple[dict, dict]:
        host = self.model.host
        static = {"radius": host["radius"], "mass": host["mass"], "material": host["material"],
                  "wall_point": self.model.wall_np[0], "wall_normal": self.model.wall_np[1],
                  "material_density": np.array([m.density for m in self.scene.materials])}
        if self.model.polyhedra:
            verts = [np.asarray(sh.vertices, float) for sh in self.scene.shapes]
            static["particle_shape"] = host["shape"]
            static["shape_vertices"] = np.vstack(verts)
            static["shape_vertex_start"] = np.concatenate([[0], np.cumsum([v.shape[0] for v in verts])]).astype(np.int64)
            static["shape_volume"] = np.array([sh.volume for sh in self.scene.shapes])
        attrs = {"dt": self.dt, "device": str(self.device), "capacity": self.capacity, "n_walls": self.model.n_walls,
                 "materials": json.dumps([m.name for m in self.scene.materials]),
                 "walls": json.dumps([type(w).__name__.lower() + (f":{w.name}" if w.name else "")
                                      for w in self.scene.walls]),
                 "tracdem_version": __import__("tracdem").__version__}
        return static, attrs

    def wall_polygons(self) -> list[np.ndarray]:
        """Every wall as a polygon for pictures (infinite planes as squares spanning the domain)."""
        return self.model.wall_polygons()

    def run(self, until: float, *, out_dir: Path | str | None = None, output_interval: float | None = None,
            checkpoint_interval: float | None = None, vtk: bool = True, scenario_text: str | None = None,
            progress: Callable[[Progress], None] | None = None, resume: bool = False,
            overwrite: bool = False) -> None:
        """Advance to time ``until`` (s), writing frames every ``output_interval`` (s) and the final one.

        With ``out_dir``: ``results.h5``, the VTK series (``vtk``) and ``checkpoint.h5`` every
        ``checkpoint_interval`` (default: every frame). Ctrl-C or a blow-up closes the files, every finished frame
        stays readable, and the exception is re-raised. The folder's lock is held until the run ends: a folder
        another process writes to raises ``ResultsFolderBusy``; one holding an earlier run raises
        ``ResultsFolderNotEmpty`` unless ``overwrite`` (its outputs are removed first) or ``resume``.
        """
        steps_total = int(round(float(until) / self.dt))
        for key, value in (("output_interval", output_interval), ("checkpoint_interval", checkpoint_interval)):
            if value is None:
                continue
            if not value > 0:
                raise ScenarioError(f"simulation.{key}", f"must be > 0, got {value!r}")
            if value < self.dt * (1.0 - 1e-9):
                raise ScenarioError(f"simulation.{key}", f"{value:.4g} s is shorter than the time step dt = "
                                    f"{self.dt:.4g} s (at most one {'frame' if key[0] == 'o' else 'checkpoint'} a "
                                    f"step); give at least {self.dt:.4g} s")
        # frames and checkpoints at the steps nearest the multiples of their intervals (no drift when dt does not
        # divide the interval), and the last step
        out_steps = float(output_interval) / self.dt if output_interval else float(max(1, steps_total))
        ckpt_steps = float(checkpoint_interval) / self.dt if checkpoint_interval else out_steps
        writer = vtk_writer = folder_lock = None
        if out_dir is not None:
            from tracdem.io.results import ResultsWriter, prepare_results_folder

            out_dir = Path(out_dir)
            # creates the folder; refuses a busy one, or one holding an earlier run unless overwrite or resume
            folder_lock = prepare_results_folder(out_dir, overwrite=overwrite, resume=resume)
        try:
            if out_dir is not None:
                if scenario_text is None and not (out_dir / "scenario.toml").exists():
                    # a run started from Python: its scene and settings as a scenario, so that it can be resumed
                    from tracdem.io.scene_toml import run_scenario_text

                    files: dict[str, str] = {}
                    scenario_text = run_scenario_text(self, until, output_interval=output_interval,
                                                      checkpoint_interval=checkpoint_interval, vtk=vtk, files=files)
                    if scenario_text is not None:
                        for name, text in files.items():  # the mesh walls, next to the scenario that names them
                            (out_dir / name).write_text(text, encoding="utf-8")
                if scenario_text is not None and not (out_dir / "scenario.toml").exists():
                    (out_dir / "scenario.toml").write_text(scenario_text, encoding="utf-8")
                static, attrs = self._static_output()
                if scenario_text is not None:
                    attrs["scenario_toml"] = scenario_text
                keep = (self.step_count - (0 if self._forces_done else 1)) if resume else None
                writer = ResultsWriter(out_dir / "results.h5", capacity=self.capacity, static=static, attrs=attrs,
                                       resume_after_step=keep, static_units=STATIC_UNITS,
                                       frame_scalars=wall_load_names(len(self.scene.walls)))
                if vtk:
                    from tracdem.io.vtk import VtkSeriesWriter

                    poly = self.model.polyhedra
                    vtk_writer = VtkSeriesWriter(out_dir, resume_after_step=keep,
                                                 shapes=self.scene.shapes if poly else None,
                                                 particle_shape=self.model.host["shape"] if poly else None)
                    if not resume:
                        vtk_writer.write_walls(self.wall_polygons())
        except BaseException as e:
            from tracdem.io.checkpoint import OutputSpaceError, out_of_space

            try:
                if writer is not None:
                    writer.close()
            except OSError:
                if not out_of_space(e):
                    raise
            finally:
                if folder_lock is not None:
                    folder_lock.release()
            if out_dir is not None and out_of_space(e) and not isinstance(e, OutputSpaceError):
                raise OutputSpaceError(out_dir, "no space left on the device (or in the quota) to start the run's "
                                                "outputs; nothing was run") from e
            raise
        from tracdem.io.checkpoint import OutputSpaceError, out_of_space

        t_wall0, steps0, last_report = _time.perf_counter(), self.step_count, 0.0
        first = True
        no_space: BaseException | None = None
        try:
            while True:
                s = self.step_count
                if writer is not None and _on_schedule(s, ckpt_steps) and not self._forces_done \
                        and not (resume and first):
                    self.save_checkpoint(out_dir / CHECKPOINT_NAME)
                first = False
                record = writer is not None and (_on_schedule(s, out_steps) or s >= steps_total)
                if not record and s < steps_total:
                    self._advance()
                elif not self._forces_done:
                    self._compute_forces(record)
                    if record:
                        fr = self.frame()
                        fr.extra.update(wall_load_scalars(self.scene, fr.contacts))
                        writer.write_frame(fr)
                        if vtk_writer is not None:
                            vtk_writer.write_frame(fr, moving_walls=self.model.wall_polygons(fr.time)
                                                   if self.model.moving_walls else None)
                        self._last_frame_time = fr.time
                if s >= steps_total:
                    if progress is not None:  # the last report comes after the last frame: its contacts counted
                        rate = (self.step_count - steps0) / max(_time.perf_counter() - t_wall0, 1e-9)
                        progress(Progress(self.time, steps_total * self.dt, self.step_count, rate, self.n_active,
                                          self.n_contacts))
                    break
                if record:
                    self._integrate()
                if progress is not None:
                    now = _time.perf_counter()
                    if now - last_report > 0.25:
                        last_report = now
                        rate = (self.step_count - steps0) / max(now - t_wall0, 1e-9)
                        progress(Progress(self.time, steps_total * self.dt, self.step_count, rate, self.n_active,
                                          self.n_contacts))
        except OSError as e:
            if out_dir is None or not out_of_space(e):
                raise
            no_space = e  # raised below, once the files are closed, saying what they kept
        finally:
            try:
                if writer is not None:
                    writer.close()
            except OSError as e:  # closing flushes: on a full disk that fails too (the flushed frames stay)
                if not out_of_space(e):
                    raise
                no_space = no_space or e
            finally:
                if folder_lock is not None:
                    folder_lock.release()
        if no_space is not None:
            raise OutputSpaceError(out_dir, self._space_message(out_dir)) from no_space
