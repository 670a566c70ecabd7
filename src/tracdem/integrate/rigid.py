"""Time integration of translation and rotation: symplectic Euler / leapfrog (kick-drift), the scheme of
LIGGGHTS' ``fix nve/sphere`` written as one kernel.

Translation (second order in positions, symplectic for conservative forces):
    v_{n+1/2} = v_{n-1/2} + dt (F_n / m + g)
    x_{n+1}   = x_n + dt v_{n+1/2}
The stored velocity is the half-step velocity (it lags the positions by dt/2). Contact forces at x_n need the
velocity at t_n for their damping and friction terms; using the lagged v_{n-1/2} (as LIGGGHTS does) makes the
damping first order in dt (measured: restitution 0.092 for e = 0.1 at 66 steps per contact). The kernel therefore
also writes the second-order prediction ``v_pred = v_{n+1/2} + dt/2 a_n`` of v_{n+1} (and the same for omega),
which the contact kernel reads (what remains is the first-order error of the force jumps at first touch and at
separation, see integrate/timestep.py). Rotation, with the inertia tensor diagonal in the body
frame (principal axes) and the gyroscopic term:
    omega_b <- omega_b + dt I^-1 (tau_b - omega_b x (I omega_b))   (explicit Euler for the gyroscopic term,
                                                                      exact for spheres, whose term is zero)
    q_{n+1} = normalize(q_n + dt/2 (omega_{n+1/2}, 0) q_n)            (rotation by |omega| dt to O((omega dt)^3))

The kernel reads the forces and torques (summed by the gather, or added directly by the one-thread sphere
kernels, for which it zeroes them for the next step), raises ``flags[0]`` when a particle has
moved more than skin/2 since the neighbour list was built, and records in ``flags[1]`` (particle + 1) and
``flags[2]`` (1 NaN/inf, 2 speed above max_speed, 3 outside the domain's sanity box) the first sign of a blow-up.
"""

from __future__ import annotations

import warp as wp

from tracdem.collide.gather import gathered
from tracdem.core.types import Quat, Real, Vec3


wp.set_module_options({"enable_backward": False})  # forward kernels only: faster compiles

def _make_integrate(gather_flag: bool):
    @wp.kernel(module="unique")
    def integrate_bodies(
        inv_mass: wp.array(dtype=Real),
        inertia: wp.array(dtype=Vec3),
        active: wp.array(dtype=wp.int32),
        gravity: Vec3,
        dt: Real,
        half_skin: Real,
        max_speed: Real,
        box_lo: Vec3,
        box_hi: Vec3,
        x_ref: wp.array(dtype=Vec3),
        pos: wp.array(dtype=Vec3),
        vel: wp.array(dtype=Vec3),
        quat: wp.array(dtype=Quat),
        omega: wp.array(dtype=Vec3),
        vel_pred: wp.array(dtype=Vec3),
        omega_pred: wp.array(dtype=Vec3),
        force: wp.array(dtype=Vec3),
        torque: wp.array(dtype=Vec3),
        flags: wp.array(dtype=wp.int32),
        clock: wp.array(dtype=wp.int64),
        offset: int,
        # gather_flag: the force and torque from the contacts' slots (tracdem.collide.gather), here, not read back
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
    ):
        i = wp.tid() + offset
        if i == 0:
            clock[0] = clock[0] + wp.int64(1)  # the step count on the device (moving walls)
        if active[i] == 0:
            return
        zero = Real(0.0)
        f_i = force[i]
        t = torque[i]
        if wp.static(gather_flag):
            f_i, t = gathered(i, in_start, in_count, pair_f, pair_t, pair_on, own_f, own_t, walls_apart, wall_count,
                              wall_f, wall_t)
        acc = f_i * inv_mass[i] + gravity
        v = vel[i] + dt * acc
        x = pos[i] + dt * v
        q = quat[i]
        inert = inertia[i]
        w = omega[i]
        alpha = Vec3(zero, zero, zero)
        if inert[0] == inert[1] and inert[1] == inert[2]:
            # isotropic body (sphere): no gyroscopic term, no change of frame
            alpha = t / inert[0]
        else:
            w_b = wp.quat_rotate_inv(q, w)
            t_b = wp.quat_rotate_inv(q, t)
            alpha = wp.quat_rotate(q, wp.cw_div(t_b - wp.cross(w_b, wp.cw_mul(inert, w_b)), inert))
        w = w + dt * alpha
        # q <- normalize(q + dt/2 (w, 0) q): the rotation by |w| dt to O((|w| dt)^3), no trigonometry
        hw = Real(0.5) * dt * w
        q = wp.normalize(q + Quat(hw[0], hw[1], hw[2], zero) * q)
        vel[i] = v
        pos[i] = x
        omega[i] = w
        quat[i] = q
        force[i] = Vec3(zero, zero, zero)  # the accumulators of the one-thread contact kernels, empty for the next step
        torque[i] = Vec3(zero, zero, zero)
        vel_pred[i] = v + Real(0.5) * dt * acc
        omega_pred[i] = w + Real(0.5) * dt * alpha
        if wp.length_sq(x - x_ref[i]) > half_skin * half_skin:
            flags[0] = 1
        speed2 = wp.length_sq(v)
        # one finiteness test covers every component (a NaN or inf anywhere makes the sum non-finite)
        bad = int(0)
        if not wp.isfinite(x[0] + x[1] + x[2] + speed2 + wp.length_sq(w)):
            bad = 1
        elif speed2 > max_speed * max_speed:
            bad = 2
        elif wp.min(x - box_lo) < zero or wp.max(x - box_hi) > zero:
            bad = 3
        if bad != 0:
            wp.atomic_max(flags, 1, i + 1)
            flags[2] = bad

    return integrate_bodies


#: the integrator, and (True) the one that also gathers the contacts' force slots (a step split over threads:
#: one pass over the particles instead of two)
INTEGRATE = {g: _make_integrate(g) for g in (False, True)}
integrate_bodies = INTEGRATE[False]
