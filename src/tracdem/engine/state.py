"""The dynamic state of a run: per-particle device arrays that know their names, dtypes and roles.

Each entry of ``State.FIELDS`` says whether the array is permuted when the particles are reordered in memory
(``reorder``) and whether it is part of a checkpoint (``checkpoint``), so that reordering, checkpoints and resume
are one loop each. Arrays are in *slot* order; ``slot_id[s]`` is the particle id held by slot s (``by_id`` turns
an array back into id order). Velocities are half-step velocities (leapfrog); ``vel_pred``/``omega_pred`` the
integrator's predictions at the step's positions, which the contact laws read; ``x_ref`` the positions at the
last neighbour-list build; ``force``/``torque`` the contact sums, zeroed by the integrator; ``flags`` the
integrator's status (0: a list rebuild is due, 1: 1 + the slot of a blown-up particle, 2: why); ``clock`` the
step count on the device, which the integrator advances and the moving walls read.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import warp as wp

from tracdem.core.types import Quat, Vec3


@dataclass(frozen=True)
class Field:
    name: str
    dtype: type
    reorder: bool = True
    checkpoint: bool = True


@wp.kernel
def gather_rows(src_arr: wp.array(dtype=Any), src: wp.array(dtype=wp.int32), width: int, out: wp.array(dtype=Any)):
    """out[s * width + w] = src_arr[src[s] * width + w]: rows of ``width`` entries moved from slot src[s] to s."""
    t = wp.tid()
    s = t // width
    out[t] = src_arr[src[s] * width + t - s * width]


for _t in (Vec3, Quat, wp.int32):  # the concrete overloads, declared so that ahead-of-time builds include them
    wp.overload(gather_rows, {"src_arr": wp.array(dtype=_t), "out": wp.array(dtype=_t)})


def permute(a: wp.array, src: wp.array, width: int = 1) -> wp.array:
    """A new array whose row s (of ``width`` entries) is row ``src[s]`` of ``a``."""
    out = wp.empty_like(a)
    wp.launch(gather_rows, dim=src.shape[0] * width, inputs=[a, src, width], outputs=[out], device=a.device)
    return out


class State:
    """The per-particle arrays of a run (see the module docstring)."""

    FIELDS = (
        Field("pos", Vec3),
        Field("vel", Vec3),
        Field("omega", Vec3),
        Field("vel_pred", Vec3),
        Field("omega_pred", Vec3),
        Field("quat", Quat),
        Field("active", wp.int32, reorder=False),  # reordering keeps the set of active slots
        Field("x_ref", Vec3, reorder=False),  # set from pos at the list build that follows every reordering
        Field("force", Vec3, checkpoint=False),  # zeroed by the integrator: empty at the start of a step
        Field("torque", Vec3, checkpoint=False),
        Field("slot_id", wp.int32),
    )

    def __init__(self, capacity: int, device, *, positions: np.ndarray, velocities: np.ndarray,
                 angular_velocities: np.ndarray, orientations: np.ndarray):
        """``capacity`` slots; the first ``len(positions)`` hold the initial particles (active), the rest wait for
        the inlets."""
        n, n0 = int(capacity), positions.shape[0]
        self.capacity = n
        self.device = device
        host = {
            "pos": np.zeros((n, 3)), "vel": np.zeros((n, 3)), "omega": np.zeros((n, 3)),
            "quat": np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), "active": np.zeros(n, np.int32),
        }
        host["pos"][:n0] = positions
        host["vel"][:n0] = velocities
        host["omega"][:n0] = angular_velocities
        host["quat"][:n0] = orientations
        host["active"][:n0] = 1
        host["vel_pred"], host["omega_pred"] = host["vel"], host["omega"]
        host["slot_id"] = np.arange(n, dtype=np.int32)
        for f in self.FIELDS:
            a = host.get(f.name)
            setattr(self, f.name, wp.zeros(n, dtype=f.dtype, device=device) if a is None
                    else wp.array(a, dtype=f.dtype, device=device))
        self.slot_id_np = np.arange(n, dtype=np.int64)
        self.flags = wp.zeros(3, dtype=wp.int32, device=device)
        #: the step count on the device (the integrator advances it): moving walls take their time from it
        self.clock = wp.zeros(1, dtype=wp.int64, device=device)

    def fields(self, *, reorder: bool | None = None, checkpoint: bool | None = None):
        """The fields, optionally only those that are reordered / checkpointed."""
        return [f for f in self.FIELDS if (reorder is None or f.reorder == reorder)
                and (checkpoint is None or f.checkpoint == checkpoint)]

    def reorder(self, src: wp.array, src_np: np.ndarray) -> None:
        """Permute every reordered array: new slot s takes old slot ``src[s]`` (between steps)."""
        for f in self.fields(reorder=True):
            setattr(self, f.name, permute(getattr(self, f.name), src))
        self.slot_id_np = self.slot_id_np[src_np]

    def checkpoint_arrays(self) -> dict[str, np.ndarray]:
        out = {f.name: getattr(self, f.name).numpy().copy() for f in self.fields(checkpoint=True)}
        out["flags"] = self.flags.numpy().copy()
        return out

    def load(self, arrays: dict[str, np.ndarray]) -> None:
        """Set the checkpointed arrays from ``checkpoint_arrays()`` output (a checkpoint without ``slot_id``,
        written before reordering existed, holds the identity)."""
        for f in self.fields(checkpoint=True):
            a = arrays.get(f.name)
            if a is None and f.name == "slot_id":
                a = np.arange(self.capacity, dtype=np.int32)
            setattr(self, f.name, wp.array(a, dtype=f.dtype, device=self.device))
        self.flags = wp.array(arrays["flags"], dtype=wp.int32, device=self.device)
        self.slot_id_np = self.slot_id.numpy().astype(np.int64)

    def by_id(self, name: str) -> np.ndarray:
        """A per-particle array on the host in particle-id order."""
        a = getattr(self, name).numpy()
        out = np.empty_like(a)
        out[self.slot_id_np] = a
        return out

    def active_slots(self) -> tuple[np.ndarray, np.ndarray]:
        """The active slots in order of particle id, and those ids."""
        slots = np.flatnonzero(self.active.numpy() != 0)
        ids = self.slot_id_np[slots]
        order = np.argsort(ids, kind="stable")
        return slots[order], ids[order].astype(np.int64)
