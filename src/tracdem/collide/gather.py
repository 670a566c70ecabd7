"""The gather: each particle's force and torque as the sum of its slots, in a fixed order, without atomics.

The contact kernels write every pair's force and torque on its second body j to the pair's own slot, which sits
in j's incoming list (slot ``in_pos[k]`` of pair k: ``pair_f``, ``pair_t``; ``pair_on`` says whether the pair
touched this step, so that a pair out of contact costs one byte, not two zero vectors), each particle's sums over its own row of the half list to ``own_f[i]``/
``own_t[i]``, and (sphere scenes) each particle's wall sums to ``wall_f[i]``/``wall_t[i]``. Nothing is written
twice, so the contact kernels can run over disjoint ranges of particles from several threads, or on a GPU, with
no race. This pass then adds, for each particle,

    F_j = (sum over the pairs (i, j), i < j, in increasing slot k of pair_f[k]) + own_f[j] + wall_f[j]

(the incoming pairs are listed per particle in increasing k at each list build, ``NeighborList.build_incoming``,
so that the gather reads each particle's slots in order, one stretch of memory). The order of the sum is fixed by the list alone, so results are bitwise the same for any thread count, and run to run
on a GPU, where atomic adds are not. On one CPU thread it is the order in which the atomic adds of the earlier
kernels summed (the rows of smaller i first, then the particle's own row, then its walls): the same bits.
"""

from __future__ import annotations

import warp as wp

from tracdem.core.types import Real, Vec3

wp.set_module_options({"enable_backward": False})


@wp.func
def gathered(j: int, in_start: wp.array(dtype=wp.int32), in_count: wp.array(dtype=wp.int32),
             pair_f: wp.array(dtype=Vec3), pair_t: wp.array(dtype=Vec3), pair_on: wp.array(dtype=wp.int8),
             own_f: wp.array(dtype=Vec3), own_t: wp.array(dtype=Vec3), walls_apart: int,
             wall_count: wp.array(dtype=wp.int32), wall_f: wp.array(dtype=Vec3), wall_t: wp.array(dtype=Vec3)):
    """The force and torque (N, N m) of particle j from its slots, in the fixed order (the module docstring)."""
    zero = Real(0.0)
    f = Vec3(zero, zero, zero)
    t = Vec3(zero, zero, zero)
    a0 = in_start[j]
    for a in range(a0, a0 + in_count[j]):  # j's incoming list, read in order
        if pair_on[a] != wp.int8(0):
            f = f + pair_f[a]
            t = t + pair_t[a]
    f = f + own_f[j]
    t = t + own_t[j]
    if walls_apart != 0:
        if wall_count[j] > 0:
            f = f + wall_f[j]
            t = t + wall_t[j]
    return f, t


@wp.kernel
def gather_forces(
    active: wp.array(dtype=wp.int32),
    in_start: wp.array(dtype=wp.int32),
    in_count: wp.array(dtype=wp.int32),
    pair_f: wp.array(dtype=Vec3),
    pair_t: wp.array(dtype=Vec3),
    pair_on: wp.array(dtype=wp.int8),
    own_f: wp.array(dtype=Vec3),
    own_t: wp.array(dtype=Vec3),
    walls_apart: int,
    wall_count: wp.array(dtype=wp.int32),
    wall_f: wp.array(dtype=Vec3),
    wall_t: wp.array(dtype=Vec3),
    force: wp.array(dtype=Vec3),
    torque: wp.array(dtype=Vec3),
    offset: int,
):
    """force[j], torque[j] (N, N m) of particle j = tid + offset: its incoming pair slots in increasing order,
    then its own row's sums, then (``walls_apart``: a separate wall kernel wrote them) its walls' sums."""
    j = wp.tid() + offset
    if active[j] == 0:
        return
    f, t = gathered(j, in_start, in_count, pair_f, pair_t, pair_on, own_f, own_t, walls_apart, wall_count, wall_f,
                    wall_t)
    force[j] = f
    torque[j] = t


@wp.kernel
def gather_crossing(
    active: wp.array(dtype=wp.int32),
    pair_start: wp.array(dtype=wp.int32),
    in_start: wp.array(dtype=wp.int32),
    in_count: wp.array(dtype=wp.int32),
    in_slot: wp.array(dtype=wp.int32),
    pair_f: wp.array(dtype=Vec3),
    pair_t: wp.array(dtype=Vec3),
    pair_on: wp.array(dtype=wp.int8),
    force: wp.array(dtype=Vec3),
    torque: wp.array(dtype=Vec3),
    offset: int,
):
    """The sums of particle j = tid + offset, in a thread's range [offset, hi) of a threaded sphere step, started
    with its incoming pairs from the rows before the range (written to their slots by the CROSS phase of the
    earlier ranges: ``tracdem.collide.spheres``), in increasing slot order: the first terms of the fixed order,
    so that the OWNED phase, adding the range's own pairs to the sums as one thread does, ends with the same
    bits. The incoming list is sorted by slot and the rows are stored in particle order, so these pairs are the
    list's first entries, those with a slot below ``pair_start[offset]``."""
    j = wp.tid() + offset
    if active[j] == 0:
        return
    zero = Real(0.0)
    f = Vec3(zero, zero, zero)
    t = Vec3(zero, zero, zero)
    first = pair_start[offset]
    a0 = in_start[j]
    for a in range(a0, a0 + in_count[j]):
        if in_slot[a] >= first:
            break
        if pair_on[a] != wp.int8(0):
            f = f + pair_f[a]
            t = t + pair_t[a]
    force[j] = f
    torque[j] = t
