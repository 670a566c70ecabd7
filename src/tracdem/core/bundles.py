"""The array bundles the step's kernels take (``wp.struct``), so that a kernel names its data by what it is
(``state.pos[i]``, ``bodies.mass[j]``, ``pairs.hist[k]``) and a launch passes four bundles instead of thirty arrays
that must match by position. Each bundle is made from the engine's objects at launch-recording time
(``tracdem.engine.step``): arrays that a rebuild or a reordering replaces make a new bundle, and so a new
recorded command.

- ``BodyArrays``: the model's per-particle arrays in slot order (``tracdem.engine.model.PARTICLE_ARRAYS``): radius
  (m), mass (kg), inverse mass (1/kg), principal moments (kg m^2), material index, shape index (-1: sphere),
  reference area of the energy law (m^2).
- ``StateArrays``: the state (``tracdem.engine.state``): active flag, position (m), half-step velocity (m/s) and
  angular velocity (rad/s), the integrator's predictions at the step's positions (what the contact laws read),
  orientation quaternion (x, y, z, w), position at the last list build, the force and torque sums (N, N m), and
  the integrator's status flags.
- ``PairList``: the half neighbour list in CSR form (row start and count per particle, partner j) with the
  tangential displacement (m) and rolling spring torque (N m) of each listed pair.
- ``WallRows``: per (particle, wall) row ``i * n_walls + w``: tangential and rolling histories; per particle the
  bit masks of walls with a history and of walls within reach.
"""

from __future__ import annotations

import warp as wp

from tracdem.core.types import Quat, Real, Vec3


@wp.struct
class BodyArrays:
    radius: wp.array(dtype=Real)
    mass: wp.array(dtype=Real)
    inv_mass: wp.array(dtype=Real)
    inertia: wp.array(dtype=Vec3)
    material: wp.array(dtype=wp.int32)
    shape: wp.array(dtype=wp.int32)
    ref_area: wp.array(dtype=Real)


@wp.struct
class StateArrays:
    active: wp.array(dtype=wp.int32)
    pos: wp.array(dtype=Vec3)
    vel: wp.array(dtype=Vec3)
    omega: wp.array(dtype=Vec3)
    vel_pred: wp.array(dtype=Vec3)
    omega_pred: wp.array(dtype=Vec3)
    quat: wp.array(dtype=Quat)
    x_ref: wp.array(dtype=Vec3)
    force: wp.array(dtype=Vec3)
    torque: wp.array(dtype=Vec3)
    flags: wp.array(dtype=wp.int32)


@wp.struct
class PairList:
    start: wp.array(dtype=wp.int32)
    count: wp.array(dtype=wp.int32)
    j: wp.array(dtype=wp.int32)
    hist: wp.array(dtype=Vec3)
    rhist: wp.array(dtype=Vec3)


@wp.struct
class WallRows:
    hist: wp.array(dtype=Vec3)
    rhist: wp.array(dtype=Vec3)
    mask: wp.array(dtype=wp.int32)
    near: wp.array(dtype=wp.int32)


def fill(bundle, source, names=None):
    """A bundle whose fields are the same-named attributes of ``source`` (``names`` maps a field to another
    attribute name)."""
    names = names or {}
    for field in bundle._cls.vars:
        setattr(bundle, field, getattr(source, names.get(field, field)))
    return bundle
