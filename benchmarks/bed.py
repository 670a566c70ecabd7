"""The benchmark case: a settled bed of equal spheres in an open box, shared by tracdem and LIGGGHTS.

Case (the issue's numbers): d = 14 mm, rho = 2000 kg/m^3, linear spring-dashpot k_n = 5000 N/m, k_t = 2500 N/m,
mu = 0.5, e = 0.5 (particle-particle and particle-wall), c_t = c_n / 2, dt = 1e-5 s, neighbour skin 1.4 mm,
gravity 9.81 m/s^2 along -y. The box has a square footprint [0, L] x [0, L] (x, z), a floor at y = 0 and an open
top; its five walls are infinite planes.

The bed is made deterministically: n_side = round(N^(1/3)) columns each way on a lattice of in-plane spacing
1.05 d (so L = 1.05 d n_side), layers 1.2 d apart, every centre jittered by up to +-0.02 d (numpy generator
seeded with N), and let fall under gravity in tracdem itself. Settling uses a larger step (4e-5 s, T_c / 32)
and more damping (e = 0.1) to save time; a last phase runs the benchmark's own parameters from rest with zero
tangential history, which is how both engines start the timed run, until the rms speed is below 1 mm/s (at
most 0.3 s, 0.1 s above N = 10,000; the bed still creeps at 1-2 mm/s rms then, having lost its tangential
history, and does so in both engines alike). Only the final positions are kept (``benchmarks/cache/bed_N.npz``); both engines start from them at rest.
The settled bed is about as deep as it is wide (about 0.75 L).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CACHE = HERE / "cache"

DIAMETER = 0.014  # m
RADIUS = 0.5 * DIAMETER
DENSITY = 2000.0  # kg/m^3
K_N = 5000.0  # N/m
K_T = 2500.0  # N/m
MU = 0.5
RESTITUTION = 0.5
DT = 1.0e-5  # s
SKIN = 0.0014  # m
GRAVITY = 9.81  # m/s^2, along -y

LATTICE_XZ = 1.05 * DIAMETER
LATTICE_Y = 1.2 * DIAMETER
JITTER = 0.02 * DIAMETER

SETTLE_DT = 4.0e-5
SETTLE_E = 0.1
SETTLED_RMS = 1.0e-3  # m/s
CACHE_VERSION = 1


def mass() -> float:
    return 4.0 / 3.0 * math.pi * RADIUS**3 * DENSITY


def zeta(e: float) -> float:
    le = math.log(e)
    return -le / math.sqrt(math.pi**2 + le * le)


def liggghts_gamman() -> tuple[float, float]:
    """LIGGGHTS ``gamman`` (1/s, multiplied by m_eff inside LIGGGHTS) of c_n = 2 zeta sqrt(k_n m_eff):
    gamman = 2 zeta sqrt(k_n / m_eff); particle-particle m_eff = m / 2, particle-wall m_eff = m."""
    m = mass()
    z = zeta(RESTITUTION)
    return 2.0 * z * math.sqrt(K_N / (0.5 * m)), 2.0 * z * math.sqrt(K_N / m)


def n_side(n: int) -> int:
    return max(1, int(round(n ** (1.0 / 3.0))))


def footprint(n: int) -> float:
    """Side L (m) of the square footprint."""
    return LATTICE_XZ * n_side(n)


def lattice(n: int) -> np.ndarray:
    """The jittered start lattice (n, 3), filled layer by layer from the floor up."""
    k = n_side(n)
    rng = np.random.default_rng(n)
    idx = np.arange(n)
    ix, iz, iy = idx % k, (idx // k) % k, idx // (k * k)
    pos = np.stack([(ix + 0.5) * LATTICE_XZ, RADIUS * 1.05 + iy * LATTICE_Y, (iz + 0.5) * LATTICE_XZ], axis=1)
    return pos + rng.uniform(-JITTER, JITTER, size=(n, 3))


def make_scene(positions: np.ndarray, length: float, *, restitution: float = RESTITUTION):
    """The tracdem scene of the case with the given particle positions."""
    from tracdem.scene.model import ContactModel, Scene

    sc = Scene(gravity=(0.0, -GRAVITY, 0.0))
    sc.add_material("bead", density=DENSITY)
    for which in ("particle-particle", "particle-wall"):
        sc.set_contact(which, ContactModel(model="linear", k_n=K_N, k_t=K_T, restitution=restitution,
                                           friction_static=MU, tangential_damping=0.5))
    top = float(positions[:, 1].max()) + DIAMETER
    sc.add_box((0.0, 0.0, 0.0), (length, top, length), open_top=True, up=1)
    sc.add_spheres(positions, RADIUS, material="bead")
    return sc


def _rms_speed(sim) -> float:
    v = sim.state.vel.numpy()
    return float(np.sqrt(np.mean(np.sum(v * v, axis=1))))


def _run_until_settled(sim, *, chunk_s: float, t_min: float, t_max: float, label: str, log) -> float:
    steps = max(1, int(round(chunk_s / sim.dt)))
    t0 = time.perf_counter()
    while True:
        sim.step(steps)
        rms = _rms_speed(sim)
        log(f"  settle {label}: t = {sim.time:.3f} s, rms speed {rms:.2e} m/s, "
            f"{sim.contacts.nbr.builds} list builds, {time.perf_counter() - t0:.0f} s wall")
        if sim.time >= t_min - 1e-12 and rms < SETTLED_RMS:
            return rms
        if sim.time >= t_max - 1e-12:
            log(f"  settle {label}: stopped at t_max = {t_max} s with rms speed {rms:.2e} m/s")
            return rms


def settle(n: int, *, device: str = "cpu", log=print) -> dict:
    """Settle a bed of n spheres in tracdem; returns the cache record (positions, box side, settling info)."""
    from tracdem import Simulation

    length = footprint(n)
    pos0 = lattice(n)
    t0 = time.perf_counter()
    log(f"settling N = {n}: footprint {length * 1e3:.1f} mm square, {n_side(n)} columns a side, "
        f"lattice top {pos0[:, 1].max() * 1e3:.0f} mm")
    sim = Simulation(make_scene(pos0, length, restitution=SETTLE_E), dt=SETTLE_DT, device=device, skin=SKIN)
    _run_until_settled(sim, chunk_s=0.02, t_min=0.25, t_max=1.5, label="(dt 4e-5, e 0.1)", log=log)
    t_settle = sim.time
    pos1 = sim.state.pos.numpy().copy()
    # last phase: the benchmark's own parameters, from rest with zero tangential history
    sim = Simulation(make_scene(pos1, length), dt=DT, device=device, skin=SKIN)
    rms = _run_until_settled(sim, chunk_s=0.01, t_min=0.02, t_max=0.3 if n <= 10000 else 0.1,
                             label="(benchmark parameters)", log=log)
    pos = sim.state.pos.numpy().copy()
    rec = {"positions": pos, "length": length, "n": n, "settle_time_s": t_settle, "relax_time_s": sim.time,
           "final_rms_speed": rms, "wall_s": time.perf_counter() - t0, "version": CACHE_VERSION}
    log(f"settled N = {n} in {rec['wall_s']:.0f} s wall: bed top {pos[:, 1].max() * 1e3:.0f} mm, "
        f"rms speed {rms:.2e} m/s")
    return rec


def load_bed(n: int, *, device: str = "cpu", log=print, resettle: bool = False) -> dict:
    """The settled bed of n spheres from ``benchmarks/cache/bed_N.npz``, settled (and cached) when missing."""
    path = CACHE / f"bed_{n}.npz"
    if path.exists() and not resettle:
        with np.load(path) as f:
            if int(f["version"]) == CACHE_VERSION:
                rec = {k: f[k] for k in f.files}
                rec["positions"] = np.asarray(rec["positions"], dtype=np.float64)
                for k in ("length", "settle_time_s", "relax_time_s", "final_rms_speed", "wall_s"):
                    rec[k] = float(rec[k])
                rec["n"] = int(rec["n"])
                rec["cached"] = True
                return rec
    rec = settle(n, device=device, log=log)
    CACHE.mkdir(parents=True, exist_ok=True)
    np.savez(path, **rec)
    rec["cached"] = False
    return rec
