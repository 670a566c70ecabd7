"""The sphere contact kernels: pair geometry -> contact law -> accumulation, one pass over the Verlet list, and
one pass over the walls.

Why fused: the pair-force pass is most of a DEM step (about 86 %: benchmarks/README.md, "Warp CPU measurements"),
and writing the geometry to memory only to read it back in a second kernel costs a pass over every contact. The
physics still lives in pure functions (``collide.geometry`` for the geometry, ``laws.spheres`` for the law); this
kernel only gathers, calls them and scatters. Data flows one way: the model and state are read, the history of
each contact is updated in place, forces and torques are accumulated into the state's accumulators.

``sphere_contacts``: one thread per particle i walks its row of the half list (j > i); i's sums are kept in
registers and added once, j's are added atomically. ``rolling == 0`` (no contact set has rolling resistance)
skips the rolling-history traffic; the ``linear`` variant (one material, linear law, no rolling resistance) calls
``linear_contact_law`` on the one parameter set without a lookup per pair.

``sphere_wall_contacts``: one thread per particle, every wall. Wall histories are kept per (particle, wall) slot;
a bit per wall in ``wall_mask[i]`` says which slots hold a history, and a second mask ``wall_near[i]``, made at
each list build, says which walls are within reach, so a particle far from every wall returns at once and the
loop over the walls stops after the last one in reach or with a history. Up to 32 walls for now. Why a kernel of its own: the wall loop inside the pair kernel made the pair kernel 30-40 % slower
at 1,000-8,000 settled spheres, of which a third or less are near a wall (measured on throwaway copies, ns per
particle: pairs alone 120 plus walls alone 20 at N = 1,000, 136 plus 12 at 8,000, against 182-188 and 190-203
fused); the pair loop compiles to faster code without the wall code in the same function.

When ``record == 1`` every contact of the step also writes its output record (point, normal, depth, volume, area,
force on j), which ``Simulation.frame()`` compacts on the host.

Wall codes: ``wall_type`` 0 = infinite plane (point, normal into the particles' side), 1 = convex polygon
(vertices ``wall_verts[wall_vstart : wall_vstart + wall_vcount]``, counter-clockwise about ``wall_normal``).
"""

from __future__ import annotations

import warp as wp

from tracdem.collide.geometry import cap_volume, closest_point_polygon, lens_volume
from tracdem.core.types import Quat, Real, Vec3
from tracdem.laws.cohesion import cohesion_attraction
from tracdem.laws.params import ContactParams
from tracdem.laws.spheres import linear_contact_law, sphere_contact_area, sphere_contact_law




wp.set_module_options({"enable_backward": False})


@wp.struct
class Walls:
    count: int
    kind: wp.array(dtype=wp.int32)
    point: wp.array(dtype=Vec3)
    normal: wp.array(dtype=Vec3)
    vstart: wp.array(dtype=wp.int32)
    vcount: wp.array(dtype=wp.int32)
    verts: wp.array(dtype=Vec3)
    # the wall's material (-1: none, a rigid wall): its column of the particle-wall parameter tables
    material: wp.array(dtype=wp.int32)
    # polyhedron scenes only (``tracdem.collide.polyhedra``): the solid prisms of the polygon walls, two per wall
    # (slot 2 w: behind the polygon, on -normal; 2 w + 1: in front), as shapes of the scene's ShapeTable with their
    # world poses; -1 for planes and in sphere scenes
    prism_shape: wp.array(dtype=wp.int32)
    prism_pos: wp.array(dtype=Vec3)
    prism_quat: wp.array(dtype=Quat)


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
def end_wall_contact(wall_hist: wp.array(dtype=Vec3), wall_rhist: wp.array(dtype=Vec3), rec: ContactRecords,
                     slot: int, had_history: int, record: int):
    """Wall row ``slot`` has no contact this step: its histories are zeroed (when it held one) and, on a record
    step, its record is cleared."""
    if had_history != 0:
        wall_hist[slot] = Vec3(Real(0.0), Real(0.0), Real(0.0))
        wall_rhist[slot] = Vec3(Real(0.0), Real(0.0), Real(0.0))
    if record == 1:
        rec.flag[slot] = 0


@wp.func
def pair_params(pp: wp.array(dtype=ContactParams), p_same: ContactParams, n_materials: int, mat_i: int, mat_j: int):
    """The contact parameters of a pair of materials (``p_same``, loaded once per particle, when they are equal)."""
    p = p_same
    if mat_j != mat_i:
        p = pp[mat_i * n_materials + mat_j]
    return p


@wp.func
def wall_params(pw: wp.array(dtype=ContactParams), n_materials: int, mat_i: int, walls: Walls, w: int):
    """The contact parameters of a particle of material ``mat_i`` against wall w (``tracdem.laws.params``)."""
    return pw[mat_i * (n_materials + 1) + walls.material[w] + 1]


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


@wp.func
def sphere_wall_geometry(walls: Walls, w: int, xi: Vec3):
    """Closest wall point q, distance s (signed for planes) and the normal n from the sphere into the wall."""
    zero = Real(0.0)
    nw = walls.normal[w]
    q = xi
    s = zero
    n = Vec3(zero, zero, zero)
    if walls.kind[w] == 0:
        s = wp.dot(xi - walls.point[w], nw)
        q = xi - s * nw
        n = -nw
    else:
        q = closest_point_polygon(xi, walls.point[w], nw, walls.verts, walls.vstart[w], walls.vcount[w])
        s = wp.length(xi - q)
        if s > zero:
            n = (q - xi) / s
    return q, s, n


@wp.kernel
def near_walls(
    pos: wp.array(dtype=Vec3),
    radius: wp.array(dtype=Real),
    active: wp.array(dtype=wp.int32),
    walls: Walls,
    skin: Real,
    wall_near: wp.array(dtype=wp.int32),
):
    """At each neighbour-list build: bit w of wall_near[i] is set when wall w lies within r_i + skin of particle i
    (while no particle moves more than skin / 2, no other wall can be touched before the next build)."""
    i = wp.tid()
    bits = int(0)
    if active[i] != 0:
        for w in range(walls.count):
            q, s, n = sphere_wall_geometry(walls, w, pos[i])
            if s < radius[i] + skin:
                bits = bits | (1 << w)
    wall_near[i] = bits


def _make_sphere_contacts(record_flag: bool, rolling_flag: bool, linear_flag: bool, cohesive_flag: bool):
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
        # accumulators
        force: wp.array(dtype=Vec3),
        torque: wp.array(dtype=Vec3),
    ):
        i = wp.tid()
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
            dx = pos[j] - xi
            rj = radius[j]
            dist2 = wp.length_sq(dx)
            reach = ri + rj
            reach_t = reach
            if wp.static(cohesive_flag):
                reach_t = reach + touch  # a cohesive law may reach beyond contact
            if dist2 >= reach_t * reach_t or dist2 == zero:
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
                wp.atomic_add(force, j, f)
                wp.atomic_add(torque, j, wp.cross(arm_j, f))
                f_i = f_i - f
                t_i = t_i - wp.cross(arm_i, f)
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
                wp.atomic_add(force, j, f)
                wp.atomic_add(torque, j, t_j)
                f_i = f_i - f
                t_i = t_i - wp.cross(arm_i, f) - m_roll
                if wp.static(record_flag):
                    write_record(pair_rec, k, xi + arm_i, n, d, lens_volume(ri, rj, dist),
                                 sphere_contact_area(p, h_i, ri, d, r_star), f)
        wp.atomic_add(force, i, f_i)
        wp.atomic_add(torque, i, t_i)

    return sphere_contacts


def _make_sphere_wall_contacts(record_flag: bool, linear_flag: bool, cohesive_flag: bool):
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
        # state
        active: wp.array(dtype=wp.int32),
        pos: wp.array(dtype=Vec3),
        vel_pred: wp.array(dtype=Vec3),
        omega_pred: wp.array(dtype=Vec3),
        # contacts
        wall_hist: wp.array(dtype=Vec3),
        wall_rhist: wp.array(dtype=Vec3),
        wall_mask: wp.array(dtype=wp.int32),
        wall_near: wp.array(dtype=wp.int32),
        dt: Real,
        wall_rec: ContactRecords,
        touch: Real,
        # accumulators
        force: wp.array(dtype=Vec3),
        torque: wp.array(dtype=Vec3),
    ):
        i = wp.tid()
        mask = wall_mask[i]
        near = wall_near[i]
        if wp.static(not record_flag):
            if (mask | near) == 0:
                return  # no wall within reach and no wall history: most particles of a bed
        if active[i] == 0:
            return
        zero = Real(0.0)
        xi = pos[i]
        vi = vel_pred[i]
        wi = omega_pred[i]
        ri = radius[i]
        mi = mass[i]
        ii = min_moment(inertia, i)
        f_i = Vec3(zero, zero, zero)
        t_i = Vec3(zero, zero, zero)
        mat_i = material[i]
        new_mask = int(0)
        todo = near | mask
        for w in range(walls.count):
            if wp.static(not record_flag):
                if (todo >> w) == 0:
                    break  # no wall from w on is in reach or holds a history (2-3 % of a settled bed's step)
            slot = i * walls.count + w
            if (near >> w) & 1 == 0:
                if wp.static(record_flag):
                    wall_rec.flag[slot] = 0
                continue
            q, s, n = sphere_wall_geometry(walls, w, xi)
            d = ri - s
            d_t = d
            if wp.static(cohesive_flag):
                d_t = d + touch  # a cohesive law may reach beyond contact
            if d_t <= zero or wp.length_sq(n) == zero:
                if (mask >> w) & 1 != 0:
                    wall_hist[slot] = Vec3(zero, zero, zero)
                    wall_rhist[slot] = Vec3(zero, zero, zero)
                if wp.static(record_flag):
                    wall_rec.flag[slot] = 0
                continue
            new_mask = new_mask | (1 << w)
            arm_i = q - xi
            v_rel = -(vi + wp.cross(wi, arm_i))
            pwp = wall_params(pw, n_materials, mat_i, walls, w)
            if wp.static(linear_flag):
                # linear wall contact set, no rolling resistance anywhere: no rolling part
                f, h, fn_abs = linear_contact_law(pwp, d, n, v_rel, wall_hist[slot], mi, dt)
                wall_hist[slot] = h
                f_i = f_i - f
                t_i = t_i - wp.cross(arm_i, f)
            else:
                f = Vec3(zero, zero, zero)
                m_roll = Vec3(zero, zero, zero)
                h = Vec3(zero, zero, zero)
                hr = Vec3(zero, zero, zero)
                if wp.static(cohesive_flag):
                    if d > zero:  # within the touch distance, not yet overlapping: the attraction alone
                        f, m_roll, h, hr = sphere_contact_law(pwp, d, n, v_rel, -wi, wall_hist[slot],
                                                              wall_rhist[slot], mi, ri, ii, dt)
                    f = f - cohesion_attraction(pwp, sphere_contact_area(pwp, s, ri, d, ri), d) * n
                else:
                    f, m_roll, h, hr = sphere_contact_law(pwp, d, n, v_rel, -wi, wall_hist[slot], wall_rhist[slot],
                                                          mi, ri, ii, dt)
                wall_hist[slot] = h
                wall_rhist[slot] = hr
                f_i = f_i - f
                t_i = t_i - wp.cross(arm_i, f) - m_roll
            if wp.static(record_flag):
                write_record(wall_rec, slot, q, n, d, cap_volume(ri, d), sphere_contact_area(pwp, s, ri, d, ri), f)

        if new_mask != mask:
            wall_mask[i] = new_mask
        if new_mask != 0:
            wp.atomic_add(force, i, f_i)
            wp.atomic_add(torque, i, t_i)

    return sphere_wall_contacts


#: the compiled pair variants, keyed by (record, rolling, linear): the hot path carries no record or rolling
#: branches, and ``linear`` (one material, a linear particle-particle set, no rolling resistance anywhere) calls
#: ``linear_contact_law`` with the one parameter set for every pair (about a fifth of the pair loop's cost)
SPHERE_CONTACTS = {(r, o, lin, c): _make_sphere_contacts(r, o, lin, c) for r in (False, True)
                   for o in (False, True) for lin in (False, True) for c in (False, True)
                   if not (o and lin) and not (lin and c)}

#: the compiled wall variants, keyed by (record, linear): ``linear`` (every particle-wall set linear, no rolling
#: resistance anywhere) calls ``linear_contact_law`` and keeps no rolling history
SPHERE_WALL_CONTACTS = {(r, lin, c): _make_sphere_wall_contacts(r, lin, c) for r in (False, True)
                        for lin in (False, True) for c in (False, True) if not (lin and c)}
