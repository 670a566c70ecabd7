"""Broad phase: a dense cell grid and a half Verlet list (CSR) with a skin; contact history carried over rebuilds.

Why written here rather than ``wp.HashGrid``: measured on this project's CPU (benchmarks/README.md, "Warp CPU
measurements"), a cell list written as plain Warp kernels (count with atomics, scan, scatter) builds the neighbour
list 2-3x faster than ``wp.HashGrid`` queries, and a Verlet list reused over many steps beats a per-step grid query
by 4-5x.

Build (cost linear in N):
1. each active particle gets a cell of a dense grid of side ``h = 2 r_max + skin`` over the domain box (cells
   outside the box are clamped to its border, which is 1-Lipschitz per axis, so no pair is missed: particles that
   leave the box only cost speed);
2. counting sort of particles by cell (atomic counts, exclusive scan, scatter);
3. per particle i, the 27 neighbouring cells give every j > i with ``|x_j - x_i| < r_i + r_j + skin``: counted,
   scanned into row starts, then filled; each new entry (i, j) copies the tangential history of the same pair from
   the previous list (linear search in i's old row, which holds a handful of entries), or starts from zero.
The list stays valid while no particle has moved more than ``skin / 2`` since the build: the integrator raises a
flag when one has, and the simulation rebuilds before the next step.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from tracdem.core.types import Real, Vec3


wp.set_module_options({"enable_backward": False})  # forward kernels only: faster compiles

@wp.func
def cell_index_1d(x: Real, lo: Real, inv_h: Real, n: int):
    c = wp.clamp((x - lo) * inv_h, Real(0.0), Real(n - 1))
    return int(c)


@wp.func
def cell_of(x: Vec3, lo: Vec3, inv_h: Real, dims: wp.vec3i):
    cx = cell_index_1d(x[0], lo[0], inv_h, dims[0])
    cy = cell_index_1d(x[1], lo[1], inv_h, dims[1])
    cz = cell_index_1d(x[2], lo[2], inv_h, dims[2])
    return wp.vec3i(cx, cy, cz)


@wp.kernel
def assign_cells(
    pos: wp.array(dtype=Vec3),
    active: wp.array(dtype=wp.int32),
    lo: Vec3,
    inv_h: Real,
    dims: wp.vec3i,
    particle_cell: wp.array(dtype=wp.int32),
    cell_count: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    if active[i] == 0:
        particle_cell[i] = -1
        return
    c = cell_of(pos[i], lo, inv_h, dims)
    flat = (c[2] * dims[1] + c[1]) * dims[0] + c[0]
    particle_cell[i] = flat
    wp.atomic_add(cell_count, flat, 1)


@wp.kernel
def scatter_cells(
    particle_cell: wp.array(dtype=wp.int32),
    cell_start: wp.array(dtype=wp.int32),
    cell_fill: wp.array(dtype=wp.int32),
    cell_particles: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    c = particle_cell[i]
    if c < 0:
        return
    slot = wp.atomic_add(cell_fill, c, 1)
    cell_particles[cell_start[c] + slot] = i


@wp.func
def sort_segment(a: wp.array(dtype=wp.int32), start: int, count: int):
    """Sort a[start : start + count] in increasing order in place (insertion sort: the segments here, a cell's
    particles, a particle's incoming pairs or wall rows, hold a handful of entries)."""
    for m in range(start + 1, start + count):
        v = a[m]
        b = m - 1
        while b >= start and a[b] > v:
            a[b + 1] = a[b]
            b -= 1
        a[b + 1] = v


@wp.kernel
def sort_cells(cell_start: wp.array(dtype=wp.int32), cell_count: wp.array(dtype=wp.int32),
               cell_particles: wp.array(dtype=wp.int32)):
    """Each cell's particles in increasing slot order (insertion sort; a cell holds a few): the scatter's atomics
    fill a cell in any order on a GPU, and the order of the pairs in a row, so the order of a particle's sums,
    must not depend on it (on the CPU the scatter is one serial launch: already in order)."""
    c = wp.tid()
    sort_segment(cell_particles, cell_start[c], cell_count[c])


@wp.kernel
def build_pairs(
    pos: wp.array(dtype=Vec3),
    radius: wp.array(dtype=Real),
    particle_cell: wp.array(dtype=wp.int32),
    cell_start: wp.array(dtype=wp.int32),
    cell_count: wp.array(dtype=wp.int32),
    cell_particles: wp.array(dtype=wp.int32),
    lo: Vec3,
    inv_h: Real,
    dims: wp.vec3i,
    skin: Real,
    fill: int,
    old_start: wp.array(dtype=wp.int32),
    old_count: wp.array(dtype=wp.int32),
    old_j: wp.array(dtype=wp.int32),
    old_hist: wp.array(dtype=Vec3),
    old_rhist: wp.array(dtype=Vec3),
    src: wp.array(dtype=wp.int32),
    pair_start: wp.array(dtype=wp.int32),
    pair_count: wp.array(dtype=wp.int32),
    pair_j: wp.array(dtype=wp.int32),
    pair_hist: wp.array(dtype=Vec3),
    pair_rhist: wp.array(dtype=Vec3),
    offset: int,
):
    """fill == 0: count the pairs (i, j > i) of each i into pair_count. fill == 1: write them at pair_start[i]
    (capacity was checked on the host) and carry the tangential history over from the old list.

    ``src[i]`` is the slot that particle i held when the old list was built (the identity, except right after
    ``Simulation`` reordered the particles by cell): the old entry of the pair sits in the row of the smaller old
    slot; where the order of the two flipped, its histories (j's tangential displacement relative to i, the
    rolling torque on j) change sign. Particle i = tid + offset (a thread's range)."""
    i = wp.tid() + offset
    if particle_cell[i] < 0:
        if fill == 0:
            pair_count[i] = 0
        return
    xi = pos[i]
    ri = radius[i]
    c = cell_of(xi, lo, inv_h, dims)
    n = int(0)
    base = int(0)
    if fill == 1:
        base = pair_start[i]
    oi = src[i]
    # the three cells x-1, x, x+1 of a row are consecutive in the cell-sorted array: one range of particles per
    # (dz, dy), in the same order as cell by cell (9 ranges instead of 27 cells: in a sparse flow most cells are
    # empty and their bookkeeping was most of the build)
    x0 = wp.max(c[0] - 1, 0)
    x1 = wp.min(c[0] + 1, dims[0] - 1)
    for dz in range(-1, 2):
        z = c[2] + dz
        if z >= 0 and z < dims[2]:
            for dy in range(-1, 2):
                y = c[1] + dy
                if y >= 0 and y < dims[1]:
                    row0 = (z * dims[1] + y) * dims[0]
                    s = cell_start[row0 + x0]
                    e = cell_start[row0 + x1] + cell_count[row0 + x1]
                    for k in range(s, e):
                        j = cell_particles[k]
                        if j > i:
                            reach = ri + radius[j] + skin
                            if wp.length_sq(pos[j] - xi) < reach * reach:
                                if fill == 1:
                                    slot = base + n
                                    pair_j[slot] = j
                                    h = Vec3(Real(0.0), Real(0.0), Real(0.0))
                                    hr = h
                                    oj = src[j]
                                    row = wp.min(oi, oj)
                                    other = wp.max(oi, oj)
                                    o0 = old_start[row]
                                    for m in range(o0, o0 + old_count[row]):
                                        if old_j[m] == other:
                                            h = old_hist[m]
                                            hr = old_rhist[m]
                                    if oj < oi:
                                        h = -h
                                        hr = -hr
                                    pair_hist[slot] = h
                                    pair_rhist[slot] = hr
                                n += 1
    if fill == 0:
        pair_count[i] = n


@wp.kernel
def count_incoming(pair_j: wp.array(dtype=wp.int32), n_pairs: int, in_count: wp.array(dtype=wp.int32)):
    """in_count[j] += 1 for every pair (i, j) of the list (atomics: one launch, never split over threads)."""
    k = wp.tid()
    if k < n_pairs:
        wp.atomic_add(in_count, pair_j[k], 1)


@wp.kernel
def fill_incoming(pair_j: wp.array(dtype=wp.int32), n_pairs: int, in_start: wp.array(dtype=wp.int32),
                  in_fill: wp.array(dtype=wp.int32), in_slot: wp.array(dtype=wp.int32)):
    """Each pair's slot k into the incoming list of its second body j (in any order; ``sort_incoming`` orders
    each list)."""
    k = wp.tid()
    if k < n_pairs:
        j = pair_j[k]
        in_slot[in_start[j] + wp.atomic_add(in_fill, j, 1)] = k


@wp.kernel
def sort_incoming(in_start: wp.array(dtype=wp.int32), in_count: wp.array(dtype=wp.int32),
                  in_slot: wp.array(dtype=wp.int32), offset: int):
    """Each particle's incoming pair slots in increasing order (insertion sort: a handful each): the order in
    which the gather sums them, the same for any thread count and on any device."""
    j = wp.tid() + offset
    sort_segment(in_slot, in_start[j], in_count[j])


@wp.kernel
def incoming_positions(in_slot: wp.array(dtype=wp.int32), n_pairs: int, in_pos: wp.array(dtype=wp.int32)):
    """in_pos[k]: the place of pair k in its second body's (sorted) incoming list."""
    a = wp.tid()
    if a < n_pairs:
        in_pos[in_slot[a]] = a


@wp.kernel
def total_pairs(pair_start: wp.array(dtype=wp.int32), pair_count: wp.array(dtype=wp.int32), n: int,
                total: wp.array(dtype=wp.int32)):
    total[0] = pair_start[n - 1] + pair_count[n - 1]


class NeighborList:
    """Owns the grid and the CSR pair list with its tangential history (double-buffered for the carry-over).

    Arrays (capacity N particles, P pair slots): ``start`` (N,) int32, ``count`` (N,) int32, ``j`` (P,) int32,
    ``hist`` (P,) vec3d (tangential displacement, m), ``rhist`` (P,) vec3d (rolling torque, N m). ``build()`` is called between steps, never inside one.
    """

    def __init__(self, capacity: int, lo: np.ndarray, hi: np.ndarray, r_max: float, skin: float, device,
                 pairs_per_particle: int = 8, max_cells: int | None = None):
        self.device = device
        self.n = int(capacity)
        self.skin = float(skin)
        h = 2.0 * float(r_max) + self.skin
        span = np.maximum(np.asarray(hi, float) - np.asarray(lo, float), h)
        max_cells = max_cells or max(64, 8 * self.n)
        # grow the cell size until the dense grid fits the cell budget
        while np.prod(np.ceil(span / h)) > max_cells:
            h *= 1.25
        self.h = h
        self.lo = wp.vec3d(*np.asarray(lo, float))
        self.dims = wp.vec3i(*[int(d) for d in np.maximum(np.ceil(span / h), 1)])
        n_cells = int(self.dims[0] * self.dims[1] * self.dims[2])
        z = lambda n, dt=wp.int32: wp.zeros(n, dtype=dt, device=device)  # noqa: E731
        self.particle_cell = z(self.n)
        self.cell_count = z(n_cells)
        self.cell_start = z(n_cells)
        self.cell_fill = z(n_cells)
        self.cell_particles = z(self.n)
        self.start = z(self.n)
        self.count = z(self.n)
        self.old_start = z(self.n)
        self.old_count = z(self.n)
        self.total = z(1)
        cap = max(16, pairs_per_particle * self.n)
        self.j = z(cap)
        self.old_j = z(cap)
        self.hist = wp.zeros(cap, dtype=Vec3, device=device)
        self.old_hist = wp.zeros(cap, dtype=Vec3, device=device)
        self.rhist = wp.zeros(cap, dtype=Vec3, device=device)
        self.old_rhist = wp.zeros(cap, dtype=Vec3, device=device)
        # the incoming lists: for each particle j, the slots k of the pairs (i, j) with i < j, in increasing k
        self.in_start = z(self.n)
        self.in_count = z(self.n)
        self.in_fill = z(self.n)
        self.in_slot = z(cap)
        self.in_pos = z(cap)
        self.total_pairs = 0
        self.builds = 0
        self.identity = wp.array(np.arange(self.n, dtype=np.int32), dtype=wp.int32, device=device)

    def cell_order(self, pos: wp.array, active: wp.array) -> np.ndarray:
        """The active particles ordered by cell of the grid (x fastest, then y, then z; by slot within a cell), on
        the host: the order in which ``Simulation`` stores them for memory locality."""
        self._bin(pos, active)
        n_act = int(np.count_nonzero(self.particle_cell.numpy() >= 0))
        return self.cell_particles.numpy()[:n_act].copy()  # by slot within each cell (``_bin``)

    def _bin(self, pos: wp.array, active: wp.array) -> None:
        """Steps 1-2 of the build: each active particle's cell, and the counting sort by cell."""
        self.cell_count.zero_()
        self.cell_fill.zero_()
        wp.launch(assign_cells, dim=self.n, inputs=[pos, active, self.lo, 1.0 / self.h, self.dims],
                  outputs=[self.particle_cell, self.cell_count], device=self.device)
        wp.utils.array_scan(self.cell_count, self.cell_start, inclusive=False)
        wp.launch(scatter_cells, dim=self.n, inputs=[self.particle_cell, self.cell_start, self.cell_fill],
                  outputs=[self.cell_particles], device=self.device)
        if not self.device.is_cpu:  # repeatable run to run: cells in slot order (see sort_cells)
            wp.launch(sort_cells, dim=self.cell_count.shape[0], inputs=[self.cell_start, self.cell_count],
                      outputs=[self.cell_particles], device=self.device)

    @property
    def pair_capacity(self) -> int:
        return int(self.j.shape[0])

    def build(self, pos: wp.array, radius: wp.array, active: wp.array, src: wp.array | None = None,
              pair_launch=None, sort_launch=None) -> int:
        """Rebuild from the current positions; returns the number of pairs in the list. ``src``: the old slot of
        each particle when they were reordered since the last build (see ``build_pairs``), else None."""
        d = self.device
        if src is None:
            src = self.identity
        # the current list becomes the old one (its history is carried over)
        self.start, self.old_start = self.old_start, self.start
        self.count, self.old_count = self.old_count, self.count
        self.j, self.old_j = self.old_j, self.j
        self.hist, self.old_hist = self.old_hist, self.hist
        self.rhist, self.old_rhist = self.old_rhist, self.rhist
        self._bin(pos, active)
        inv_h = 1.0 / self.h
        common = [pos, radius, self.particle_cell, self.cell_start, self.cell_count, self.cell_particles,
                  self.lo, inv_h, self.dims, self.skin]
        olds = [self.old_start, self.old_count, self.old_j, self.old_hist, self.old_rhist, src]
        def run_pairs(fill: int) -> None:
            args = common + [fill] + olds + [self.start, self.count, self.j, self.hist, self.rhist]
            if pair_launch is None:
                wp.launch(build_pairs, dim=self.n, inputs=args + [0], device=d)
            else:
                pair_launch(build_pairs, args)

        run_pairs(0)
        wp.utils.array_scan(self.count, self.start, inclusive=False)
        wp.launch(total_pairs, dim=1, inputs=[self.start, self.count, self.n], outputs=[self.total], device=d)
        total = int(self.total.numpy()[0])
        if total > self.pair_capacity:
            cap = int(total * 1.5) + 16
            self.j = wp.zeros(cap, dtype=wp.int32, device=d)
            self.hist = wp.zeros(cap, dtype=Vec3, device=d)
            self.rhist = wp.zeros(cap, dtype=Vec3, device=d)
        run_pairs(1)
        if self.old_j.shape[0] < self.j.shape[0]:
            self.old_j = wp.zeros(self.j.shape[0], dtype=wp.int32, device=d)
            self.old_hist = wp.zeros(self.j.shape[0], dtype=Vec3, device=d)
            self.old_rhist = wp.zeros(self.j.shape[0], dtype=Vec3, device=d)
        self.total_pairs = total
        self.build_incoming(sort_launch)
        self.builds += 1
        return total

    def build_incoming(self, sort_launch=None) -> None:
        """The incoming lists of the current list (``in_start``/``in_count``/``in_slot``), for the gather of the
        pairs' force slots; ``sort_launch(kernel, inputs)`` runs the per-particle sort (split over threads by
        the runner), else one launch."""
        d = self.device
        total = int(self.total_pairs)
        if self.in_slot.shape[0] < self.j.shape[0]:
            self.in_slot = wp.zeros(self.j.shape[0], dtype=wp.int32, device=d)
            self.in_pos = wp.zeros(self.j.shape[0], dtype=wp.int32, device=d)
        self.in_count.zero_()
        self.in_fill.zero_()
        dim = max(total, 1)
        wp.launch(count_incoming, dim=dim, inputs=[self.j, total], outputs=[self.in_count], device=d)
        wp.utils.array_scan(self.in_count, self.in_start, inclusive=False)
        wp.launch(fill_incoming, dim=dim, inputs=[self.j, total, self.in_start, self.in_fill],
                  outputs=[self.in_slot], device=d)
        inputs = [self.in_start, self.in_count, self.in_slot]
        if sort_launch is None:
            wp.launch(sort_incoming, dim=self.n, inputs=inputs + [0], device=d)
        else:
            sort_launch(sort_incoming, inputs)
        wp.launch(incoming_positions, dim=dim, inputs=[self.in_slot, total], outputs=[self.in_pos], device=d)

    # checkpointing: the list is part of the contact state (history), saved and restored exactly
    def state_arrays(self) -> dict[str, np.ndarray]:
        return {"nbr_start": self.start.numpy().copy(), "nbr_count": self.count.numpy().copy(),
                "nbr_j": self.j.numpy().copy(), "nbr_hist": self.hist.numpy().copy(),
                "nbr_rhist": self.rhist.numpy().copy()}

    def load_state(self, arrays: dict[str, np.ndarray]) -> None:
        d = self.device
        self.start = wp.array(arrays["nbr_start"], dtype=wp.int32, device=d)
        self.count = wp.array(arrays["nbr_count"], dtype=wp.int32, device=d)
        self.j = wp.array(arrays["nbr_j"], dtype=wp.int32, device=d)
        self.hist = wp.array(arrays["nbr_hist"], dtype=Vec3, device=d)
        self.rhist = wp.array(arrays["nbr_rhist"], dtype=Vec3, device=d)
        cap = self.j.shape[0]
        self.old_j = wp.zeros(cap, dtype=wp.int32, device=d)
        self.old_hist = wp.zeros(cap, dtype=Vec3, device=d)
        self.old_rhist = wp.zeros(cap, dtype=Vec3, device=d)
        start, count = arrays["nbr_start"], arrays["nbr_count"]
        self.total_pairs = int(start[-1] + count[-1]) if len(start) else 0
        self.build_incoming()
