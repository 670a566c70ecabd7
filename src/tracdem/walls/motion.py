"""Prescribed wall motion: a wall's pose is an exact function of time, never integrated.

A wall is given in its reference position (the scenario's coordinates, at t = 0). At time t its points are

    x(t) = R(t) (X - c) + c + u(t)

with R(t) a rotation about the axis through ``c`` and u(t) a translation. Each motion gives R, u, the linear
velocity du/dt and the angular velocity omega at t; the velocity of the wall's material at a world point p is

    v_wall(p, t) = du/dt + omega x (p - c - u(t)),

which enters every contact's relative velocity. Because the pose is computed from t = step * dt each step
(``move_walls``, on the device; ``pose`` on the host for pictures and tests) and not accumulated, a rotating drum
keeps its vertices exactly on their circles to rounding after any number of steps.

Motions (``kind``): 0 static; 1 ``Linear`` (u = v t); 2 ``Rotation`` (R = rotation by omega t about the axis
through ``point``); 3 ``Sinusoid`` (u = A sin(2 pi f t + phase) - A sin(phase): it starts at the given position);
4 ``Table`` (u linear between the (t_k, u_k) of a time table, u_0 before the first time, the last after it: a gate
that opens at t = 1 s).

The list of wall contacts stays valid while no wall point has moved more than half the skin since the list was
built (``Motion.max_speed``: the host counts the steps from the bound, without a read-back).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import warp as wp

from tracdem.core.types import Quat, Real, Vec3

wp.set_module_options({"enable_backward": False})

STATIC, LINEAR, ROTATION, SINUSOID, TABLE = 0, 1, 2, 3, 4


class MotionError(ValueError):
    """A motion with bad parameters: ``field`` names the parameter."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


def _vec(v, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise MotionError(name, f"expected three finite numbers, got {v!r}")
    return a


@dataclass
class Linear:
    """Translation at a constant velocity ``velocity`` (m/s): u(t) = v t (a plane moving along itself is a
    conveyor belt's surface)."""

    velocity: Sequence[float]
    kind = LINEAR

    def validate(self, where: str) -> None:
        _vec(self.velocity, f"{where}.velocity")

    def max_speed(self, radius: float) -> float:
        return float(np.linalg.norm(self.velocity))


@dataclass
class Rotation:
    """Rotation at ``omega`` (rad/s, right-handed about ``axis``) about the axis through ``point`` (m): a drum."""

    point: Sequence[float]
    axis: Sequence[float]
    omega: float
    kind = ROTATION

    def validate(self, where: str) -> None:
        _vec(self.point, f"{where}.point")
        if np.linalg.norm(_vec(self.axis, f"{where}.axis")) == 0.0:
            raise MotionError(f"{where}.axis", "must not be zero")
        if not math.isfinite(float(self.omega)):
            raise MotionError(f"{where}.omega", f"must be a finite number of rad/s, got {self.omega!r}")

    def max_speed(self, radius: float) -> float:
        return abs(float(self.omega)) * radius


@dataclass
class Sinusoid:
    """Oscillation u(t) = A (sin(2 pi f t + phase) - sin(phase)): ``amplitude`` A (m, a vector), ``frequency`` f
    (Hz), ``phase`` (rad): a vibrating plate."""

    amplitude: Sequence[float]
    frequency: float
    phase: float = 0.0
    kind = SINUSOID

    def validate(self, where: str) -> None:
        _vec(self.amplitude, f"{where}.amplitude")
        if not (math.isfinite(float(self.frequency)) and float(self.frequency) > 0.0):
            raise MotionError(f"{where}.frequency", f"must be > 0 Hz, got {self.frequency!r}")
        if not math.isfinite(float(self.phase)):
            raise MotionError(f"{where}.phase", f"must be finite, got {self.phase!r}")

    def max_speed(self, radius: float) -> float:
        return float(np.linalg.norm(self.amplitude)) * 2.0 * math.pi * float(self.frequency)


@dataclass
class Table:
    """Piecewise-linear translation from a time table: ``times`` (s, increasing) and ``displacements`` (m, one
    vector per time); before the first time the first displacement, after the last the last."""

    times: Sequence[float]
    displacements: Sequence[Sequence[float]]
    kind = TABLE

    def validate(self, where: str) -> None:
        t = np.asarray(self.times, dtype=np.float64).reshape(-1)
        u = np.asarray(self.displacements, dtype=np.float64)
        if t.size < 1 or not np.all(np.isfinite(t)):
            raise MotionError(f"{where}.times", "expected one or more finite times (s)")
        if np.any(np.diff(t) <= 0.0):
            raise MotionError(f"{where}.times", f"must increase strictly, got {t.tolist()}")
        if u.shape != (t.size, 3) or not np.all(np.isfinite(u)):
            raise MotionError(f"{where}.displacements", f"expected {t.size} finite (x, y, z) displacements (one "
                                                        f"per time), got shape {u.shape}")

    def max_speed(self, radius: float, t0: float = -math.inf, t1: float = math.inf) -> float:
        """The largest speed (m/s), over the rows that overlap [t0, t1] (default: all)."""
        t = np.asarray(self.times, dtype=np.float64).reshape(-1)
        u = np.asarray(self.displacements, dtype=np.float64).reshape(-1, 3)
        if t.size < 2:
            return 0.0
        v = np.linalg.norm(np.diff(u, axis=0), axis=1) / np.diff(t)
        on = (t[1:] > t0) & (t[:-1] < t1)
        return float(np.max(v[on])) if np.any(on) else 0.0


Motion = Linear | Rotation | Sinusoid | Table

MOTIONS = {"linear": Linear, "rotation": Rotation, "sinusoid": Sinusoid, "table": Table}


def _axis_angle_quat(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    s = math.sin(0.5 * angle)
    return np.array([a[0] * s, a[1] * s, a[2] * s, math.cos(0.5 * angle)])


def pose(motion: Motion | None, t: float):
    """The pose of a wall at time t on the host: (R (3, 3), c (3,), u (3,)) with x = R (X - c) + c + u."""
    from scipy.spatial.transform import Rotation as _R

    eye, z = np.eye(3), np.zeros(3)
    if motion is None:
        return eye, z, z
    if isinstance(motion, Linear):
        return eye, z, np.asarray(motion.velocity, float) * t
    if isinstance(motion, Rotation):
        q = _axis_angle_quat(np.asarray(motion.axis, float), float(motion.omega) * t)
        return _R.from_quat(q).as_matrix(), np.asarray(motion.point, float), z
    if isinstance(motion, Sinusoid):
        a = np.asarray(motion.amplitude, float)
        ph = float(motion.phase)
        return eye, z, a * (math.sin(2.0 * math.pi * float(motion.frequency) * t + ph) - math.sin(ph))
    tt = np.asarray(motion.times, float).reshape(-1)
    u = np.asarray(motion.displacements, float).reshape(-1, 3)
    return eye, z, np.array([np.interp(t, tt, u[:, k]) for k in range(3)])


def transform(points: np.ndarray, motion: Motion | None, t: float) -> np.ndarray:
    """The world positions at time t of a wall's reference points (n, 3)."""
    r, c, u = pose(motion, t)
    return (np.asarray(points, float) - c) @ r.T + c + u


@wp.struct
class Motions:
    """Per wall: the motion (kind and parameters) and, written by ``move_walls`` each step, the pose."""

    kind: wp.array(dtype=wp.int32)
    vec: wp.array(dtype=Vec3)  # linear: velocity; sinusoid: amplitude
    point: wp.array(dtype=Vec3)  # rotation: a point of the axis
    axis: wp.array(dtype=Vec3)  # rotation: unit axis
    scalar: wp.array(dtype=wp.vec3d)  # rotation: (omega, -, -); sinusoid: (frequency, phase, -)
    table_start: wp.array(dtype=wp.int32)
    table_count: wp.array(dtype=wp.int32)
    table_t: wp.array(dtype=Real)
    table_u: wp.array(dtype=Vec3)
    # the pose at the step's time: x = rot (X - center0) + center0 + shift; the rigid velocity v + w x (p - center)
    rot: wp.array(dtype=Quat)
    center0: wp.array(dtype=Vec3)
    shift: wp.array(dtype=Vec3)
    vel: wp.array(dtype=Vec3)
    omega: wp.array(dtype=Vec3)


def motion_arrays(motions: list[Motion | None], device) -> Motions:
    """The device form of the walls' motions (one entry per wall), posed at t = 0."""
    n = max(1, len(motions))
    kind = np.zeros(n, np.int32)
    vec, point, axis, scalar = (np.zeros((n, 3)) for _ in range(4))
    t_start, t_count, tab_t, tab_u = np.zeros(n, np.int32), np.zeros(n, np.int32), [0.0], [np.zeros(3)]
    for w, m in enumerate(motions):
        if m is None:
            continue
        kind[w] = m.kind
        if isinstance(m, Linear):
            vec[w] = np.asarray(m.velocity, float)
        elif isinstance(m, Rotation):
            point[w] = np.asarray(m.point, float)
            a = np.asarray(m.axis, float)
            axis[w] = a / np.linalg.norm(a)
            scalar[w, 0] = float(m.omega)
        elif isinstance(m, Sinusoid):
            vec[w] = np.asarray(m.amplitude, float)
            scalar[w, :2] = (float(m.frequency), float(m.phase))
        else:
            t_start[w] = len(tab_t)
            t_count[w] = len(m.times)
            tab_t.extend(float(x) for x in m.times)
            tab_u.extend(np.asarray(m.displacements, float).reshape(-1, 3))
    out = Motions()
    arr = lambda a, dt: wp.array(np.asarray(a), dtype=dt, device=device)  # noqa: E731
    out.kind = arr(kind, wp.int32)
    out.vec, out.point, out.axis = arr(vec, Vec3), arr(point, Vec3), arr(axis, Vec3)
    out.scalar = arr(scalar, wp.vec3d)
    out.table_start, out.table_count = arr(t_start, wp.int32), arr(t_count, wp.int32)
    out.table_t, out.table_u = arr(np.asarray(tab_t, float), Real), arr(np.asarray(tab_u, float).reshape(-1, 3), Vec3)
    out.rot = arr(np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), Quat)
    out.center0 = arr(point.copy(), Vec3)
    out.shift = arr(np.zeros((n, 3)), Vec3)
    out.vel = arr(np.zeros((n, 3)), Vec3)
    out.omega = arr(np.zeros((n, 3)), Vec3)
    return out


@wp.kernel
def move_walls(motion: Motions, clock: wp.array(dtype=wp.int64), dt: Real):
    """The pose of wall w at t = clock * dt (the step whose forces come next): exact functions of time."""
    w = wp.tid()
    k = motion.kind[w]
    if k == 0:
        return
    zero = Real(0.0)
    t = Real(clock[0]) * dt
    zv = Vec3(zero, zero, zero)
    shift = zv
    vel = zv
    om = zv
    rot = Quat(zero, zero, zero, Real(1.0))
    if k == 1:
        vel = motion.vec[w]
        shift = vel * t
    elif k == 2:
        ax = motion.axis[w]
        ang = motion.scalar[w][0] * t
        rot = wp.quat_from_axis_angle(ax, ang)
        om = ax * motion.scalar[w][0]
    elif k == 3:
        tau = Real(6.283185307179586) * motion.scalar[w][0]
        ph = motion.scalar[w][1]
        shift = motion.vec[w] * (wp.sin(tau * t + ph) - wp.sin(ph))
        vel = motion.vec[w] * (tau * wp.cos(tau * t + ph))
    else:
        s0 = motion.table_start[w]
        n = motion.table_count[w]
        shift = motion.table_u[s0]
        if t >= motion.table_t[s0 + n - 1]:
            shift = motion.table_u[s0 + n - 1]
        elif t > motion.table_t[s0]:
            for a in range(s0, s0 + n - 1):
                ta = motion.table_t[a]
                tb = motion.table_t[a + 1]
                if t >= ta and t < tb:
                    f = (t - ta) / (tb - ta)
                    shift = motion.table_u[a] + f * (motion.table_u[a + 1] - motion.table_u[a])
                    vel = (motion.table_u[a + 1] - motion.table_u[a]) / (tb - ta)
    motion.rot[w] = rot
    motion.shift[w] = shift
    motion.vel[w] = vel
    motion.omega[w] = om


@wp.func
def to_wall(m: Motions, w: int, x: Vec3):
    """A world point in wall w's reference frame: X = R^T (x - c - u) + c."""
    c = m.center0[w]
    return wp.quat_rotate_inv(m.rot[w], x - c - m.shift[w]) + c


@wp.func
def from_wall(m: Motions, w: int, x: Vec3):
    """A point of wall w's reference frame in the world: x = R (X - c) + c + u."""
    c = m.center0[w]
    return wp.quat_rotate(m.rot[w], x - c) + c + m.shift[w]


@wp.func
def wall_velocity(m: Motions, w: int, p: Vec3):
    """The velocity (m/s) of wall w's material at the world point p: du/dt + omega x (p - c - u)."""
    return m.vel[w] + wp.cross(m.omega[w], p - m.center0[w] - m.shift[w])


@dataclass
class MotionSchedule:
    """On the host: after how many steps the walls may have moved half a skin since the last list build.

    ``speeds``: each wall's largest speed over the run (m/s); ``tables``: the walls with a time table, whose speed
    is taken over the window ahead only (a gate that moves for 0.1 s does not shorten the list's life for the rest
    of the run)."""

    speeds: list[float] = field(default_factory=list)
    tables: list = field(default_factory=list)

    def _speed(self, t0: float, t1: float) -> float:
        v = max(self.speeds, default=0.0)
        for m in self.tables:
            v = max(v, m.max_speed(0.0, t0, t1))
        return v

    def steps_valid(self, half_skin: float, dt: float, t: float = 0.0) -> int | None:
        """Steps from time t before a wall point may have moved ``half_skin`` (None: no wall moves)."""
        if max(self.speeds, default=0.0) <= 0.0 and not self.tables:
            return None
        def ok(m: int) -> bool:  # the walls stay within half a skin over m steps
            return self._speed(t, t + m * dt) * m * dt <= half_skin

        n = 1
        while n < 1 << 30 and ok(2 * n):  # the longest window (doubling, then halving the gap)
            n *= 2
        hi = 2 * n
        while hi - n > 1:
            mid = (n + hi) // 2
            n, hi = (mid, hi) if ok(mid) else (n, mid)
        return n
