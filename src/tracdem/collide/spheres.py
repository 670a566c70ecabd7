"""The sphere contact kernels: pair geometry -> contact law -> accumulation, one pass over the Verlet list, and
one pass over the walls.

Why fused: the pair-force pass is most of a DEM step (about 86 %: benchmarks/README.md, "Warp CPU measurements"),
and writing the geometry to memory only to read it back in a second kernel costs a pass over every contact. The
physics still lives in pure functions (``collide.geometry`` for the geometry, ``laws.spheres`` for the law); this
kernel only gathers, calls them and scatters. Data flows one way: the model and state are read, the history of
each contact is updated in place, forces and torques are accumulated into the state's accumulators.

``sphere_contacts``: one thread per particle i walks its row of the half list (j > i); i's sums are kept in
registers and added once, j's are added to (DIRECT, OWNED) or written to the pair's slot (SLOTS, CROSS: the
force modes, ``tracdem.engine.step.force_mode``). ``rolling == 0`` (no contact set has rolling resistance)
skips the rolling-history traffic; the ``linear`` variant (one material, linear law, no rolling resistance) calls
``linear_contact_law`` on the one parameter set without a lookup per pair.

``sphere_wall_contacts``: one thread per particle walks its rows of wall primitives (``tracdem.collide.walls``:
built with the list, sorted by primitive so that a patch's rows are consecutive), one contact per patch at its
closest point, the history on the patch's head row; a particle with no primitive in reach returns at once. A
moving wall's pose (``tracdem.walls.motion``) takes the particle into the wall's frame and its surface velocity
enters the relative velocity. Why a kernel of its own: the wall loop inside the pair kernel made the pair kernel
30-40 % slower at 1,000-8,000 settled spheres, of which a third or less are near a wall (measured on throwaway
copies, ns per particle: pairs alone 120 plus walls alone 20 at N = 1,000, 136 plus 12 at 8,000, against 182-188
and 190-203 fused); the pair loop compiles to faster code without the wall code in the same function.

When ``record == 1`` every contact of the step also writes its output record (point, normal, depth, volume, area,
force on j), which ``Simulation.frame()`` compacts on the host.

Wall records are per row (the head row of each patch in contact); ``wall_prim_out`` names the primitive.
"""

from __future__ import annotations

import warp as wp

from tracdem.collide.geometry import cap_volume, lens_volume
from tracdem.collide.walls import Walls, in_face, sphere_primitive
from tracdem.core.types import Real, Vec3
from tracdem.laws.cohesion import cohesion_attraction
from tracdem.laws.params import ContactParams
from tracdem.laws.spheres import linear_contact_law, sphere_contact_area, sphere_contact_law
from tracdem.walls.motion import Motions, from_wall, to_wall, wall_velocity




wp.set_module_options({"enable_backward": False})


@wp.struct
class ContactRecords:
    """Per-slot output records (pair slots, or particle * n_walls + wall for walls)."""

    flag: wp.array(dtype=wp.int32)
    point: wp.array(dtype=Vec3)
    normal: wp.array(dtype=Vec3)
    depth: wp.array(dtype=Real)
    volume: wp.array(dtype=Real)
    area: wp.array(dtype=Real)
    force: wp.array(dtype=Vec3)


@wp.func
def write_record(rec: ContactRecords, slot: int, point: Vec3, n: Vec3, d: Real, vol: Real, area: Real, f: Vec3):
    rec.flag[slot] = 1
    rec.point[slot] = point
    rec.normal[slot] = n
    rec.depth[slot] = d
    rec.volume[slot] = vol
    rec.area[slot] = area
    rec.force[slot] = f


@wp.func
def pair_params(pp: wp.array(dtype=ContactParams), p_same: ContactParams, n_materials: int, mat_i: int, mat_j: int):
    """The contact parameters of a pair of materials (``p_same``, loaded once per particle, when they are equal)."""
    p = p_same
    if mat_j != mat_i:
        p = pp[mat_i * n_materials + mat_j]
    return p


@wp.func
def min_moment(inertia: wp.array(dtype=Vec3), i: int):
    """The smallest principal moment of inertia of body i (kg m^2), the rolling-resistance regularisation's."""
    return wp.min(inertia[i][0], wp.min(inertia[i][1], inertia[i][2]))


@wp.func
def rolling_inertia(p: ContactParams, inertia: wp.array(dtype=Vec3), i_min: Real, j: int):
    """Effective moment of inertia ``I_i I_j / (I_i + I_j)`` of the rolling-resistance regularisation (kg m^2),
    from the smallest principal moments; zero (unused) without rolling resistance."""
    i_eff = Real(0.0)
    if p.mu_r > Real(0.0):
        ij = min_moment(inertia, j)
        i_eff = i_min * ij / (i_min + ij)
    return i_eff


#: how a pair kernel hands its forces on: DIRECT adds them to the sums (one CPU thread: a serial loop); SLOTS
#: writes every pair's force on j to its slot and i's row sums to ``own_f`` (the gather adds them: a GPU);
#: CROSS and OWNED are the two phases of a thread's particle range [offset, hi) on several CPU threads: CROSS
#: computes only the range's pairs whose j lies beyond it (their slots, and i's part in ``pair_ti``), OWNED the
#: pairs inside the range, adding to the sums as DIRECT does and taking the crossing pairs' parts from their slots.
#: DIRECT and OWNED are CPU modes: a Warp CPU launch runs its indices in order, one after the other, which makes
#: the order of their sums (rows of smaller i first); a GPU uses SLOTS
DIRECT, SLOTS, CROSS, OWNED = 0, 1, 2, 3


def _make_sphere_contacts(record_flag: bool, rolling_flag: bool, linear_flag: bool, cohesive_flag: bool,
                          mode: int):
    slots_flag = mode == SLOTS or mode == CROSS  # the pair's force on j goes to its slot
    @wp.kernel(module="unique")
    def sphere_contacts(
        # model
        radius: wp.array(dtype=Real),
        mass: wp.array(dtype=Real),
        inertia: wp.array(dtype=Vec3),
        material: wp.array(dtype=wp.int32),
        n_materials: int,
        pp: wp.array(dtype=ContactParams),
        # state
        active: wp.array(dtype=wp.int32),
        pos: wp.array(dtype=Vec3),
        vel_pred: wp.array(dtype=Vec3),
        omega_pred: wp.array(dtype=Vec3),
        # contacts
        pair_start: wp.array(dtype=wp.int32),
        pair_count: wp.array(dtype=wp.int32),
        pair_j: wp.array(dtype=wp.int32),
        pair_hist: wp.array(dtype=Vec3),
        pair_rhist: wp.array(dtype=Vec3),
        dt: Real,
        pair_rec: ContactRecords,
        touch: Real,
        # the forces' slots: per pair (force and torque on j), per particle (the sums over its own row)
        pair_f: wp.array(dtype=Vec3),
        pair_t: wp.array(dtype=Vec3),
        pair_on: wp.array(dtype=wp.int8),
        in_pos: wp.array(dtype=wp.int32),
        own_f: wp.array(dtype=Vec3),
        own_t: wp.array(dtype=Vec3),
        pair_ti: wp.array(dtype=Vec3),
        offset: int,
        hi: int,
        # DIRECT, OWNED: the sums, added to directly (a serial loop over the thread's range)
        force: wp.array(dtype=Vec3),
        torque: wp.array(dtype=Vec3),
    ):
        i = wp.tid() + offset
        if active[i] == 0:
            return
        zero = Real(0.0)
        xi = pos[i]
        vi = vel_pred[i]
        wi = omega_pred[i]
        ri = radius[i]
        mi = mass[i]
        ii = min_moment(inertia, i)
        mat_i = material[i]
        f_i = Vec3(zero, zero, zero)
        t_i = Vec3(zero, zero, zero)

        p_same = pp[mat_i * n_materials + mat_i]
        s0 = pair_start[i]
        for k in range(s0, s0 + pair_count[i]):
            j = pair_j[k]
            if wp.static(mode == CROSS):
                if j < hi:
                    continue  # inside the range: the OWNED phase's
            if wp.static(mode == OWNED):
                if j >= hi:  # beyond the range: computed by the CROSS phase, i's part taken from its slots
                    m_out = in_pos[k]
                    if pair_on[m_out] != wp.int8(0):
                        f_i = f_i - pair_f[m_out]
                        t_i = t_i - pair_ti[k]
                    continue
            dx = pos[j] - xi
            rj = radius[j]
            dist2 = wp.length_sq(dx)
            reach = ri + rj
            reach_t = reach
            if wp.static(cohesive_flag):
                reach_t = reach + touch  # a cohesive law may reach beyond contact
            if dist2 >= reach_t * reach_t or dist2 == zero:
                if wp.static(slots_flag):
                    pair_on[in_pos[k]] = wp.int8(0)
                pair_hist[k] = Vec3(zero, zero, zero)
                if wp.static(rolling_flag):
                    pair_rhist[k] = Vec3(zero, zero, zero)
                if wp.static(record_flag):
                    pair_rec.flag[k] = 0
                continue
            dist = wp.sqrt(dist2)
            inv_dist = Real(1.0) / dist
            n = dx * inv_dist
            d = reach - dist
            h_i = Real(0.5) * (dist2 + ri * ri - rj * rj) * inv_dist
            arm_i = h_i * n
            arm_j = arm_i - dx
            mj = mass[j]
            v_rel = (vel_pred[j] + wp.cross(omega_pred[j], arm_j)) - (vi + wp.cross(wi, arm_i))
            r_star = ri * rj / reach
            if wp.static(linear_flag):
                # one linear contact set, no rolling resistance: no parameter lookup, no rolling part
                f, h, fn_abs = linear_contact_law(p_same, d, n, v_rel, pair_hist[k], mi * mj / (mi + mj), dt)
                pair_hist[k] = h
                if wp.static(slots_flag):
                    m_in = in_pos[k]  # the pair's place in j's incoming list
                    pair_f[m_in] = f
                    pair_on[m_in] = wp.int8(1)
                    pair_t[m_in] = wp.cross(arm_j, f)
                else:
                    wp.atomic_add(force, j, f)
                    wp.atomic_add(torque, j, wp.cross(arm_j, f))
                t_ik = wp.cross(arm_i, f)  # the torque on i is minus this
                if wp.static(mode == CROSS):
                    pair_ti[k] = t_ik
                f_i = f_i - f
                t_i = t_i - t_ik
                if wp.static(record_flag):
                    write_record(pair_rec, k, xi + arm_i, n, d, lens_volume(ri, rj, dist),
                                 sphere_contact_area(p_same, h_i, ri, d, r_star), f)
            else:
                p = pair_params(pp, p_same, n_materials, mat_i, material[j])
                i_eff = rolling_inertia(p, inertia, ii, j)
                f = Vec3(zero, zero, zero)
                m_roll = Vec3(zero, zero, zero)
                h = Vec3(zero, zero, zero)
                hr = Vec3(zero, zero, zero)
                if wp.static(cohesive_flag):
                    if d > zero:  # within the touch distance, not yet overlapping: the attraction alone
                        f, m_roll, h, hr = sphere_contact_law(p, d, n, v_rel, omega_pred[j] - wi, pair_hist[k],
                                                              pair_rhist[k], mi * mj / (mi + mj), r_star, i_eff, dt)
                    f = f - cohesion_attraction(p, sphere_contact_area(p, h_i, ri, d, r_star), d) * n
                else:
                    f, m_roll, h, hr = sphere_contact_law(p, d, n, v_rel, omega_pred[j] - wi, pair_hist[k], pair_rhist[k],
                                                          mi * mj / (mi + mj), r_star, i_eff, dt)
                pair_hist[k] = h
                if wp.static(rolling_flag):
                    pair_rhist[k] = hr
                t_j = wp.cross(arm_j, f) + m_roll
                if wp.static(slots_flag):
                    m_in = in_pos[k]  # the pair's place in j's incoming list
                    pair_f[m_in] = f
                    pair_on[m_in] = wp.int8(1)
                    pair_t[m_in] = t_j
                else:
                    wp.atomic_add(force, j, f)
                    wp.atomic_add(torque, j, t_j)
                t_ik = wp.cross(arm_i, f) + m_roll  # the torque on i is minus this
                if wp.static(mode == CROSS):
                    pair_ti[k] = t_ik
                f_i = f_i - f
                t_i = t_i - t_ik
                if wp.static(record_flag):
                    write_record(pair_rec, k, xi + arm_i, n, d, lens_volume(ri, rj, dist),
                                 sphere_contact_area(p, h_i, ri, d, r_star), f)
        if wp.static(mode == SLOTS):
            own_f[i] = f_i
            own_t[i] = t_i
        if wp.static(mode == DIRECT or mode == OWNED):
            wp.atomic_add(force, i, f_i)
            wp.atomic_add(torque, i, t_i)

    return sphere_contacts


def _make_sphere_wall_contacts(record_flag: bool, linear_flag: bool, cohesive_flag: bool, slots_flag: bool):
    @wp.kernel(module="unique")
    def sphere_wall_contacts(
        # model
        radius: wp.array(dtype=Real),
        mass: wp.array(dtype=Real),
        inertia: wp.array(dtype=Vec3),
        material: wp.array(dtype=wp.int32),
        n_materials: int,
        pw: wp.array(dtype=ContactParams),
        walls: Walls,
        motion: Motions,
        # state
        active: wp.array(dtype=wp.int32),
        pos: wp.array(dtype=Vec3),
        vel_pred: wp.array(dtype=Vec3),
        omega_pred: wp.array(dtype=Vec3),
        # contacts
        wall_start: wp.array(dtype=wp.int32),
        wall_count: wp.array(dtype=wp.int32),
        wall_prim: wp.array(dtype=wp.int32),
        wall_patch: wp.array(dtype=wp.int32),
        wall_plane: wp.array(dtype=wp.vec4d),
        wall_hist: wp.array(dtype=Vec3),
        wall_rhist: wp.array(dtype=Vec3),
        dt: Real,
        wall_rec: ContactRecords,
        wall_prim_out: wp.array(dtype=wp.int32),
        touch: Real,
        # the slots of the walls' sums per particle (read by the gather when the particle has wall rows)
        wall_f: wp.array(dtype=Vec3),
        wall_t: wp.array(dtype=Vec3),
        offset: int,
        force: wp.array(dtype=Vec3),
        torque: wp.array(dtype=Vec3),
    ):
        i = wp.tid() + offset
        cnt = wall_count[i]
        if cnt == 0:
            return  # no primitive within reach: most particles of a bed
        if active[i] == 0:
            return
        zero = Real(0.0)
        zv = Vec3(zero, zero, zero)
        xi = pos[i]
        vi = vel_pred[i]
        wi = omega_pred[i]
        ri = radius[i]
        mi = mass[i]
        ii = min_moment(inertia, i)
        f_i = zv
        t_i = zv
        mat_i = material[i]
        reach_t = ri
        if wp.static(cohesive_flag):
            reach_t = ri + touch  # a cohesive law may reach beyond contact
        k = wall_start[i]
        end = k + cnt
        while k < end:
            # one patch: its consecutive rows; the contact at its closest point whose feature counts
            head = k
            patch = wall_patch[k]
            w = walls.wall[wall_prim[k]]
            moving = motion.kind[w] != 0
            x = xi
            if moving:
                x = to_wall(motion, w, xi)
            best_s = Real(1.0e300)
            best_q = x
            best_n = zv
            best_p = int(-1)
            k0 = k
            # a patch of triangles: first the rows' plane distances alone (stored in the row, read in order).
            # If a triangle of the smallest has its closest point inside (the face region), that point is the
            # patch's closest: every other row's distance is at least its plane distance. Else (an edge, a
            # vertex) every row is examined.
            done = int(0)
            if walls.kind[wall_prim[k]] == 2:
                two = walls.two_sided[w]
                s_min = Real(1.0e300)
                while k < end:
                    if wall_patch[k] != patch:
                        break
                    pl = wall_plane[k]  # the rows' planes, in order: no triangle data read yet
                    sp = x[0] * pl[0] + x[1] * pl[1] + x[2] * pl[2] - pl[3]
                    if two != 0:
                        sp = wp.abs(sp)
                    if sp < s_min:
                        s_min = sp
                    if wp.static(record_flag):
                        wall_rec.flag[k] = 0
                    k += 1
                if s_min >= reach_t:
                    done = 1  # no triangle of the patch within reach
                else:
                    # the triangles whose planes tie with the nearest (a flat part of the patch, to the rounding
                    # of float32 STL coordinates: 1e-6 r): the first whose face region holds x is the contact
                    tie = s_min + Real(1.0e-6) * ri
                    for kk in range(k0, k):
                        pl = wall_plane[kk]
                        sp = x[0] * pl[0] + x[1] * pl[1] + x[2] * pl[2] - pl[3]
                        if two != 0:
                            sp = wp.abs(sp)
                        if sp <= tie:
                            pt = wall_prim[kk]
                            if in_face(walls, pt, x) == 1:
                                done = 1
                                nt = Vec3(pl[0], pl[1], pl[2])
                                sd = x[0] * pl[0] + x[1] * pl[1] + x[2] * pl[2] - pl[3]
                                best_s = sp
                                best_q = x - sd * nt
                                best_p = pt
                                best_n = -nt
                                if two != 0 and sd < zero:
                                    best_n = nt
                                break
            if done == 0:
                k = k0
                while k < end:
                    if wall_patch[k] != patch:
                        break
                    p = wall_prim[k]
                    q, s, n, counts = sphere_primitive(walls, p, x, reach_t)
                    if counts == 1 and s < best_s and wp.length_sq(n) > zero:
                        best_s = s
                        best_q = q
                        best_n = n
                        best_p = p
                    if wp.static(record_flag):
                        wall_rec.flag[k] = 0
                    k += 1
            d = ri - best_s
            d_t = d
            if wp.static(cohesive_flag):
                d_t = d + touch  # a cohesive law may reach beyond contact
            if best_p < 0 or d_t <= zero:
                wall_hist[head] = zv
                wall_rhist[head] = zv
                continue
            q = best_q
            n = best_n
            v_wall = zv
            w_wall = zv
            if moving:
                q = from_wall(motion, w, best_q)
                n = wp.quat_rotate(motion.rot[w], best_n)
                v_wall = wall_velocity(motion, w, q)
                w_wall = motion.omega[w]
            arm_i = q - xi
            v_rel = -(vi + wp.cross(wi, arm_i))
            if moving:
                v_rel = v_wall + v_rel
            pwp = pw[mat_i * (n_materials + 1) + walls.material[w] + 1]
            if wp.static(linear_flag):
                # linear wall contact set, no rolling resistance anywhere: no rolling part
                f, h, fn_abs = linear_contact_law(pwp, d, n, v_rel, wall_hist[head], mi, dt)
                wall_hist[head] = h
                f_i = f_i - f
                t_i = t_i - wp.cross(arm_i, f)
            else:
                f = zv
                m_roll = zv
                h = zv
                hr = zv
                if wp.static(cohesive_flag):
                    if d > zero:  # within the touch distance, not yet overlapping: the attraction alone
                        f, m_roll, h, hr = sphere_contact_law(pwp, d, n, v_rel, w_wall - wi, wall_hist[head],
                                                              wall_rhist[head], mi, ri, ii, dt)
                    f = f - cohesion_attraction(pwp, sphere_contact_area(pwp, best_s, ri, d, ri), d) * n
                else:
                    f, m_roll, h, hr = sphere_contact_law(pwp, d, n, v_rel, w_wall - wi, wall_hist[head],
                                                          wall_rhist[head], mi, ri, ii, dt)
                wall_hist[head] = h
                wall_rhist[head] = hr
                f_i = f_i - f
                t_i = t_i - wp.cross(arm_i, f) - m_roll
            if wp.static(record_flag):
                write_record(wall_rec, head, q, n, d, cap_volume(ri, d), sphere_contact_area(pwp, best_s, ri, d, ri),
                             f)
                wall_prim_out[head] = best_p

        if wp.static(slots_flag):
            wall_f[i] = f_i
            wall_t[i] = t_i
        else:
            wp.atomic_add(force, i, f_i)
            wp.atomic_add(torque, i, t_i)

    return sphere_wall_contacts


#: the compiled pair variants, keyed by (record, rolling, linear): the hot path carries no record or rolling
#: branches, and ``linear`` (one material, a linear particle-particle set, no rolling resistance anywhere) calls
#: ``linear_contact_law`` with the one parameter set for every pair (about a fifth of the pair loop's cost)
SPHERE_CONTACTS = {(r, o, lin, c, mode): _make_sphere_contacts(r, o, lin, c, mode) for r in (False, True)
                   for o in (False, True) for lin in (False, True) for c in (False, True)
                   for mode in (DIRECT, SLOTS, CROSS, OWNED) if not (o and lin) and not (lin and c)}

#: the compiled wall variants, keyed by (record, linear): ``linear`` (every particle-wall set linear, no rolling
#: resistance anywhere) calls ``linear_contact_law`` and keeps no rolling history
SPHERE_WALL_CONTACTS = {(r, lin, c, sl): _make_sphere_wall_contacts(r, lin, c, sl) for r in (False, True)
                        for lin in (False, True) for c in (False, True) for sl in (False, True)
                        if not (lin and c)}
