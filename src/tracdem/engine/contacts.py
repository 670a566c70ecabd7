"""The contacts of a run: the neighbour list of particle pairs (with its tangential and rolling histories), the
per (particle, wall) histories and masks, and the per-contact output records.

Wall histories are kept per (particle slot, wall) row: ``wall_hist[i * n_walls + w]``; bit w of
``wall_mask[i]`` says that the slot holds a history, bit w of ``wall_near[i]`` (made at each list build) that
wall w is within reach. Records (``ContactRecords``: point, normal, depth, volume, area, force on j) are written
on record steps only and compacted on the host by ``table``; ``pair_kind``/``wall_kind`` hold the polyhedron
kernels' contact kinds (``tracdem.core.frame.CONTACT_KINDS``).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from tracdem.collide.neighbors import NeighborList
from tracdem.collide.spheres import ContactRecords
from tracdem.core.frame import ContactTable
from tracdem.core.types import Real, Vec3
from tracdem.engine.state import permute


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
    """The neighbour list, the wall contact histories and the output records (see the module docstring)."""

    #: the per (particle, wall) arrays: name -> (dtype, rows per particle: 1 or n_walls)
    WALL_ARRAYS = {"wall_hist": (Vec3, "walls"), "wall_rhist": (Vec3, "walls"), "wall_mask": (wp.int32, 1),
                   "wall_near": (wp.int32, 1)}

    def __init__(self, capacity: int, n_walls: int, domain_lo, domain_hi, r_max: float, reach_skin: float, device):
        """``reach_skin``: the list's skin plus the longest touch distance of a law beyond contact (m)."""
        self.capacity = int(capacity)
        self.n_walls = int(n_walls)
        self.device = device
        self.nbr = NeighborList(self.capacity, domain_lo, domain_hi, r_max, reach_skin, device)
        for name, (dtype, width) in self.WALL_ARRAYS.items():
            setattr(self, name, wp.zeros(max(1, self.capacity * self._width(width)), dtype=dtype, device=device))
        n_wall_rows = max(1, self.capacity * self.n_walls)
        self.wall_rec = records(n_wall_rows, device)
        self.wall_kind = wp.zeros(n_wall_rows, dtype=wp.int8, device=device)
        self.pair_rec = records(self.nbr.pair_capacity, device)
        self.pair_kind = wp.zeros(self.nbr.pair_capacity, dtype=wp.int8, device=device)

    def _width(self, width) -> int:
        return self.n_walls if width == "walls" else int(width)

    def fit_records(self) -> None:
        """Grow the pair records to the list's capacity (after a build that grew it; between steps)."""
        if self.pair_rec.flag.shape[0] < self.nbr.pair_capacity:
            self.pair_rec = records(self.nbr.pair_capacity, self.device)
            self.pair_kind = wp.zeros(self.nbr.pair_capacity, dtype=wp.int8, device=self.device)

    def reorder(self, src: wp.array) -> None:
        """Permute the per-particle wall rows with the particles (new slot s takes old slot ``src[s]``); the pair
        histories follow at the list build that comes next (``NeighborList.build(src=...)``); ``wall_near`` is
        made anew there."""
        self.wall_mask = permute(self.wall_mask, src)
        if self.n_walls:
            self.wall_hist = permute(self.wall_hist, src, self.n_walls)
            self.wall_rhist = permute(self.wall_rhist, src, self.n_walls)

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        out = {name: getattr(self, name).numpy().copy() for name in self.WALL_ARRAYS}
        out.update(self.nbr.state_arrays())
        return out

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        for name, (dtype, _) in self.WALL_ARRAYS.items():
            setattr(self, name, wp.array(arrays[name], dtype=dtype, device=self.device))
        self.nbr.load_state(arrays)
        self.fit_records()

    def table(self, slot_id: np.ndarray, kinds: bool) -> ContactTable:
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
        if nw:
            wflag = self.wall_rec.flag.numpy()[: self.capacity * nw].astype(bool)
            k = np.flatnonzero(wflag)
            if k.size:
                kind = self.wall_kind.numpy()[k] if kinds else np.ones(k.size, np.int8)
                parts.append((slot_id[k // nw], -1 - (k % nw).astype(np.int64), kind, self.wall_rec, k))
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
            depth=cat("depth"), volume=cat("volume"), area=cat("area"), force=force)
