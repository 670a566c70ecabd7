"""The polyhedron contact kernel: overlap geometry -> contact law -> accumulation, one pass over the Verlet list.

Same structure as ``tracdem.collide.spheres`` (one thread per particle i, its half-list row, then the walls; i's
sums in registers, j's atomically). The geometry is ``tracdem.shapes.overlap``: computed in the body frame of i
(``rel_pos = R_i^T (x_j - x_i)``, ``rel_rot = q_i^* q_j``) and rotated back; the contact point is the overlap
centroid, the normal ``S / |S|`` (from i to j), the area ``|S|``, the depth ``V / A``. A plane wall is the solid
half-space behind it (``overlap_polyhedron_halfspace_moment_scratch``); a finite convex polygon is the solid right prism over it
(depth 4 R_max, built once at set-up as a shape of the ShapeTable, ``simulation._wall_prisms``) on the side away
from i's centroid (polygons are two-sided, as for spheres), and meets i through the pair routine
``overlap_polyhedra_moment_scratch``, so that a particle over the polygon's edge touches only the part inside the prism.

Mixed scenes (the ``mixed`` variant, spheres and polyhedra in one scene): the pair type is dispatched per pair on
the two shapes (``shape < 0``: a sphere). Two spheres take the sphere law as in ``tracdem.collide.spheres``; a
sphere and a polyhedron take the sphere law as against a wall, on the polyhedron's closest face, edge or vertex
(``tracdem.collide.sphere_polyhedron``): depth ``R - s`` (s the centre's signed distance to the surface), the
normal from the sphere centre towards that closest point, the contact point on the polyhedron's surface, the
area and the cap volume of the sphere-wall contact, the reduced mass of the two bodies; a sphere meets the walls
as in the sphere-wall kernel. Each pair type reads its own parameter table (``tracdem.laws.params``). Kinds:
0 sphere-sphere, 1 sphere-wall, 9 sphere-polyhedron.

Contact kinds (written only on record steps): from the number of vertices of each body inside the other or
within the contact's depth V / A of its surface (or of the wall's half-space): none -> edge-edge; one -> vertex-face; two -> edge-face; three or more ->
face-face (wall contacts: vertex-wall, edge-wall, face-wall). See ``tracdem.core.frame.CONTACT_KINDS``.
"""

from __future__ import annotations

import warp as wp

from tracdem.collide.spheres import ContactRecords, min_moment, pair_params, rolling_inertia, write_record
from tracdem.collide.walls import Walls, sphere_primitive
from tracdem.collide.geometry import cap_volume, lens_volume
from tracdem.collide.sphere_polyhedron import sphere_polyhedron_geometry
from tracdem.walls.motion import Motions, from_wall, to_wall, wall_velocity
from tracdem.laws.cohesion import cohesion_attraction
from tracdem.laws.spheres import sphere_contact_area, sphere_contact_law
from tracdem.core.types import Quat, Real, Vec3
from tracdem.laws.params import MODEL_ENERGY, ContactParams
from tracdem.laws.polyhedra import polyhedron_contact_law
from tracdem.shapes.overlap import (
    SCRATCH_REAL,
    SCRATCH_VEC3,
    SMALL_SCRATCH_REAL,
    SMALL_SCRATCH_VEC3,
    ShapeTable,
    overlap_polyhedra_moment_scratch,
    overlap_polyhedron_halfspace_moment_scratch,
    scratch_layout,
)

wp.set_module_options({"enable_backward": False, "max_unroll": 1})

KIND_FACE_FACE, KIND_EDGE_FACE, KIND_VERTEX_FACE, KIND_EDGE_EDGE = 2, 3, 4, 5
KIND_FACE_WALL, KIND_EDGE_WALL, KIND_VERTEX_WALL = 6, 7, 8
KIND_SPHERE_SPHERE, KIND_SPHERE_WALL, KIND_SPHERE_POLYHEDRON = 0, 1, 9
_MODEL_ENERGY = wp.constant(MODEL_ENERGY)


@wp.func
def vertices_inside(table: ShapeTable, s_a: int, s_b: int, rel_pos: Vec3, rel_rot: Quat, tol: Real):
    """How many vertices of shape b (at rel_pos / rel_rot in a's frame) lie inside shape a or within ``tol`` of
    its surface (the caller passes the contact's depth V / A: corners of flush faces, or of faces tilted by far
    less than the overlap is thick, count; vertices of a genuinely tilted face are much farther)."""
    n_in = int(0)
    eps = tol + Real(1.0e-9) * table.radius[s_a]
    v0 = table.vert_start[s_b]
    f0 = table.face_start[s_a]
    for k in range(table.vert_count[s_b]):
        x = rel_pos + wp.quat_rotate(rel_rot, table.verts[v0 + k])
        inside = int(1)
        for f in range(table.face_count[s_a]):
            if wp.dot(table.face_normal[f0 + f], x) > table.face_offset[f0 + f] + eps:
                inside = 0
                break
        n_in += inside
    return n_in


@wp.func
def pair_kind(n_inside: int):
    kind = KIND_FACE_FACE
    if n_inside == 0:
        kind = KIND_EDGE_EDGE
    elif n_inside == 1:
        kind = KIND_VERTEX_FACE
    elif n_inside == 2:
        kind = KIND_EDGE_FACE
    return kind


def _make_polyhedron_contacts(small_only: bool, cohesive_flag: bool, mixed_flag: bool):
    n_vec = SMALL_SCRATCH_VEC3 if small_only else SCRATCH_VEC3
    n_real = SMALL_SCRATCH_REAL if small_only else SCRATCH_REAL
    small = 1 if small_only else 0

    @wp.kernel(module="unique")
    def polyhedron_contacts(
        # model
        shape: wp.array(dtype=wp.int32),
        table: ShapeTable,
        ref_area: wp.array(dtype=Real),
        radius: wp.array(dtype=Real),
        mass: wp.array(dtype=Real),
        inertia: wp.array(dtype=Vec3),
        material: wp.array(dtype=wp.int32),
        n_materials: int,
        pp: wp.array(dtype=ContactParams),
        pw: wp.array(dtype=ContactParams),
        pp_ss: wp.array(dtype=ContactParams),
        pp_sp: wp.array(dtype=ContactParams),
        pw_s: wp.array(dtype=ContactParams),
        walls: Walls,
        motion: Motions,
        # state
        active: wp.array(dtype=wp.int32),
        pos: wp.array(dtype=Vec3),
        quat: wp.array(dtype=Quat),
        vel_pred: wp.array(dtype=Vec3),
        omega_pred: wp.array(dtype=Vec3),
        # contacts
        pair_start: wp.array(dtype=wp.int32),
        pair_count: wp.array(dtype=wp.int32),
        pair_j: wp.array(dtype=wp.int32),
        pair_hist: wp.array(dtype=Vec3),
        pair_rhist: wp.array(dtype=Vec3),
        wall_start: wp.array(dtype=wp.int32),
        wall_count: wp.array(dtype=wp.int32),
        wall_prim: wp.array(dtype=wp.int32),
        wall_hist: wp.array(dtype=Vec3),
        wall_rhist: wp.array(dtype=Vec3),
        dt: Real,
        rolling: int,
        record: int,
        pair_rec: ContactRecords,
        wall_rec: ContactRecords,
        pair_kind_out: wp.array(dtype=wp.int8),
        wall_kind_out: wp.array(dtype=wp.int8),
        wall_prim_out: wp.array(dtype=wp.int32),
        # the forces' slots: per pair (force and torque on j), per particle (its own row and walls)
        pair_f: wp.array(dtype=Vec3),
        pair_t: wp.array(dtype=Vec3),
        pair_on: wp.array(dtype=wp.int8),
        in_pos: wp.array(dtype=wp.int32),
        own_f: wp.array(dtype=Vec3),
        own_t: wp.array(dtype=Vec3),
        offset: int,
    ):
        i = wp.tid() + offset
        if active[i] == 0:
            return
        vb = wp.zeros(shape=wp.static(n_vec), dtype=Vec3)
        rb = wp.zeros(shape=wp.static(n_real), dtype=Real)
        lay = scratch_layout(wp.static(small))
        zero = Real(0.0)
        zv = Vec3(zero, zero, zero)
        xi = pos[i]
        qi = quat[i]
        qi_inv = wp.quat_inverse(qi)
        vi = vel_pred[i]
        wi = omega_pred[i]
        ri = radius[i]
        mi = mass[i]
        si = shape[i]
        ii = min_moment(inertia, i)
        mat_i = material[i]
        f_i = zv
        t_i = zv
        p_same = pp[mat_i * n_materials + mat_i]

        s0 = pair_start[i]
        for k in range(s0, s0 + pair_count[i]):
            j = pair_j[k]
            dx = pos[j] - xi
            rj = radius[j]
            reach = ri + rj
            if wp.static(mixed_flag):
                sj = shape[j]
                if si < 0 or sj < 0:
                    # a pair with a sphere: the sphere law, on the sphere's centre line (two spheres) or on the
                    # polyhedron's closest feature (tracdem.collide.sphere_polyhedron), as against a wall
                    touching = int(0)
                    n = zv
                    d = zero
                    arm_i = zv
                    area = zero
                    vol = zero
                    r_eff = zero
                    kind = KIND_SPHERE_SPHERE
                    p = pp_ss[0]
                    if si < 0 and sj < 0:
                        dist2 = wp.length_sq(dx)
                        if dist2 < reach * reach and dist2 > zero:
                            dist = wp.sqrt(dist2)
                            n = dx / dist
                            d = reach - dist
                            h_i = Real(0.5) * (dist2 + ri * ri - rj * rj) / dist
                            arm_i = h_i * n
                            r_eff = ri * rj / reach
                            p = pp_ss[mat_i * n_materials + material[j]]
                            area = sphere_contact_area(p, h_i, ri, d, r_eff)
                            vol = lens_volume(ri, rj, dist)
                            touching = 1
                    else:
                        sph = i
                        pol = j
                        if si >= 0:
                            sph = j
                            pol = i
                        r_s = radius[sph]
                        q_p = quat[pol]
                        c_b = wp.quat_rotate(wp.quat_inverse(q_p), pos[sph] - pos[pol])
                        q_b, dist_s, n_b, feature = sphere_polyhedron_geometry(table, shape[pol], c_b)
                        d = r_s - dist_s
                        if d > zero:
                            n = wp.quat_rotate(q_p, n_b)  # from the sphere towards the polyhedron
                            if sph == j:
                                n = -n
                            arm_i = pos[pol] + wp.quat_rotate(q_p, q_b) - xi
                            r_eff = r_s
                            p = pp_sp[material[sph] * n_materials + material[pol]]
                            area = sphere_contact_area(p, dist_s, r_s, d, r_s)
                            vol = cap_volume(r_s, d)
                            kind = KIND_SPHERE_POLYHEDRON
                            touching = 1
                    if touching == 0:
                        pair_on[in_pos[k]] = wp.int8(0)
                        pair_hist[k] = zv
                        if rolling == 1:
                            pair_rhist[k] = zv
                        if record == 1:
                            pair_rec.flag[k] = 0
                        continue
                    arm_j = arm_i - dx
                    mj = mass[j]
                    v_rel = (vel_pred[j] + wp.cross(omega_pred[j], arm_j)) - (vi + wp.cross(wi, arm_i))
                    i_eff = rolling_inertia(p, inertia, ii, j)
                    f, m_roll, h, hr = sphere_contact_law(p, d, n, v_rel, omega_pred[j] - wi, pair_hist[k],
                                                          pair_rhist[k], mi * mj / (mi + mj), r_eff, i_eff, dt)
                    if wp.static(cohesive_flag):
                        f = f - cohesion_attraction(p, area, d) * n
                    pair_hist[k] = h
                    if rolling == 1:
                        pair_rhist[k] = hr
                    m_in = in_pos[k]  # the pair's place in j's incoming list
                    pair_f[m_in] = f
                    pair_on[m_in] = wp.int8(1)
                    pair_t[m_in] = wp.cross(arm_j, f) + m_roll
                    f_i = f_i - f
                    t_i = t_i - wp.cross(arm_i, f) - m_roll
                    if record == 1:
                        write_record(pair_rec, k, xi + arm_i, n, d, vol, area, f)
                        pair_kind_out[k] = wp.int8(kind)
                    continue
            vol = zero
            c_b = zv
            s_b = zv
            g_b = zv
            rel = zv
            rel_rot = qi
            if wp.length_sq(dx) < reach * reach:
                rel = wp.quat_rotate(qi_inv, dx)
                rel_rot = qi_inv * quat[j]
                vol, c_b, s_b, g_b = overlap_polyhedra_moment_scratch(table, si, shape[j], rel, rel_rot, vb, rb, lay)
            area = wp.length(s_b)
            if vol <= zero or area <= zero:
                pair_on[in_pos[k]] = wp.int8(0)
                pair_hist[k] = zv
                if rolling == 1:
                    pair_rhist[k] = zv
                if record == 1:
                    pair_rec.flag[k] = 0
                continue
            n = wp.quat_rotate(qi, s_b / area)
            arm_i = wp.quat_rotate(qi, c_b)
            arm_j = arm_i - dx
            mj = mass[j]
            v_rel = (vel_pred[j] + wp.cross(omega_pred[j], arm_j)) - (vi + wp.cross(wi, arm_i))
            p = pair_params(pp, p_same, n_materials, mat_i, material[j])
            i_eff = rolling_inertia(p, inertia, ii, j)
            a_ref = wp.min(ref_area[i], ref_area[j])
            f, m_roll, h, hr = polyhedron_contact_law(p, vol, area, n, v_rel, omega_pred[j] - wi, pair_hist[k], pair_rhist[k],
                                                      mi * mj / (mi + mj), ri * rj / reach, i_eff, a_ref, dt)
            if wp.static(cohesive_flag):
                f = f - cohesion_attraction(p, area, vol / area) * n  # at the overlap centroid, with the rest
            pair_hist[k] = h
            if rolling == 1:
                pair_rhist[k] = hr
            f_arm = f  # the part of the force applied at the overlap centroid
            m_i = zv
            m_j = zv
            if p.model == _MODEL_ENERGY:
                w1 = p.k_n * vol / a_ref  # W'(V)
                f_arm = f - wp.quat_rotate(qi, w1 * s_b)
                m_i = wp.quat_rotate(qi, -w1 * g_b)
                m_j = wp.quat_rotate(qi, w1 * (g_b - wp.cross(rel, s_b)))
            m_in = in_pos[k]  # the pair's place in j's incoming list
            pair_f[m_in] = f
            pair_on[m_in] = wp.int8(1)
            pair_t[m_in] = wp.cross(arm_j, f_arm) + m_j + m_roll
            f_i = f_i - f
            t_i = t_i - wp.cross(arm_i, f_arm) + m_i - m_roll
            if record == 1:
                write_record(pair_rec, k, xi + arm_i, n, vol / area, vol, area, f)
                tol = vol / area
                n_in = vertices_inside(table, si, shape[j], rel, rel_rot, tol)
                qj_inv = wp.quat_inverse(rel_rot)
                n_in += vertices_inside(table, shape[j], si, wp.quat_rotate(qj_inv, -rel), qj_inv, tol)
                pair_kind_out[k] = wp.int8(pair_kind(n_in))

        k = wall_start[i]
        end = k + wall_count[i]
        while k < end:
            # one patch of one wall: its consecutive rows (tracdem.collide.walls)
            head = k
            patch = walls.patch[wall_prim[k]]
            w = walls.wall[wall_prim[k]]
            moving = motion.kind[w] != 0
            x = xi  # i's centroid and orientation in the wall's reference frame
            q_w = qi
            if moving:
                x = to_wall(motion, w, xi)
                q_w = wp.quat_inverse(motion.rot[w]) * qi
            if wp.static(mixed_flag):
                if si < 0:
                    # a sphere: the sphere-wall contact of tracdem.collide.spheres (closest point of the patch)
                    best_s = Real(1.0e300)
                    best_q = x
                    best_n = zv
                    best_p = int(-1)
                    while k < end:
                        pr = wall_prim[k]
                        if walls.patch[pr] != patch:
                            break
                        q_s, s_s, n_s, counts = sphere_primitive(walls, pr, x, ri)
                        if counts == 1 and s_s < best_s and wp.length_sq(n_s) > zero:
                            best_s = s_s
                            best_q = q_s
                            best_n = n_s
                            best_p = pr
                        if record == 1:
                            wall_rec.flag[k] = 0
                        k += 1
                    d_w = ri - best_s
                    if best_p < 0 or d_w <= zero:
                        wall_hist[head] = zv
                        wall_rhist[head] = zv
                        continue
                    q_c = best_q
                    n_w = best_n
                    v_w = zv
                    om_w = zv
                    if moving:
                        q_c = from_wall(motion, w, best_q)
                        n_w = wp.quat_rotate(motion.rot[w], best_n)
                        v_w = wall_velocity(motion, w, q_c)
                        om_w = motion.omega[w]
                    arm_w = q_c - xi
                    pws = pw_s[mat_i * (n_materials + 1) + walls.material[w] + 1]
                    f, m_roll, h, hr = sphere_contact_law(pws, d_w, n_w, v_w - (vi + wp.cross(wi, arm_w)), om_w - wi,
                                                          wall_hist[head], wall_rhist[head], mi, ri, ii, dt)
                    area_w = sphere_contact_area(pws, best_s, ri, d_w, ri)
                    if wp.static(cohesive_flag):
                        f = f - cohesion_attraction(pws, area_w, d_w) * n_w
                    wall_hist[head] = h
                    wall_rhist[head] = hr
                    f_i = f_i - f
                    t_i = t_i - wp.cross(arm_w, f) - m_roll
                    if record == 1:
                        write_record(wall_rec, head, q_c, n_w, d_w, cap_volume(ri, d_w), area_w, f)
                        wall_kind_out[head] = wp.int8(KIND_SPHERE_WALL)
                        wall_prim_out[head] = best_p
                    continue
            # a polyhedron: the overlaps with the solids of the patch's primitives, summed into one contact
            qw_inv = wp.quat_inverse(q_w)
            vol = zero
            vc_b = zv
            s_b = zv
            g_b = zv
            n_in = int(0)
            best_p = wall_prim[k]
            best_v = zero
            while k < end:
                pr = wall_prim[k]
                if walls.patch[pr] != patch:
                    break
                if record == 1:
                    wall_rec.flag[k] = 0
                k += 1
                nw = walls.normal[pr]
                off = wp.dot(nw, walls.point[pr] - x)
                if walls.kind[pr] == 2:
                    # a triangle's cell lies behind its plane: out of reach when i's centroid is a bounding
                    # radius in front of it (two-sided: on either side)
                    if -off >= ri or (walls.two_sided[w] != 0 and off >= ri):
                        continue
                v_p = zero
                c_p = zv
                s_p = zv
                g_p = zv
                ps = int(-1)
                rel = zv
                rel_rot = q_w
                nw_b = wp.quat_rotate(qw_inv, nw)
                if walls.kind[pr] == 0:
                    v_p, c_p, s_p, g_p = overlap_polyhedron_halfspace_moment_scratch(table, si, nw_b, off, vb, rb, lay)
                else:
                    # the solid behind the primitive; two-sided ones: the one on the side away from i's centroid
                    slot2 = 2 * pr
                    if off > zero and (walls.kind[pr] == 1 or walls.two_sided[w] != 0):
                        slot2 = 2 * pr + 1
                    ps = walls.prism_shape[slot2]
                    if ps < 0:
                        continue
                    rel = wp.quat_rotate(qw_inv, walls.prism_pos[slot2] - x)
                    rel_rot = qw_inv * walls.prism_quat[slot2]
                    v_p, c_p, s_p, g_p = overlap_polyhedra_moment_scratch(table, si, ps, rel, rel_rot, vb, rb, lay)
                if v_p <= zero:
                    continue
                vol += v_p
                vc_b += v_p * c_p
                s_b += s_p
                g_b += g_p
                if v_p > best_v:
                    best_v = v_p
                    best_p = pr
                if record == 1:
                    a_p = wp.length(s_p)
                    tol = zero
                    if a_p > zero:
                        tol = v_p / a_p
                    if ps < 0:
                        v0 = table.vert_start[si]
                        for kk in range(table.vert_count[si]):
                            if wp.dot(nw_b, table.verts[v0 + kk]) < off + tol:
                                n_in += 1
                    else:  # i's vertices in the solid (or within the depth of its surface)
                        qj_inv = wp.quat_inverse(rel_rot)
                        n_in += vertices_inside(table, ps, si, wp.quat_rotate(qj_inv, -rel), qj_inv, tol)
            area = wp.length(s_b)
            if vol <= zero or area <= zero:
                wall_hist[head] = zv
                wall_rhist[head] = zv
                continue
            c_b = vc_b / vol
            n = wp.quat_rotate(qi, s_b / area)
            arm_i = wp.quat_rotate(qi, c_b)
            v_rel = -(vi + wp.cross(wi, arm_i))
            om_w = zv
            if moving:
                v_rel = wall_velocity(motion, w, xi + arm_i) + v_rel
                om_w = motion.omega[w]
            a_ref = ref_area[i]
            pwp = pw[mat_i * (n_materials + 1) + walls.material[w] + 1]
            f, m_roll, h, hr = polyhedron_contact_law(pwp, vol, area, n, v_rel, om_w - wi, wall_hist[head],
                                                      wall_rhist[head], mi, ri, ii, a_ref, dt)
            if wp.static(cohesive_flag):
                f = f - cohesion_attraction(pwp, area, vol / area) * n
            wall_hist[head] = h
            wall_rhist[head] = hr
            f_arm = f
            m_i = zv
            if pwp.model == _MODEL_ENERGY:
                w1 = pwp.k_n * vol / a_ref
                f_arm = f - wp.quat_rotate(qi, w1 * s_b)
                m_i = wp.quat_rotate(qi, -w1 * g_b)
            f_i = f_i - f
            t_i = t_i - wp.cross(arm_i, f_arm) + m_i - m_roll
            if record == 1:
                write_record(wall_rec, head, xi + arm_i, n, vol / area, vol, area, f)
                kind = KIND_FACE_WALL
                if n_in <= 1:
                    kind = KIND_VERTEX_WALL
                elif n_in == 2:
                    kind = KIND_EDGE_WALL
                wall_kind_out[head] = wp.int8(kind)
                wall_prim_out[head] = best_p

        own_f[i] = f_i
        own_t[i] = t_i

    return polyhedron_contacts


#: the compiled variants, keyed by ("every shape of the table is small" (the smaller scratch, zeroed once per
#: particle and reused over its pairs and walls), "a pair has a cohesion law", "the scene has spheres too": pairs
#: with a sphere take the sphere law, dispatched per pair on the two shapes)
POLYHEDRON_CONTACTS = {(small, c, mixed): _make_polyhedron_contacts(small, c, mixed) for small in (False, True)
                       for c in (False, True) for mixed in (False, True)}
