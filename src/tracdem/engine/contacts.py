"""The contacts of a run: the neighbour list of particle pairs (with its tangential and rolling histories), the
list of (particle, wall primitive) rows with theirs (``tracdem.collide.walls.WallRows``), and the per-contact
output records.

Memory follows the contacts: pair rows and wall rows are CSR lists built with the list, with no rows for a
particle far from every wall and no limit on walls or triangles. Records (``ContactRecords``: point, normal,
depth, volume, area, force on j) are written on record steps only and compacted on the host by ``table``;
``pair_kind``/``wall_kind`` hold the polyhedron kernels' contact kinds (``tracdem.core.frame.CONTACT_KINDS``),
``wall_prim`` the primitive of each wall contact (a mesh's triangle).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from tracdem.collide.neighbors import NeighborList
from tracdem.collide.spheres import ContactRecords
from tracdem.collide.walls import WallRows
from tracdem.core.frame import ContactTable
from tracdem.core.types import Real, Vec3


def records(n: int, device) -> ContactRecords:
    r = ContactRecords()
    r.flag = wp.zeros(n, dtype=wp.int32, device=device)
    r.point = wp.zeros(n, dtype=Vec3, device=device)
    r.normal = wp.zeros(n, dtype=Vec3, device=device)
    r.depth = wp.zeros(n, dtype=Real, device=device)
    r.volume = wp.zeros(n, dtype=Real, device=device)
    r.area = wp.zeros(n, dtype=Real, device=device)
    r.force = wp.zeros(n, dtype=Vec3, device=device)
    return r


class Contacts:
    """The neighbour list, the wall rows and the output records (see the module docstring)."""

    def __init__(self, capacity: int, n_walls: int, domain_lo, domain_hi, r_max: float, reach_skin: float, device):
        """``reach_skin``: the list's skin plus the longest touch distance of a law beyond contact (m)."""
        self.capacity = int(capacity)
        self.n_walls = int(n_walls)
        self.device = device
        self.nbr = NeighborList(self.capacity, domain_lo, domain_hi, r_max, reach_skin, device)
        self.walls = WallRows(self.capacity, reach_skin, device)
        self.pair_rec = records(self.nbr.pair_capacity, device)
        self.pair_kind = wp.zeros(self.nbr.pair_capacity, dtype=wp.int8, device=device)
        self.wall_rec = records(self.walls.row_capacity, device)
        self.wall_kind = wp.zeros(self.walls.row_capacity, dtype=wp.int8, device=device)
        self.wall_prim = wp.zeros(self.walls.row_capacity, dtype=wp.int32, device=device)
        # the forces' slots (tracdem.collide.gather): per pair, and per particle for its own row and its walls
        z = lambda n: wp.zeros(max(1, n), dtype=Vec3, device=device)  # noqa: E731
        self.pair_f, self.pair_t = z(self.nbr.pair_capacity), z(self.nbr.pair_capacity)
        self.pair_on = wp.zeros(max(1, self.nbr.pair_capacity), dtype=wp.int8, device=device)
        self.pair_ti = z(self.nbr.pair_capacity)  # a crossing pair's torque part on i (threaded sphere steps)
        self.own_f, self.own_t = z(self.capacity), z(self.capacity)
        self.wall_f, self.wall_t = z(self.capacity), z(self.capacity)

    def fit_records(self) -> None:
        """Grow the records and the pairs' force slots to the lists' capacities (after a build that grew them; between steps)."""
        if self.pair_rec.flag.shape[0] < self.nbr.pair_capacity:
            self.pair_rec = records(self.nbr.pair_capacity, self.device)
            self.pair_kind = wp.zeros(self.nbr.pair_capacity, dtype=wp.int8, device=self.device)
        if self.pair_f.shape[0] < self.nbr.pair_capacity:
            self.pair_f = wp.zeros(self.nbr.pair_capacity, dtype=Vec3, device=self.device)
            self.pair_t = wp.zeros(self.nbr.pair_capacity, dtype=Vec3, device=self.device)
            self.pair_on = wp.zeros(self.nbr.pair_capacity, dtype=wp.int8, device=self.device)
            self.pair_ti = wp.zeros(self.nbr.pair_capacity, dtype=Vec3, device=self.device)
        if self.wall_rec.flag.shape[0] < self.walls.row_capacity:
            self.wall_rec = records(self.walls.row_capacity, self.device)
            self.wall_kind = wp.zeros(self.walls.row_capacity, dtype=wp.int8, device=self.device)
            self.wall_prim = wp.zeros(self.walls.row_capacity, dtype=wp.int32, device=self.device)

    def reorder(self, src: wp.array) -> None:
        """Nothing to permute here: the pair and wall histories follow the particles at the list build that comes
        next (``build(src=...)``)."""

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        out = dict(self.nbr.state_arrays())
        out.update(self.walls.state_arrays())
        return out

    def load(self, arrays: dict[str, np.ndarray], walls=None) -> None:
        """The lists and histories of a checkpoint (``walls``: the model's, for the rows' derived planes)."""
        self.nbr.load_state(arrays)
        if "wall_start" in arrays:
            self.walls.load_state(arrays, walls)
        self.fit_records()

    def wall_histories(self, slot_id: np.ndarray, prim_patch: np.ndarray) -> dict:
        """The wall contact histories on the host: {(particle id, patch): (tangential, rolling)}, from each patch's
        head row (``prim_patch``: the patch of each primitive, ``Model.wallset.prim_patch``)."""
        rows = self.walls
        n = rows.rows
        count = rows.count.numpy()
        owner = np.repeat(np.arange(self.capacity), count)[:n]
        prim = rows.prim.numpy()[:n]
        hist, rhist = rows.hist.numpy()[:n], rows.rhist.numpy()[:n]
        out = {}
        for k in range(n):
            key = (int(slot_id[owner[k]]), int(prim_patch[prim[k]]))
            if key not in out:
                out[key] = (hist[k], rhist[k])
        return out

    def table(self, slot_id: np.ndarray, kinds: bool, prim_wall: np.ndarray, prim_local: np.ndarray) -> ContactTable:
        """The contacts of the last record step in particle ids (``slot_id``: slot -> id), pairs from the smaller
        id to the larger; wall contacts have ``j = -1 - wall``. ``kinds``: the kernel wrote contact kinds (the
        polyhedron kernels); else sphere-sphere (0) and sphere-wall (1)."""
        nbr, nw = self.nbr, self.n_walls
        start = nbr.start.numpy()
        count = nbr.count.numpy()
        total = int(start[-1] + count[-1])
        parts = []
        flag = self.pair_rec.flag.numpy()[:total].astype(bool)
        if total and flag.any():
            owner = np.repeat(np.arange(self.capacity), count)
            k = np.flatnonzero(flag)
            kind = self.pair_kind.numpy()[k] if kinds else np.zeros(k.size, np.int8)
            parts.append((slot_id[owner[k]], slot_id[nbr.j.numpy()[k]], kind, self.pair_rec, k))
        tri = [np.full(parts[0][4].size, -1, np.int64)] if parts else []
        rows = self.walls
        if nw and rows.rows:
            wflag = self.wall_rec.flag.numpy()[: rows.rows].astype(bool)
            k = np.flatnonzero(wflag)
            if k.size:
                wcount = rows.count.numpy()
                owner = np.repeat(np.arange(self.capacity), wcount)
                prim = self.wall_prim.numpy()[k]
                kind = self.wall_kind.numpy()[k] if kinds else np.ones(k.size, np.int8)
                parts.append((slot_id[owner[k]], -1 - prim_wall[prim].astype(np.int64), kind, self.wall_rec, k))
                tri.append(prim_local[prim].astype(np.int64))
        if not parts:
            return ContactTable.empty()

        def cat(name: str) -> np.ndarray:
            return np.concatenate([getattr(rec, name).numpy()[k] for *_, rec, k in parts])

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
            depth=cat("depth"), volume=cat("volume"), area=cat("area"), force=force, triangle=np.concatenate(tri))
