"""The simulation loop: it turns a ``Scene`` into device arrays once and advances them.

A step, read top to bottom, with nothing going back:

    (between steps) inlets insert particles; the neighbour list is rebuilt when the integrator flagged it
    sphere_contacts(model, state, contacts, dt)   # pairs: geometry -> law -> history update -> force/torque sums
    sphere_wall_contacts(model, state, contacts, dt)   # the same for sphere-wall contacts (polyhedra: in the first)
    integrate_bodies(model, state, dt)            # leapfrog; zeroes the sums; raises rebuild / blow-up flags

Three kinds of data stay apart: the model (radius, mass, inertia, material, contact parameter tables, walls) is
written once at set-up; the state (positions, velocities, orientations, angular velocities, active flags) goes
in and out of each step; the contacts (Verlet list, tangential histories, per-contact output records) are
filled by the contact kernel and read by output. Output receives numpy snapshots (``frame()``) and never calls
back into the physics.

Time: ``time = step * dt`` exactly (no accumulated rounding). Velocities are half-step velocities (leapfrog).
Output frame ``k`` at step ``s`` holds the positions ``x_s``, the velocities ``v_{s-1/2}`` and the contact forces
evaluated at ``x_s``. Checkpoints hold the state at the start of a step and everything the step reads (Verlet
list, histories, flags, inlet random generators), so that a resumed run repeats an uninterrupted one bit for bit
on the CPU.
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

from tracdem.collide.neighbors import NeighborList
from tracdem.collide.polyhedra import POLYHEDRON_CONTACTS
from tracdem.collide.spheres import SPHERE_CONTACTS, SPHERE_WALL_CONTACTS, ContactRecords, Walls, near_walls
from tracdem.core.errors import ScenarioError, SimulationBlowUp, TimeStepError
from tracdem.core.frame import ContactTable, Frame, ParticleFrame
from tracdem.core.types import Quat, Real, Vec3
from tracdem.integrate.rigid import integrate_bodies
from tracdem.integrate.timestep import time_step_limits
from tracdem.laws.params import params_tables
from tracdem.scene.model import Plane, Polygon, Scene, polygon_normal

wp.set_module_options({"enable_backward": False})  # forward kernels only: faster compiles

CHECKPOINT_NAME = "checkpoint.h5"
STATIC_UNITS = {"radius": "m", "mass": "kg", "material": "-", "wall_point": "m", "wall_normal": "-",
                "material_density": "kg/m^3", "particle_shape": "-", "shape_vertices": "m",
                "shape_vertex_start": "-", "shape_volume": "m^3"}


_KEEP_COMMANDS = 2  # recorded commands (and step graphs) kept per key: the list's two alternating array sets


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


@wp.kernel
def gather_rows(src_arr: wp.array(dtype=Any), src: wp.array(dtype=wp.int32), width: int,
                out: wp.array(dtype=Any)):
    """out[s * width + w] = src_arr[src[s] * width + w]: rows of ``width`` entries moved from slot src[s] to s."""
    t = wp.tid()
    s = t // width
    out[t] = src_arr[src[s] * width + t - s * width]


for _t in (Vec3, Quat, wp.int32):  # the concrete overloads, declared so that ahead-of-time builds include them
    wp.overload(gather_rows, {"src_arr": wp.array(dtype=_t), "out": wp.array(dtype=_t)})


def _wall_prisms(scene: Scene, first_shape: int):
    """The solid prisms of the polygon walls for polyhedra (``tracdem.collide.polyhedra``): for each polygon two
    right prisms of depth 4 R_max (R_max the largest bounding radius of the scene's shapes; a particle whose centroid
    lies on one side reaches at most R_max into the other), one behind it (on -normal) and one in front, so that the
    two-sided polygon is solid on the side away from the particle. A particle pushed so deep that its centroid
    crosses the polygon's plane meets the other prism and is pushed on through (as a sphere is by a thin plate).
    Returns the shapes (to append to the ShapeTable from index ``first_shape``) and, per wall, two (shape index,
    position, quaternion) slots (-1 for planes)."""
    from tracdem.shapes.polyhedron import ConvexPolyhedron

    depth = 4.0 * max(s.bounding_radius for s in scene.shapes)
    shapes, slots = [], []
    for w in scene.walls:
        if isinstance(w, Plane):
            slots += [(-1, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))] * 2
            continue
        v = np.asarray(w.vertices, float)
        n = polygon_normal(v)
        for sign in (-1.0, 1.0):
            prism = ConvexPolyhedron.extruded(v, sign * depth * n)
            pos, quat = prism.input_pose()
            slots.append((first_shape + len(shapes), pos, quat))
            shapes.append(prism)
    return shapes, slots


def _wall_arrays(scene: Scene, device, prism_slots=None) -> tuple[Walls, list[np.ndarray]]:
    kinds, points, normals, vstart, vcount, verts = [], [], [], [], [], []
    names = [m.name for m in scene.materials]
    wall_mat = [-1 if w.material is None else names.index(w.material) for w in scene.walls]
    for w in scene.walls:
        if isinstance(w, Plane):
            n = np.asarray(w.normal, float)
            kinds.append(0)
            points.append(np.asarray(w.point, float))
            normals.append(n / np.linalg.norm(n))
            vstart.append(len(verts))
            vcount.append(0)
        else:
            v = np.asarray(w.vertices, float)
            kinds.append(1)
            points.append(v[0])
            normals.append(polygon_normal(v))
            vstart.append(len(verts))
            vcount.append(v.shape[0])
            verts.extend(v)
    walls = Walls()
    walls.count = len(kinds)
    walls.kind = wp.array(np.asarray(kinds, np.int32), dtype=wp.int32, device=device)
    walls.point = wp.array(np.asarray(points, float).reshape(-1, 3), dtype=Vec3, device=device)
    walls.normal = wp.array(np.asarray(normals, float).reshape(-1, 3), dtype=Vec3, device=device)
    walls.vstart = wp.array(np.asarray(vstart, np.int32), dtype=wp.int32, device=device)
    walls.vcount = wp.array(np.asarray(vcount, np.int32), dtype=wp.int32, device=device)
    walls.verts = wp.array(np.asarray(verts, float).reshape(-1, 3), dtype=Vec3, device=device)
    walls.material = wp.array(np.asarray(wall_mat or [-1], np.int32), dtype=wp.int32, device=device)
    slots = prism_slots or [(-1, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))] * max(1, 2 * len(kinds))
    walls.prism_shape = wp.array(np.array([s[0] for s in slots], np.int32), dtype=wp.int32, device=device)
    walls.prism_pos = wp.array(np.array([s[1] for s in slots], float).reshape(-1, 3), dtype=Vec3, device=device)
    walls.prism_quat = wp.array(np.array([s[2] for s in slots], float).reshape(-1, 4), dtype=Quat, device=device)
    return walls, [np.asarray(points, float).reshape(-1, 3), np.asarray(normals, float).reshape(-1, 3)]


def _records(n: int, device) -> ContactRecords:
    r = ContactRecords()
    r.flag = wp.zeros(n, dtype=wp.int32, device=device)
    r.point = wp.zeros(n, dtype=Vec3, device=device)
    r.normal = wp.zeros(n, dtype=Vec3, device=device)
    r.depth = wp.zeros(n, dtype=Real, device=device)
    r.volume = wp.zeros(n, dtype=Real, device=device)
    r.area = wp.zeros(n, dtype=Real, device=device)
    r.force = wp.zeros(n, dtype=Vec3, device=device)
    return r


class Simulation:
    """A running DEM simulation of a ``Scene``.

    dt: s, or "auto" (see ``tracdem.integrate.timestep``); an explicit dt above the stability limit raises
    ``TimeStepError`` unless ``force_dt``. device: "cpu" (default) or "cuda"/"cuda:0". skin: neighbour-list skin
    (m), default 0.2 r_max. max_speed: m/s above which the run stops as a blow-up. seed: offsets the inlets' seeds.
    output_interval: s; with dt = "auto" the step is shortened to divide it, so that frames fall on its multiples.
    sort_every: steps between reorderings of the particles in memory by cell of the neighbour grid (at the next
    list rebuild; 0 = never; default: every 1000 steps from 16,384 particles up, never below, where the arrays
    fit the caches). Particle ids never change: the device arrays (``pos``, ``vel``...) are in slot order,
    ``slot_id`` maps a slot to its particle id, and frames, contacts and checkpoints speak of particle ids.
    """

    def __init__(self, scene: Scene, *, dt: float | str = "auto", device: str | None = None,
                 force_dt: bool = False, skin: float | None = None, seed: int = 0, max_speed: float = 1000.0,
                 output_interval: float | None = None, sort_every: int | None = None):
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
        self._build_model()
        self.skin = float(skin) if skin is not None else 0.2 * self.r_max
        if len(scene.walls) > 32:
            raise ScenarioError("walls", f"at most 32 walls are supported for now, got {len(scene.walls)}")
        if self.skin <= 0.0:
            raise ScenarioError("simulation.skin", f"must be > 0, got {skin!r}")
        self._build_state()
        self.sort_every = int(sort_every) if sort_every is not None else (1000 if self.capacity >= 16384 else 0)
        if self.sort_every < 0:
            raise ScenarioError("simulation.sort_every", f"must be >= 0, got {sort_every!r}")
        self._last_sort_step: int | None = None  # the first list build sorts when sorting is on
        self.slot_id = wp.array(np.arange(self.capacity, dtype=np.int32), dtype=wp.int32, device=self.device)
        self._slot_id_np = np.arange(self.capacity, dtype=np.int64)
        # the list reaches the skin plus the longest touch distance of a cohesive law beyond contact
        self.reach_skin = self.skin + self.params.touch
        self.nbr = NeighborList(self.capacity, self.domain_lo, self.domain_hi, self.r_max, self.reach_skin,
                                self.device)
        self.nw = len(scene.walls)
        self.wall_hist = wp.zeros(max(1, self.capacity * self.nw), dtype=Vec3, device=self.device)
        self.wall_rhist = wp.zeros(max(1, self.capacity * self.nw), dtype=Vec3, device=self.device)
        self.wall_mask = wp.zeros(self.capacity, dtype=wp.int32, device=self.device)
        self.wall_near = wp.zeros(self.capacity, dtype=wp.int32, device=self.device)
        self.wall_rec = _records(max(1, self.capacity * self.nw), self.device)
        self.pair_rec = _records(self.nbr.pair_capacity, self.device)
        self.pair_kind = wp.zeros(self.nbr.pair_capacity, dtype=wp.int8, device=self.device)
        self.wall_kind = wp.zeros(max(1, self.capacity * self.nw), dtype=wp.int8, device=self.device)
        self.flags = wp.zeros(3, dtype=wp.int32, device=self.device)
        # the kernels' variants, from the parameter tables of the pairs the scene forms
        self._rolling = int(self.params.rolling)
        self._cohesive = bool(self.params.cohesive)
        # the sphere kernel's fast variant: every sphere pair of one linear set, no rolling resistance anywhere
        fast = not self._rolling and not self._cohesive
        self._linear_pairs = bool(fast and self.params.uniform_linear("sphere-sphere"))
        # and of the sphere-wall kernel: linear wall contacts, no rolling resistance or cohesion anywhere
        self._linear_walls = bool(fast and self.params.linear_walls("sphere-wall"))
        self.step_count = 0
        self.use_step_graph = True  # plain steps replay one captured graph (``_step_graph``); False: launches
        self._needs_rebuild = True
        self._forces_done = False
        self._cmds: dict = {}  # the current recorded commands by key (cleared when arrays may have been replaced)
        self._cmd_cache: dict = {}  # key -> [(signature, command, arguments)], newest first (``_command``)
        self._graphs: list = []  # [([the step's commands], graph)], newest first (``_step_graph``)
        self._flags_view = self.flags.numpy() if self.device.is_cpu else None  # zero-copy view on the CPU
        self._last_frame_time: float | None = None
        self.n_contacts = 0

    # ---- set-up --------------------------------------------------------------------------------------------
    def _build_model(self) -> None:
        sc, d = self.scene, self.device
        radii = [sc.radii]
        mats = [sc.particle_material]
        self._inlet_slots = []
        first = sc.n_initial
        for k, inlet in enumerate(sc.inlets):
            r0, r1 = inlet.radius_range()
            rng = np.random.default_rng([self.seed, int(inlet.seed), k, 0])
            radii.append(rng.uniform(r0, r1, int(inlet.total)) if r1 > r0 else np.full(int(inlet.total), r0))
            mats.append(np.full(int(inlet.total), sc.material_index(inlet.material), np.int32))
            self._inlet_slots.append(first)
            first += int(inlet.total)
        radius = np.concatenate(radii).astype(np.float64)
        material = np.concatenate(mats).astype(np.int32)
        shape_idx = np.concatenate([sc.particle_shape] + [
            np.full(int(i.total), sc.shapes.index(i.shape) if i.shape is not None else -1, np.int32)
            for i in sc.inlets]).astype(np.int32)
        density = np.array([m.density for m in sc.materials])[material]
        mass = 4.0 / 3.0 * math.pi * radius**3 * density
        inertia = np.repeat((0.4 * mass * radius**2)[:, None], 3, axis=1)
        self.polyhedra = sc.has_polyhedra
        # spheres and polyhedra in one scene: the polyhedron kernel dispatches each pair on its two shapes
        self._mixed = bool(self.polyhedra and sc.has_spheres)
        if self.polyhedra:
            from tracdem.shapes.overlap import pack_shapes

            shp = shape_idx
            poly = shp >= 0  # a mixed scene keeps its spheres' mass and inertia
            volume = np.array([s.volume for s in sc.shapes])[shp[poly]]
            mass[poly] = volume * density[poly]
            inertia[poly] = (np.array([s.inertia for s in sc.shapes])[shp[poly]] * density[poly][:, None]
                             * float(sc.inertia_factor))
            self.shape = wp.array(shp, dtype=wp.int32, device=d)
            # reference area of the energy-conserving law: each particle's largest face area (m^2; spheres: unused)
            self._np_ref_area = np.pi * radius**2
            self._np_ref_area[poly] = np.array([float(np.max(s.face_areas())) for s in sc.shapes])[shp[poly]]
            self.ref_area = wp.array(self._np_ref_area, dtype=Real, device=d)
            prisms, prism_slots = _wall_prisms(sc, len(sc.shapes))
            self.shape_table = pack_shapes(list(sc.shapes) + prisms, device=d)
            self._small_shapes = bool(np.all(self.shape_table.small.numpy() == 1))  # the smaller scratch suffices
            self.np_shape = shp
        self.capacity = radius.shape[0]
        self.r_max = float(radius.max())
        self.np_radius, self.np_mass, self.np_material, self.np_inertia = radius, mass, material, inertia
        self.radius = wp.array(radius, dtype=Real, device=d)
        self.mass = wp.array(mass, dtype=Real, device=d)
        self.inv_mass = wp.array(1.0 / mass, dtype=Real, device=d)
        self.inertia = wp.array(inertia, dtype=Vec3, device=d)
        self.material = wp.array(material, dtype=wp.int32, device=d)
        self.params = params_tables(sc, d)
        self.walls, self._wall_np = _wall_arrays(sc, d, prism_slots if self.polyhedra else None)
        self.gravity = wp.vec3d(*np.asarray(sc.gravity, float))
        # domain box for the cell grid: initial particles, inlets, finite walls and plane anchors
        pts = [sc.positions - sc.radii[:, None], sc.positions + sc.radii[:, None]] if sc.n_initial else []
        for inlet in sc.inlets:
            pts += [np.asarray(inlet.lo, float)[None], np.asarray(inlet.hi, float)[None]]
        for w in sc.walls:
            pts.append(np.asarray(w.point if isinstance(w, Plane) else w.vertices, float).reshape(-1, 3))
        allp = np.vstack(pts)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        pad = 2.0 * self.r_max
        self.domain_lo, self.domain_hi = lo - pad, hi + pad
        span = float(np.max(self.domain_hi - self.domain_lo))
        self.sanity_lo = wp.vec3d(*(self.domain_lo - 100.0 * span))
        self.sanity_hi = wp.vec3d(*(self.domain_hi + 100.0 * span))

    def _build_state(self) -> None:
        sc, d, n = self.scene, self.device, self.capacity
        pos = np.zeros((n, 3))
        vel = np.zeros((n, 3))
        omega = np.zeros((n, 3))
        quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        quat[: sc.n_initial] = sc.orientations
        active = np.zeros(n, np.int32)
        pos[: sc.n_initial] = sc.positions
        vel[: sc.n_initial] = sc.velocities
        omega[: sc.n_initial] = sc.angular_velocities
        active[: sc.n_initial] = 1
        self.pos = wp.array(pos, dtype=Vec3, device=d)
        self.vel = wp.array(vel, dtype=Vec3, device=d)
        self.omega = wp.array(omega, dtype=Vec3, device=d)
        self.vel_pred = wp.array(vel, dtype=Vec3, device=d)
        self.omega_pred = wp.array(omega, dtype=Vec3, device=d)
        self.quat = wp.array(quat, dtype=Quat, device=d)
        self.active = wp.array(active, dtype=wp.int32, device=d)
        self.x_ref = wp.zeros(n, dtype=Vec3, device=d)
        self.force = wp.zeros(n, dtype=Vec3, device=d)
        self.torque = wp.zeros(n, dtype=Vec3, device=d)
        self.inserted = [0 for _ in sc.inlets]
        self._inlet_rng = [np.random.default_rng([self.seed, int(i.seed), k, 1]) for k, i in enumerate(sc.inlets)]
        self._insert_every = max(1, int(round(1.0e-3 / self.dt)))

    # ---- properties ----------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.step_count * self.dt

    @property
    def n_active(self) -> int:
        return int(self.scene.n_initial + sum(self.inserted))

    # ---- the step ------------------------------------------------------------------------------------------
    def _sort_due(self) -> bool:
        return self.sort_every > 0 and (self._last_sort_step is None
                                        or self.step_count - self._last_sort_step >= self.sort_every)

    def _model_arrays(self) -> list[tuple[str, np.ndarray, type]]:
        """The per-particle model arrays on the device, with their id-ordered host originals."""
        out = [("radius", self.np_radius, Real), ("mass", self.np_mass, Real), ("inv_mass", 1.0 / self.np_mass, Real),
               ("inertia", self.np_inertia, Vec3), ("material", self.np_material, wp.int32)]
        if self.polyhedra:
            out += [("shape", self.np_shape, wp.int32), ("ref_area", self._np_ref_area, Real)]
        return out

    def _reorder(self) -> wp.array | None:
        """Store the active particles in order of their cell (memory locality for the contact kernel: up to 3x
        at 64k spheres inserted in random order), keeping the set of active slots (inlets fill their own
        reserved slots). Every per-slot array is permuted; returns ``src`` (new slot -> old slot) for the neighbour
        list's history carry-over, or None when the order is already right. Between steps only, at a rebuild."""
        order = self.nbr.cell_order(self.pos, self.active)
        slots = np.flatnonzero(self.active.numpy() != 0)
        src = np.arange(self.capacity, dtype=np.int32)
        src[slots] = order
        self._last_sort_step = self.step_count
        if np.array_equal(src[slots], slots):
            return None
        d = self.device
        src_wp = wp.array(src, dtype=wp.int32, device=d)
        for name in ("pos", "vel", "omega", "vel_pred", "omega_pred", "quat", "force", "torque", "wall_mask",
                     "slot_id"):
            a = getattr(self, name)
            tmp = wp.empty_like(a)
            wp.launch(gather_rows, dim=self.capacity, inputs=[a, src_wp, 1], outputs=[tmp], device=d)
            setattr(self, name, tmp)
        if self.nw:
            for name in ("wall_hist", "wall_rhist"):
                a = getattr(self, name)
                tmp = wp.empty_like(a)
                wp.launch(gather_rows, dim=self.capacity * self.nw, inputs=[a, src_wp, self.nw], outputs=[tmp],
                          device=d)
                setattr(self, name, tmp)
        self._slot_id_np = self._slot_id_np[src]
        self._set_model_arrays()
        return src_wp

    def _set_model_arrays(self) -> None:
        ids = self._slot_id_np
        for name, host, dtype in self._model_arrays():
            setattr(self, name, wp.array(np.ascontiguousarray(host[ids]), dtype=dtype, device=self.device))

    def _rebuild(self) -> None:
        src = self._reorder() if self._sort_due() else None
        wp.copy(self.x_ref, self.pos)
        self.nbr.build(self.pos, self.radius, self.active, src)
        wp.launch(near_walls, dim=self.capacity, inputs=[self.pos, self.radius, self.active, self.walls, self.reach_skin],
                  outputs=[self.wall_near], device=self.device)
        if self.pair_rec.flag.shape[0] < self.nbr.pair_capacity:
            self.pair_rec = _records(self.nbr.pair_capacity, self.device)
            self.pair_kind = wp.zeros(self.nbr.pair_capacity, dtype=wp.int8, device=self.device)
        self._needs_rebuild = False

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
        first = self._inlet_slots[k] + self.inserted[k]
        radii = self.np_radius[first: first + n_new]
        # existing particles that reach into the inlet box (a host read between steps, once per batch)
        n_act = self.capacity
        pos = self.pos.numpy()[:n_act]
        act = self.active.numpy()[:n_act].astype(bool)
        near = act & np.all((pos > lo - 2 * self.r_max) & (pos < hi + 2 * self.r_max), axis=1)
        n_near = int(np.count_nonzero(near))
        placed_p = np.empty((n_near + len(radii), 3))  # the particles in the way, then the ones placed here
        placed_r = np.empty(n_near + len(radii))
        placed_p[:n_near] = pos[near]
        placed_r[:n_near] = self.np_radius[self._slot_id_np[:n_act]][near]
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
                  outputs=[self.active, self.pos, self.vel, self.omega, self.vel_pred, self.omega_pred, self.quat],
                  device=d)
        self.inserted[k] += m
        self._needs_rebuild = True

    def _command(self, key, make):
        """The recorded command of ``key`` (4-11 us a launch instead of 24-79 us of argument packing on the CPU).
        ``make()`` returns ``(kernel, inputs, outputs)``. After ``self._cmds.clear()`` (a rebuild, an insertion, a
        checkpoint load: arrays may have been replaced) the arguments are made again and compared by
        ``_signature``; a command recorded on the same arrays is reused, else one is recorded. A flowing bed
        rebuilds its list every 10-25 steps, and re-recording with a new step graph each time cost 12 % of the
        demo slide box."""
        cmd = self._cmds.get(key)
        if cmd is None:
            kernel, inputs, outputs = make()
            # a rebuild swaps the list between two array sets: a command recorded on the same arrays before is
            # taken again (recording packs every argument; kept with the arrays, so their memory stays theirs)
            sig = (id(kernel), self.capacity, _signature(inputs), _signature(outputs))
            hit = _take_recent(self._cmd_cache.setdefault(key, []), lambda e: e[0] == sig, lambda: (
                sig, wp.launch(kernel, dim=self.capacity, inputs=inputs, outputs=outputs, device=self.device,
                               record_cmd=True), (kernel, inputs, outputs)))
            cmd = self._cmds[key] = hit[1]
        return cmd

    def _launch(self, key, make) -> None:
        self._command(key, make).launch()

    def _step_graph(self):
        """One plain step (contact forces without records, then the integrator) as a captured graph: replayed in
        well under a microsecond instead of two command launches (about 10 us each on the CPU: 5-10 % of a step
        at 1,000 spheres). The same kernels on the same arrays, so the same results to the bit."""
        g = self._cmds.get("step_graph")
        if g is None:
            cmds = [self._command(key, make) for key, make in self._force_launches(False)]
            cmds.append(self._command("integrate", self._integrate_launch))

            def capture():  # about 1 ms on the CPU: graphs of the same commands are kept
                with wp.ScopedCapture(device=self.device) as cap:
                    for cmd in cmds:
                        cmd.launch()
                return cmds, cap.graph

            hit = _take_recent(self._graphs, lambda e: len(e[0]) == len(cmds) and all(
                a is b for a, b in zip(e[0], cmds)), capture)
            g = self._cmds["step_graph"] = hit[1]
        return g

    def _advance(self) -> None:
        """One whole step without records: by the step graph when nothing has to happen on the host first (no
        insertion due, no list rebuild), else launch by launch."""
        if not self.use_step_graph or self._forces_done or self._needs_rebuild or self._insertion_step():
            self._compute_forces(False)
            self._integrate()
            return
        wp.capture_launch(self._step_graph())
        self._recorded = False
        self._after_integrate()

    def _force_launch(self, record: bool):
        if self.polyhedra:
            tables = self.params.tables
            return POLYHEDRON_CONTACTS[(self._small_shapes, self._cohesive, self._mixed)], [
                self.shape, self.shape_table, self.ref_area, self.radius, self.mass, self.inertia, self.material,
                len(self.scene.materials), tables["polyhedron-polyhedron"], tables["polyhedron-wall"],
                tables["sphere-sphere"], tables["sphere-polyhedron"], tables["sphere-wall"], self.walls,
                self.active, self.pos,
                self.quat, self.vel_pred, self.omega_pred, self.nbr.start, self.nbr.count, self.nbr.j, self.nbr.hist,
                self.nbr.rhist, self.wall_hist, self.wall_rhist, self.wall_mask, self.wall_near, self.dt,
                self._rolling, 1 if record else 0, self.pair_rec, self.wall_rec, self.pair_kind, self.wall_kind], [
                self.force, self.torque]
        return SPHERE_CONTACTS[(bool(record), bool(self._rolling), self._linear_pairs, self._cohesive)], [
            self.radius, self.mass, self.inertia, self.material, len(self.scene.materials),
            self.params.tables["sphere-sphere"], self.active, self.pos, self.vel_pred, self.omega_pred,
            self.nbr.start, self.nbr.count, self.nbr.j, self.nbr.hist, self.nbr.rhist, self.dt, self.pair_rec,
            self.params.touch], [self.force, self.torque]

    def _wall_launch(self, record: bool):
        """The sphere-wall kernel, a launch of its own: inside the pair kernel the wall loop slowed the pair loop
        by 30-40 % (settled beds of 1,000-8,000 spheres; ``tracdem.collide.spheres``)."""
        return SPHERE_WALL_CONTACTS[(bool(record), self._linear_walls, self._cohesive)], [
            self.radius, self.mass, self.inertia, self.material, len(self.scene.materials),
            self.params.tables["sphere-wall"], self.walls, self.active, self.pos, self.vel_pred, self.omega_pred,
            self.wall_hist, self.wall_rhist, self.wall_mask, self.wall_near, self.dt, self.wall_rec,
            self.params.touch], [self.force, self.torque]

    def _force_launches(self, record: bool) -> list:
        """(key, make) of the contact launches of a step, in order: the contact kernel, and for spheres with walls
        the sphere-wall kernel (polyhedra meet the walls in their own contact kernel)."""
        out = [(("forces", record), lambda: self._force_launch(record))]
        if self.nw and not self.polyhedra:
            out.append((("walls", record), lambda: self._wall_launch(record)))
        return out

    def _compute_forces(self, record: bool) -> None:
        if self._forces_done:
            return
        self._insert_due()
        if self._needs_rebuild:
            self._rebuild()
            self._cmds.clear()
        for key, make in self._force_launches(record):
            self._launch(key, make)
        self._forces_done = True
        self._recorded = record

    def _integrate_launch(self):
        return integrate_bodies, [
            self.inv_mass, self.inertia, self.active, self.gravity, self.dt, 0.5 * self.skin, self.max_speed,
            self.sanity_lo, self.sanity_hi, self.x_ref], [
            self.pos, self.vel, self.quat, self.omega, self.vel_pred, self.omega_pred, self.force, self.torque,
            self.flags]

    def _integrate(self) -> None:
        self._launch("integrate", self._integrate_launch)
        self._after_integrate()

    def _after_integrate(self) -> None:
        """The integrator's flags: blow-up (raises), list rebuild due; then the step count."""
        self._forces_done = False
        flags = self._flags_view if self.device.is_cpu else self.flags.numpy()
        if flags[1] != 0:
            particle = int(self._slot_id_np[int(flags[1]) - 1])
            reason = {1: "a NaN or infinite value", 2: f"a speed above {self.max_speed} m/s",
                      3: "a position far outside the domain"}.get(int(flags[2]), "an invalid state")
            last = self._last_frame_time
            raise SimulationBlowUp(
                f"blow-up at step {self.step_count} (t = {self.time:.6g} s): particle {particle} reached {reason}; "
                f"last good frame: {'none' if last is None else f't = {last:.6g} s'}",
                step=self.step_count, particle=particle, last_good_time=last)
        if flags[0] != 0:
            self._needs_rebuild = True
            self.flags.zero_()
        self.step_count += 1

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
        slots, ids = self._active_slots()
        quat = self.quat.numpy()[slots].copy()
        pf = ParticleFrame(
            id=ids, position=self.pos.numpy()[slots].copy(), velocity=self.vel.numpy()[slots].copy(),
            angular_velocity=self.omega.numpy()[slots].copy(), orientation=quat, radius=self.np_radius[ids].copy(),
            mass=self.np_mass[ids].copy(), material=self.np_material[ids].copy())
        contacts = self._contact_table()
        self.n_contacts = len(contacts)
        ke = 0.5 * float(np.sum(pf.mass * np.sum(pf.velocity**2, axis=1)))
        ke += self._rotational_energy(ids, quat, pf.angular_velocity)
        return Frame(step=self.step_count, time=self.time, particles=pf, contacts=contacts, kinetic_energy=ke)

    def by_id(self, name: str) -> np.ndarray:
        """A per-particle device array (``"pos"``, ``"vel"``, ``"omega"``, ``"quat"``, ``"active"``...) on the host,
        in particle-id order (the device arrays are in slot order; see ``sort_every``)."""
        a = getattr(self, name).numpy()
        out = np.empty_like(a)
        out[self._slot_id_np] = a
        return out

    def _active_slots(self) -> tuple[np.ndarray, np.ndarray]:
        """The active slots in order of particle id, and those ids."""
        slots = np.flatnonzero(self.active.numpy() != 0)
        ids = self._slot_id_np[slots]
        order = np.argsort(ids, kind="stable")
        return slots[order], ids[order].astype(np.int64)

    def _contact_table(self) -> ContactTable:
        start = self.nbr.start.numpy()
        count = self.nbr.count.numpy()
        total = int(start[-1] + count[-1])
        parts = []
        flag = self.pair_rec.flag.numpy()[:total].astype(bool)
        if total and flag.any():
            owner = np.repeat(np.arange(self.capacity), count)
            k = np.flatnonzero(flag)
            kind = self.pair_kind.numpy()[k] if self.polyhedra else np.zeros(k.size, np.int8)
            parts.append((self._slot_id_np[owner[k]], self._slot_id_np[self.nbr.j.numpy()[k]], kind, self.pair_rec, k))
        if self.nw:
            wflag = self.wall_rec.flag.numpy()[: self.capacity * self.nw].astype(bool)
            k = np.flatnonzero(wflag)
            if k.size:
                kind = self.wall_kind.numpy()[k] if self.polyhedra else np.ones(k.size, np.int8)
                parts.append((self._slot_id_np[k // self.nw], -1 - (k % self.nw).astype(np.int64), kind, self.wall_rec, k))
        if not parts:
            return ContactTable.empty()
        cat = lambda name: np.concatenate([getattr(rec, name).numpy()[k] for *_, rec, k in parts])  # noqa: E731
        i, j = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
        normal, force = cat("normal"), cat("force")
        # pairs from the smaller particle id to the larger, whatever the slots (reordering): swapping the two
        # reverses the normal and the force (on j from i)
        swap = j > -1
        swap[swap] = i[swap] > j[swap]
        if swap.any():
            i[swap], j[swap] = j[swap], i[swap].copy()
            normal[swap] *= -1.0
            force[swap] *= -1.0
        return ContactTable.from_force(
            i=i, j=j, kind=np.concatenate([p[2] for p in parts]), point=cat("point"), normal=normal,
            depth=cat("depth"), volume=cat("volume"), area=cat("area"), force=force)

    def _rotational_energy(self, ids: np.ndarray, quat: np.ndarray, omega: np.ndarray) -> float:
        """0.5 w_b . I w_b summed over ``ids`` (w_b the angular velocity in the body frame)."""
        from scipy.spatial.transform import Rotation

        if ids.size == 0:
            return 0.0
        w_b = Rotation.from_quat(quat).inv().apply(omega)
        return 0.5 * float(np.sum(self.np_inertia[ids] * w_b * w_b))

    def kinetic_energy(self) -> float:
        slots, ids = self._active_slots()
        v = self.vel.numpy()[slots]
        return 0.5 * float(np.sum(self.np_mass[ids] * np.sum(v * v, axis=1))) + self._rotational_energy(
            ids, self.quat.numpy()[slots], self.omega.numpy()[slots])

    # ---- checkpoints ---------------------------------------------------------------------------------------
    def checkpoint_arrays(self) -> tuple[dict[str, np.ndarray], dict]:
        if self._forces_done:
            raise RuntimeError("checkpoints are taken at the start of a step")
        arrays = {name: getattr(self, name).numpy().copy()
                  for name in ("pos", "vel", "omega", "vel_pred", "omega_pred", "quat", "active", "x_ref", "wall_hist", "wall_rhist",
                               "wall_mask", "wall_near", "flags", "slot_id")}
        arrays.update(self.nbr.state_arrays())
        attrs = {"step": int(self.step_count), "dt": float(self.dt), "seed": self.seed,
                 "needs_rebuild": bool(self._needs_rebuild), "inserted": json.dumps(self.inserted),
                 "inlet_rng": json.dumps([r.bit_generator.state for r in self._inlet_rng]),
                 "skin": self.skin, "max_speed": self.max_speed, "sort_every": self.sort_every,
                 "last_sort_step": -1 if self._last_sort_step is None else int(self._last_sort_step)}
        return arrays, attrs

    def save_checkpoint(self, path: Path) -> None:
        from tracdem.io.checkpoint import write_checkpoint

        arrays, attrs = self.checkpoint_arrays()
        write_checkpoint(Path(path), arrays, attrs)

    def load_checkpoint(self, path: Path) -> None:
        from tracdem.io.checkpoint import read_checkpoint

        arrays, attrs = read_checkpoint(Path(path))
        d = self.device
        for name, dtype in (("pos", Vec3), ("vel", Vec3), ("omega", Vec3), ("vel_pred", Vec3),
                            ("omega_pred", Vec3), ("quat", Quat), ("active", wp.int32),
                            ("x_ref", Vec3), ("wall_hist", Vec3), ("wall_rhist", Vec3), ("wall_mask", wp.int32), ("wall_near", wp.int32),
                            ("flags", wp.int32)):
            setattr(self, name, wp.array(arrays[name], dtype=dtype, device=d))
        slot_id = arrays.get("slot_id", np.arange(self.capacity, dtype=np.int32))
        self.slot_id = wp.array(slot_id, dtype=wp.int32, device=d)
        self._slot_id_np = np.asarray(slot_id, dtype=np.int64)
        self._set_model_arrays()
        last = int(attrs.get("last_sort_step", -1))
        self._last_sort_step = None if last < 0 else last
        self.nbr.load_state(arrays)
        if self.pair_rec.flag.shape[0] < self.nbr.pair_capacity:
            self.pair_rec = _records(self.nbr.pair_capacity, d)
            self.pair_kind = wp.zeros(self.nbr.pair_capacity, dtype=wp.int8, device=d)
        self._cmds.clear()
        self._flags_view = self.flags.numpy() if self.device.is_cpu else None
        self.step_count = int(attrs["step"])
        self.dt = float(attrs["dt"])
        self._needs_rebuild = bool(attrs["needs_rebuild"])
        self.inserted = list(json.loads(attrs["inserted"]))
        for rng, state in zip(self._inlet_rng, json.loads(attrs["inlet_rng"])):
            rng.bit_generator.state = state
        self._forces_done = False

    @classmethod
    def from_checkpoint(cls, out_dir: Path, *, device: str | None = None) -> "Simulation":
        """Rebuild the simulation of a results folder (its scenario.toml) and load its checkpoint."""
        from tracdem.io.checkpoint import read_checkpoint
        from tracdem.io.scenario import load_scenario

        out_dir = Path(out_dir)
        scenario = load_scenario(out_dir / "scenario.toml")
        _, attrs = read_checkpoint(out_dir / CHECKPOINT_NAME)
        sim = cls(scenario.scene, dt=float(attrs["dt"]), device=device or scenario.run.device, force_dt=True,
                  skin=float(attrs["skin"]), seed=int(attrs["seed"]), max_speed=float(attrs["max_speed"]),
                  sort_every=int(attrs["sort_every"]) if "sort_every" in attrs else None)
        sim.load_checkpoint(out_dir / CHECKPOINT_NAME)
        sim.scenario = scenario
        return sim

    # ---- running -------------------------------------------------------------------------------------------
    def _static_output(self) -> tuple[dict, dict]:
        static = {"radius": self.np_radius, "mass": self.np_mass, "material": self.np_material,
                  "wall_point": self._wall_np[0], "wall_normal": self._wall_np[1],
                  "material_density": np.array([m.density for m in self.scene.materials])}
        if self.polyhedra:
            verts = [np.asarray(sh.vertices, float) for sh in self.scene.shapes]
            static["particle_shape"] = self.np_shape
            static["shape_vertices"] = np.vstack(verts)
            static["shape_vertex_start"] = np.concatenate([[0], np.cumsum([v.shape[0] for v in verts])]).astype(np.int64)
            static["shape_volume"] = np.array([sh.volume for sh in self.scene.shapes])
        attrs = {"dt": self.dt, "device": str(self.device), "capacity": self.capacity, "n_walls": self.nw,
                 "materials": json.dumps([m.name for m in self.scene.materials]),
                 "walls": json.dumps([type(w).__name__.lower() + (f":{w.name}" if w.name else "")
                                      for w in self.scene.walls]),
                 "tracdem_version": __import__("tracdem").__version__}
        return static, attrs

    def wall_polygons(self) -> list[np.ndarray]:
        """Every wall as a polygon for pictures (infinite planes as squares spanning the domain)."""
        out = []
        c = 0.5 * (self.domain_lo + self.domain_hi)
        size = float(np.max(self.domain_hi - self.domain_lo))
        for w in self.scene.walls:
            if isinstance(w, Polygon):
                out.append(np.asarray(w.vertices, float))
                continue
            n = np.asarray(w.normal, float) / np.linalg.norm(w.normal)
            p = c - np.dot(c - np.asarray(w.point, float), n) * n
            a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
            a /= np.linalg.norm(a)
            b = np.cross(n, a)
            h = 0.5 * size
            out.append(np.array([p - h * a - h * b, p + h * a - h * b, p + h * a + h * b, p - h * a + h * b]))
        return out

    def run(self, until: float, *, out_dir: Path | str | None = None, output_interval: float | None = None,
            checkpoint_interval: float | None = None, vtk: bool = True, scenario_text: str | None = None,
            progress: Callable[[Progress], None] | None = None, resume: bool = False) -> None:
        """Advance to time ``until`` (s), writing frames every ``output_interval`` (s) and the final one.

        With ``out_dir``: ``results.h5``, the VTK series (``vtk``) and ``checkpoint.h5`` every
        ``checkpoint_interval`` (default: every frame). Ctrl-C or a blow-up closes the files, every finished frame
        stays readable, and the exception is re-raised.
        """
        steps_total = int(round(float(until) / self.dt))
        if output_interval is not None and not output_interval > 0:
            raise ScenarioError("simulation.output_interval", f"must be > 0, got {output_interval!r}")
        out_every = max(1, int(round(output_interval / self.dt))) if output_interval else max(1, steps_total)
        ckpt_every = max(1, int(round(checkpoint_interval / self.dt))) if checkpoint_interval else out_every
        writer = vtk_writer = None
        if out_dir is not None:
            from tracdem.io.results import ResultsWriter

            out_dir = Path(out_dir)
            out_dir.mkdir(parents=True, exist_ok=True)
            if scenario_text is not None and not (out_dir / "scenario.toml").exists():
                (out_dir / "scenario.toml").write_text(scenario_text)
            static, attrs = self._static_output()
            if scenario_text is not None:
                attrs["scenario_toml"] = scenario_text
            keep = (self.step_count - (0 if self._forces_done else 1)) if resume else None
            writer = ResultsWriter(out_dir / "results.h5", capacity=self.capacity, static=static, attrs=attrs,
                                   resume_after_step=keep, static_units=STATIC_UNITS)
            if vtk:
                from tracdem.io.vtk import VtkSeriesWriter

                vtk_writer = VtkSeriesWriter(out_dir, resume_after_step=keep,
                                             shapes=self.scene.shapes if self.polyhedra else None,
                                             particle_shape=self.np_shape if self.polyhedra else None)
                if not resume:
                    vtk_writer.write_walls(self.wall_polygons())
        t_wall0, steps0, last_report = _time.perf_counter(), self.step_count, 0.0
        first = True
        try:
            while True:
                s = self.step_count
                if writer is not None and s % ckpt_every == 0 and not self._forces_done and not (resume and first):
                    self.save_checkpoint(out_dir / CHECKPOINT_NAME)
                first = False
                record = writer is not None and (s % out_every == 0 or s >= steps_total)
                if not record and s < steps_total:
                    self._advance()
                elif not self._forces_done:
                    self._compute_forces(record)
                    if record:
                        fr = self.frame()
                        writer.write_frame(fr)
                        if vtk_writer is not None:
                            vtk_writer.write_frame(fr)
                        self._last_frame_time = fr.time
                if s >= steps_total:
                    break
                if record:
                    self._integrate()
                if progress is not None:
                    now = _time.perf_counter()
                    if now - last_report > 0.25 or self.step_count >= steps_total:
                        last_report = now
                        rate = (self.step_count - steps0) / max(now - t_wall0, 1e-9)
                        progress(Progress(self.time, steps_total * self.dt, self.step_count, rate, self.n_active,
                                          self.n_contacts))
        finally:
            if writer is not None:
                writer.close()
