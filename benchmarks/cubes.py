"""Settled bed of cubes: particle-steps per second, contacts per particle, contact kinds and the time per phase.

    python benchmarks/cubes.py [--peers] [--n 2000] [--steps S] [--rounds R] [--yade-steps SY] [--device cpu]
                               [--out benchmarks/results/cubes.json] [--resettle]

Case (the issue's numbers): N = 2,000 cubes of side 10 mm, rho = 2000 kg/m^3, the overlap-volume law
(``ContactModel(model="volume")``) with k_v = 5e7 N/m^3, k_t,v = 2.5e7 N/m^3, e = 0.5, mu = 0.5, c_t = c_n / 2,
particle-particle and particle-wall alike; exact inertia (m L^2 / 6); float64; gravity 9.81 m/s^2 along -y; the
time step is tracdem's auto step of the case, T_c / 100 = 8.47e-6 s (T_c from the stiffest contact: two faces
pressed flat, k_v A_face, with the tangential spring turning the cube); neighbour skin 0.2 R_b = 1.73 mm (the
default). The box is an open-topped square of five infinite planes, footprint [0, W] x [0, W] (x, z), floor y = 0.

The bed (``benchmarks/cache/cubes_N.npz``: positions and orientations, made with tracdem itself the first time):
k = round((N / 2)^(1/3)) columns a side (10 for N = 2,000, W = 180 mm) on a loose lattice of spacing 1.8 L in
every direction (bounding spheres apart), centres jittered by up to +-0.02 L and uniformly random orientations
(numpy generator seeded with N), let fall under gravity. Settling uses 4 x the step (T_c / 25) and e = 0.1 to
save time, until the rms speed is below 5 mm/s (after at least 0.5 s); a last phase runs the benchmark's own
parameters from rest with zero tangential history, which is how both engines start the timed run, until the
rms speed is below 2 mm/s, at most 0.2 s (N = 2,000 stops at 0.2 s with 3.9 mm/s rms: the bed still creeps and
a few cubes rattle, having lost their tangential history, in both engines alike; about 16 min on one core).
Only the final positions and orientations are kept; every timed run starts from them at rest. The bed is about
110 mm deep (0.6 W).

A timed round makes a fresh ``Simulation`` of the bed at rest, takes 20 warm-up steps and times S steps of
``Simulation.step`` (default S = 5e5 / N, at least 100). R rounds (default 3) are run, the median reported and
the best in brackets. With ``--peers`` every tracdem round is followed by a YADE round of the identical bed
(``benchmarks/yade_cubes.py``: YADE 2023.02a Polyhedra with Law2_PolyhedraGeom_PolyhedraPhys_Volumetric, one
thread; far fewer steps, default SY = 40, because YADE is slow), never at the same time, and the ratio
tracdem / YADE is that of the medians (the best/best ratio, each round's ratio and the ratio of the rates per
CPU second, process time, are reported beside it: on this shared machine a round that waits for a core, CPU
share 0.6-0.7, runs 30-40 % slower). Reported for tracdem:

- particle-steps/s = N S / wall time; the round's CPU share (process time / wall time) and load average;
- contacts per particle at the end of the last round (particle-particle, both partners counted; wall contacts
  separately), the contact kinds histogram (face-face, edge-face, vertex-face, edge-edge, and the wall kinds),
  neighbour-list pairs per particle and the share of them in contact; rebuilds;
- the time per step by phase, as in ``benchmarks/run.py`` (its ``phase_split``: neighbour build, contact
  kernel, integrate kernel, host overhead; the kernels timed as replays of captured graphs, on the CPU in
  process time); the contact kernel's time per contact and per list pair;
- the large case (the paper's 2,000 cubes in the slide box for 5 s): there is no slide-box cube scenario yet, so
  it is an estimate from the bed's rate: wall time = 5 s / dt * N / (particle-steps/s). A settled bed has more
  contacts per particle than a flowing slide, so this leans to the slow side.

The JSON (``--out``) holds every number, every round and the machine (CPU model, Warp version, date, commit).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CACHE = HERE / "cache"
sys.path.insert(0, str(HERE))

SIDE = 0.010  # m
DENSITY = 2000.0  # kg/m^3
K_V = 5.0e7  # N/m^3
K_TV = 2.5e7  # N/m^3
RESTITUTION = 0.5
MU = 0.5
TANGENTIAL_DAMPING = 0.5  # c_t / c_n
GRAVITY = 9.81  # m/s^2, along -y

DEFAULT_N = 2000
LATTICE = 1.8 * SIDE  # > 2 R_b = 1.732 L: bounding spheres apart
JITTER = 0.02 * SIDE
SETTLE_DT_FACTOR = 4.0  # settling step = 4 x the auto step (T_c / 25)
SETTLE_E = 0.1
SETTLED_RMS = 2.0e-3  # m/s
CACHE_VERSION = 1
WARMUP_STEPS = 20
LARGE_CASE_SIM_TIME = 5.0  # s
LARGE_CASE_GOAL_S = 30 * 60.0
GOAL_PSTEPS = 1.5e5  # 100 x YADE's 1.5e3 measured before

_CUBE = None


def log(msg: str) -> None:
    print(msg, flush=True)


def cube():
    global _CUBE
    if _CUBE is None:
        from tracdem.shapes import ConvexPolyhedron

        _CUBE = ConvexPolyhedron.cube(SIDE)
    return _CUBE


def n_side(n: int) -> int:
    return max(1, round((n / 2.0) ** (1.0 / 3.0)))


def footprint(n: int) -> float:
    """Side W (m) of the square footprint."""
    return LATTICE * n_side(n)


def random_quaternions(rng, m: int) -> np.ndarray:
    """Uniformly random rotations (Shoemake), (m, 4) as (x, y, z, w)."""
    u1, u2, u3 = rng.random((3, m))
    return np.stack([np.sqrt(1 - u1) * np.sin(2 * np.pi * u2), np.sqrt(1 - u1) * np.cos(2 * np.pi * u2),
                     np.sqrt(u1) * np.sin(2 * np.pi * u3), np.sqrt(u1) * np.cos(2 * np.pi * u3)], axis=1)


def lattice(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The jittered start lattice (n, 3) and random orientations (n, 4), filled layer by layer from the floor."""
    k = n_side(n)
    rng = np.random.default_rng(n)
    idx = np.arange(n)
    ix, iz, iy = idx % k, (idx // k) % k, idx // (k * k)
    r_b = 0.5 * math.sqrt(3.0) * SIDE
    pos = np.stack([(ix + 0.5) * LATTICE, r_b * 1.05 + iy * LATTICE, (iz + 0.5) * LATTICE], axis=1)
    pos = pos + rng.uniform(-JITTER, JITTER, size=(n, 3))
    return pos, random_quaternions(rng, n)


def make_scene(positions: np.ndarray, orientations: np.ndarray, length: float, *,
               restitution: float = RESTITUTION):
    """The tracdem scene of the case with the given centroids and orientations (x, y, z, w)."""
    from tracdem.scene.model import ContactModel, Scene

    sc = Scene(gravity=(0.0, -GRAVITY, 0.0))
    sc.add_material("cube", density=DENSITY)
    for which in ("particle-particle", "particle-wall"):
        sc.set_contact(which, ContactModel(model="volume", k_n=K_V, k_t=K_TV, restitution=restitution,
                                           friction_static=MU, tangential_damping=TANGENTIAL_DAMPING))
    top = float(positions[:, 1].max()) + SIDE
    sc.add_box((0.0, 0.0, 0.0), (length, top, length), open_top=True, up=1)
    sc.add_polyhedra(cube(), positions, material="cube", orientations=orientations)
    return sc


def auto_dt(positions, orientations, length) -> float:
    from tracdem.integrate.timestep import time_step_limits

    return float(time_step_limits(make_scene(positions, orientations, length))[0])


def _rms_speed(sim) -> float:
    v = sim.state.vel.numpy()
    return float(np.sqrt(np.mean(np.sum(v * v, axis=1))))


def _run_until_settled(sim, *, chunk_s: float, t_min: float, t_max: float, rms_goal: float, label: str,
                       log) -> float:
    steps = max(1, round(chunk_s / sim.dt))
    t0 = time.perf_counter()
    while True:
        sim.step(steps)
        rms = _rms_speed(sim)
        log(f"  settle {label}: t = {sim.time:.3f} s, rms speed {rms:.2e} m/s, top "
            f"{sim.state.pos.numpy()[:, 1].max() * 1e3:.0f} mm, {sim.contacts.nbr.builds} list builds, "
            f"{time.perf_counter() - t0:.0f} s wall, load {os.getloadavg()[0]:.2f}")
        if sim.time >= t_min - 1e-12 and rms < rms_goal:
            return rms
        if sim.time >= t_max - 1e-12:
            log(f"  settle {label}: stopped at t_max = {t_max} s with rms speed {rms:.2e} m/s")
            return rms


def settle(n: int, *, device: str = "cpu", log=print) -> dict:
    """Settle a bed of n cubes in tracdem; returns the cache record."""
    from tracdem import Simulation

    length = footprint(n)
    pos0, q0 = lattice(n)
    dt = auto_dt(pos0, q0, length)
    t0 = time.perf_counter()
    log(f"settling N = {n} cubes: footprint {length * 1e3:.0f} mm square, {n_side(n)} columns a side, lattice top "
        f"{pos0[:, 1].max() * 1e3:.0f} mm; auto dt {dt:.4g} s, settling dt {SETTLE_DT_FACTOR * dt:.4g} s")
    sim = Simulation(make_scene(pos0, q0, length, restitution=SETTLE_E), dt=SETTLE_DT_FACTOR * dt, device=device)
    _run_until_settled(sim, chunk_s=0.02, t_min=0.5, t_max=2.0, rms_goal=2.5 * SETTLED_RMS,
                       label=f"(dt {sim.dt:.3g}, e {SETTLE_E})", log=log)
    t_settle = sim.time
    pos1, q1 = sim.state.pos.numpy().copy(), sim.state.quat.numpy().copy()
    # last phase: the benchmark's own parameters and step, from rest with zero tangential history
    sim = Simulation(make_scene(pos1, q1, length), dt=dt, device=device)
    rms = _run_until_settled(sim, chunk_s=0.01, t_min=0.02, t_max=0.2, rms_goal=SETTLED_RMS,
                             label="(benchmark parameters)", log=log)
    pos, quat = sim.state.pos.numpy().copy(), sim.state.quat.numpy().copy()
    quat /= np.linalg.norm(quat, axis=1)[:, None]
    rec = {"positions": pos, "orientations": quat, "length": length, "n": n, "dt": dt,
           "settle_time_s": t_settle, "relax_time_s": sim.time, "final_rms_speed": rms,
           "wall_s": time.perf_counter() - t0, "version": CACHE_VERSION}
    log(f"settled N = {n} in {rec['wall_s']:.0f} s wall: bed top {pos[:, 1].max() * 1e3:.0f} mm, "
        f"rms speed {rms:.2e} m/s")
    return rec


def load_bed(n: int, *, device: str = "cpu", log=print, resettle: bool = False) -> dict:
    """The settled bed of n cubes from ``benchmarks/cache/cubes_N.npz``, settled (and cached) when missing."""
    path = CACHE / f"cubes_{n}.npz"
    if path.exists() and not resettle:
        with np.load(path) as f:
            if int(f["version"]) == CACHE_VERSION:
                rec = {k: f[k] for k in f.files}
                rec["positions"] = np.asarray(rec["positions"], dtype=np.float64)
                rec["orientations"] = np.asarray(rec["orientations"], dtype=np.float64)
                for k in ("length", "dt", "settle_time_s", "relax_time_s", "final_rms_speed", "wall_s"):
                    rec[k] = float(rec[k])
                rec["n"] = int(rec["n"])
                rec["cached"] = True
                return rec
    rec = settle(n, device=device, log=log)
    CACHE.mkdir(parents=True, exist_ok=True)
    np.savez(path, **rec)
    rec["cached"] = False
    return rec


# ---- tracdem timing --------------------------------------------------------------------------------------------
def _sync(device) -> None:
    import warp as wp

    wp.synchronize_device(device)


def make_sim(rec: dict, device: str):
    from tracdem import Simulation

    return Simulation(make_scene(rec["positions"], rec["orientations"], rec["length"]), dt=rec["dt"],
                      device=device)


def time_tracdem(rec: dict, steps: int, device: str):
    """One timed round of the cached cube bed (``benchmarks/run.py: timed_round``)."""
    import run as sphere_run

    return sphere_run.timed_round(lambda: make_sim(rec, device), rec["positions"].shape[0], steps)


def contact_summary(sim) -> dict:
    """Contacts at the current step: per particle, kinds histogram, areas, list pairs."""
    from tracdem.core.frame import CONTACT_KINDS

    n = sim.capacity
    fr = sim.frame()
    c = fr.contacts
    kind = np.asarray(c.kind)
    j = np.asarray(c.j)
    pp = j >= 0
    n_pp, n_pw = int(np.count_nonzero(pp)), int(np.count_nonzero(~pp))
    start, count = sim.contacts.nbr.start.numpy(), sim.contacts.nbr.count.numpy()
    list_pairs = int(start[-1] + count[-1])
    # list pairs within reach (bounding spheres overlap): the ones the overlap routine is called for
    pos = sim.state.pos.numpy()
    owner = np.repeat(np.arange(n), count)
    jj = sim.contacts.nbr.j.numpy()[:list_pairs]
    r = sim.model.radius.numpy()  # slot order, as pos and the list
    d2 = np.sum((pos[jj] - pos[owner]) ** 2, axis=1)
    in_reach = int(np.count_nonzero(d2 < (r[owner] + r[jj]) ** 2))
    hist = {CONTACT_KINDS.get(int(k), str(int(k))): int(np.count_nonzero(kind == k)) for k in np.unique(kind)}
    area = np.asarray(c.area)
    vol = np.asarray(c.volume)
    return {
        "particle_contacts": n_pp, "wall_contacts": n_pw,
        "contacts_per_particle": 2.0 * n_pp / n, "wall_contacts_per_particle": n_pw / n,
        "contact_kinds": hist,
        "contact_kinds_percent": {k: 100.0 * v / max(len(kind), 1) for k, v in hist.items()},
        "list_pairs": list_pairs, "list_pairs_per_particle": list_pairs / n,
        "list_pairs_in_reach": in_reach,
        "share_of_list_pairs_in_contact": n_pp / max(list_pairs, 1),
        "share_of_reach_pairs_in_contact": n_pp / max(in_reach, 1),
        "mean_contact_area_pp_m2": float(np.mean(area[pp])) if n_pp else 0.0,
        "median_contact_area_pp_m2": float(np.median(area[pp])) if n_pp else 0.0,
        "mean_contact_area_pw_m2": float(np.mean(area[~pp])) if n_pw else 0.0,
        "mean_depth_pp_m": float(np.mean(vol[pp] / area[pp])) if n_pp else 0.0,
        "kinetic_energy_J": float(fr.kinetic_energy),
    }


def describe_tracdem(sim, x_start: np.ndarray, rounds: list[dict], phase_steps: int) -> dict:
    """Contacts at the end of the last round and the phase split (run after it, on the same simulation)."""
    import run as sphere_run  # benchmarks/run.py: the phase split is shared with the sphere benchmark

    n = sim.capacity
    x_end = sim.by_id("pos")
    cs = contact_summary(sim)
    rates = [r["particle_steps_per_s"] for r in rounds]
    med = float(np.median(rates))
    steps = rounds[-1]["steps"]
    builds = rounds[-1]["neighbor_builds"]
    phases = sphere_run.phase_split(sim, phase_steps, builds / steps)
    keys = ("neighbor_build", "contact_kernel", "integrate_kernel", "host_overhead")
    total = sum(phases[k] for k in keys)
    n_c = cs["particle_contacts"] + cs["wall_contacts"]
    out = {
        "steps": steps, "warmup_steps": WARMUP_STEPS, "rounds": rounds,
        "particle_steps_per_s": med, "particle_steps_per_s_best": float(max(rates)),
        "particle_steps_per_cpu_s": float(np.median([r["particle_steps_per_cpu_s"] for r in rounds])),
        "us_per_step": n / med * 1e6, "neighbor_builds": builds,
        "max_displacement_mm": float(np.max(np.linalg.norm(x_end - x_start, axis=1)) * 1e3),
        "phase_us_per_step": {k: phases[k] * 1e6 for k in keys},
        "phase_percent": {k: 100.0 * phases[k] / total for k in keys},
        "phase_run_us_per_step": phases["_phase_run_step_s"] * 1e6,
        "phase_steps": phases["_steps"],
        "build_ms_per_build": phases["_build_s_per_build"] * 1e3,
        "contact_kernel_ns_per_contact": phases["contact_kernel"] / max(n_c, 1) * 1e9,
        "contact_kernel_ns_per_list_pair": phases["contact_kernel"] / max(cs["list_pairs"], 1) * 1e9,
        "contact_kernel_ns_per_reach_pair": phases["contact_kernel"] / max(cs["list_pairs_in_reach"], 1) * 1e9,
    }
    out.update(cs)
    return out


def large_case(rate: float, n: int, dt: float) -> dict:
    steps_per_s = 1.0 / dt
    wall_per_sim_s = steps_per_s * n / rate
    total = wall_per_sim_s * LARGE_CASE_SIM_TIME
    return {"estimate": True, "basis": f"settled bed of {n} cubes, median rate, auto dt",
            "n": n, "dt_s": dt, "steps_per_simulated_s": steps_per_s,
            "wall_s_per_simulated_s": wall_per_sim_s, "simulated_s": LARGE_CASE_SIM_TIME,
            "wall_s": total, "wall_min": total / 60.0, "goal_min": LARGE_CASE_GOAL_S / 60.0,
            "rate_needed_for_goal": steps_per_s * LARGE_CASE_SIM_TIME * n / LARGE_CASE_GOAL_S}


# ---- report ----------------------------------------------------------------------------------------------------
def print_report(report: dict) -> None:
    t = report["tracdem"]
    y = report.get("yade")
    print()
    print(f"settled bed of {report['case']['n']} cubes, dt {report['case']['dt_s']:.4g} s; particle-steps/s: median "
          "of the rounds (best in brackets)")
    print(f"  tracdem : {t['particle_steps_per_s']:.3e} ({t['particle_steps_per_s_best']:.3e}) p-steps/s "
          f"[{t['particle_steps_per_cpu_s']:.3e} per CPU second], "
          f"{t['us_per_step']:.0f} us/step, {t['steps']} steps a round, {t['neighbor_builds']} rebuilds")
    if y:
        print(f"  YADE    : {y['particle_steps_per_s']:.3e} ({y['particle_steps_per_s_best']:.3e}) p-steps/s "
              f"[{y['particle_steps_per_cpu_s']:.3e} per CPU second], "
              f"{y['steps']} steps a round")
        print(f"  ratio tracdem / YADE: {report['ratio']:.1f} (best/best {report['ratio_best']:.1f}; per round "
              + ", ".join(f"{r:.0f}" for r in report["ratio_per_round"])
              + f"; in process time {report['ratio_cpu_time']:.1f}); goal >= 100")
    print(f"  goal > {GOAL_PSTEPS:.1e} p-steps/s: {'met' if t['particle_steps_per_s'] > GOAL_PSTEPS else 'NOT met'}")
    print(f"  contacts per particle {t['contacts_per_particle']:.2f} (particle-particle, both partners), wall "
          f"{t['wall_contacts_per_particle']:.3f}" + (f"; YADE {y['contacts_per_particle']:.2f}, wall "
                                                       f"{y['wall_contacts_per_particle']:.3f}" if y else ""))
    print(f"  neighbour-list pairs per particle {t['list_pairs_per_particle']:.2f} (each pair once); in reach (bounding "
          f"spheres overlap) "
          f"{t['list_pairs_in_reach'] / report['case']['n']:.2f}; share of those in contact "
          f"{t['share_of_reach_pairs_in_contact']:.2f}")
    kinds = ", ".join(f"{k} {v} ({t['contact_kinds_percent'][k]:.0f}%)" for k, v in t["contact_kinds"].items())
    print(f"  contact kinds: {kinds}")
    us, pc = t["phase_us_per_step"], t["phase_percent"]
    print("  time per step by phase, us (%): " + ", ".join(
        f"{k} {us[k]:.0f} ({pc[k]:.1f}%)" for k in ("neighbor_build", "contact_kernel", "integrate_kernel",
                                                   "host_overhead"))
          + f"; phase run {t['phase_run_us_per_step']:.0f} us")
    print(f"  contact kernel: {t['contact_kernel_ns_per_contact']:.0f} ns per contact, "
          f"{t['contact_kernel_ns_per_reach_pair']:.0f} ns per pair in reach, "
          f"{t['contact_kernel_ns_per_list_pair']:.0f} ns per list pair")
    if y and y.get("engine_percent"):
        print("  YADE time by engine (%): " + ", ".join(f"{k} {v:.1f}" for k, v in y["engine_percent"].items()
                                                      if v >= 0.05))
    lc = report["large_case"]
    print(f"  large case (estimate from the bed rate): {lc['n']} cubes for {lc['simulated_s']:.0f} s at dt "
          f"{lc['dt_s']:.3g} s = {lc['simulated_s'] * lc['steps_per_simulated_s']:.3g} steps: "
          f"{lc['wall_s_per_simulated_s'] / 60:.1f} min per simulated second, {lc['wall_min']:.0f} min in all "
          f"({lc['wall_min_at_best_round']:.0f} min at the best round's rate) "
          f"(goal {lc['goal_min']:.0f} min; needs {lc['rate_needed_for_goal']:.2e} p-steps/s)")
    print()


def _source_hash(module: str) -> str:
    """First 16 hex digits of the SHA-256 of a module's source (the overlap code changes often: say which ran)."""
    import hashlib
    import importlib

    return hashlib.sha256(Path(importlib.import_module(module).__file__).read_bytes()).hexdigest()[:16]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="tracdem settled bed of cubes (and YADE with --peers)")
    ap.add_argument("--peers", action="store_true", help="also run the identical bed in YADE (Polyhedra)")
    ap.add_argument("--n", type=int, default=DEFAULT_N, help="number of cubes")
    ap.add_argument("--steps", type=int, default=None, help="timed tracdem steps a round (default 5e5/N, >= 100)")
    ap.add_argument("--yade-steps", type=int, default=40, help="timed YADE steps a round")
    ap.add_argument("--yade-warmup", type=int, default=5, help="YADE warm-up steps before the timed ones")
    ap.add_argument("--rounds", type=int, default=3, help="timed rounds (with --peers tracdem and YADE alternate)")
    ap.add_argument("--phase-steps", type=int, default=None, help="steps of the phase split (default: S)")
    ap.add_argument("--device", default="cpu", help="cpu or cuda:0")
    ap.add_argument("--out", default=str(HERE / "results" / "cubes.json"), help="JSON output file")
    ap.add_argument("--resettle", action="store_true", help="settle the bed again instead of using the cache")
    a = ap.parse_args(argv)

    import warp as wp

    wp.config.quiet = True
    wp.init()
    import run as sphere_run

    yade_mod = None
    if a.peers:
        import yade_cubes as yade_mod

        yade_mod.ensure_installed(log)
    n = a.n
    rounds = max(1, a.rounds)
    steps = a.steps or max(100, int(round(5.0e5 / n, -1)))
    rec = load_bed(n, device=a.device, log=log, resettle=a.resettle)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    report = {"benchmark": "settled bed of cubes", "machine": sphere_run.machine_info(a.device),
              "case": {"n": n, "side_m": SIDE, "density": DENSITY, "k_v": K_V, "k_tv": K_TV, "mu": MU,
                       "restitution": RESTITUTION, "tangential_damping": TANGENTIAL_DAMPING, "dt_s": rec["dt"],
                       "footprint_m": rec["length"], "top_m": float(rec["positions"][:, 1].max()),
                       "bed_settle_time_s": rec["settle_time_s"], "bed_relax_time_s": rec["relax_time_s"],
                       "bed_rms_speed_at_cache": rec["final_rms_speed"], "bed_cached": bool(rec["cached"])},
              "command": " ".join(["python"] + sys.argv), "rounds": rounds,
              "overlap_py_sha256": _source_hash("tracdem.shapes.overlap"),
              "polyhedra_kernel_py_sha256": _source_hash("tracdem.collide.polyhedra")}
    log(f"N = {n} cubes: bed {'from cache' if rec['cached'] else 'settled now'} (footprint {rec['length'] * 1e3:.0f} "
        f"mm, top {rec['positions'][:, 1].max() * 1e3:.0f} mm), dt {rec['dt']:.4g} s; {rounds} rounds of {steps} "
        f"steps" + (f" (YADE {a.yade_steps})" if a.peers else ""))
    t_rounds, y_rounds = [], []
    sim = x_start = None
    mean_area = None
    for k in range(rounds):
        tr, sim, x_start = time_tracdem(rec, steps, a.device)
        t_rounds.append(tr)
        msg = (f"  round {k + 1}: tracdem {tr['particle_steps_per_s']:.3e} particle-steps/s "
               f"(cpu share {tr['cpu_share']:.2f}, load {tr['load_average_1min']:.2f})")
        if yade_mod is not None:
            if mean_area is None:
                mean_area = contact_summary(sim)["mean_contact_area_pp_m2"]
            if k < rounds - 1:
                sim = None
            yr = yade_mod.run_yade(rec, a.yade_steps, warmup=a.yade_warmup, area_ref=mean_area, log=log)
            y_rounds.append(yr)
            msg += (f", YADE {yr['particle_steps_per_s']:.3e} (cpu share {yr['cpu_share']:.2f}, load "
                    f"{yr['load_average_1min']:.2f}); ratio {tr['particle_steps_per_s'] / yr['particle_steps_per_s']:.1f}")
        log(msg)
    t = describe_tracdem(sim, x_start, t_rounds, a.phase_steps or steps)
    del sim
    report["tracdem"] = t
    report["large_case"] = large_case(t["particle_steps_per_s"], n, rec["dt"])
    report["large_case"]["wall_min_at_best_round"] = large_case(t["particle_steps_per_s_best"], n, rec["dt"])["wall_min"]
    if yade_mod is not None:
        order = sorted(range(len(y_rounds)), key=lambda q: y_rounds[q]["particle_steps_per_s"])
        y = dict(y_rounds[order[len(order) // 2]])
        for x in y_rounds:
            x["particle_steps_per_cpu_s"] = x["n"] * x["steps"] / x["cpu_s"]
        y["rounds"] = [{q: v for q, v in x.items() if q in ("wall_s", "cpu_s", "particle_steps_per_s", "cpu_share",
                                                              "particle_steps_per_cpu_s", "load_average_1min",
                                                              "steps")} for x in y_rounds]
        y["particle_steps_per_cpu_s"] = float(np.median([x["particle_steps_per_cpu_s"] for x in y_rounds]))
        y["particle_steps_per_s"] = float(np.median([x["particle_steps_per_s"] for x in y_rounds]))
        y["particle_steps_per_s_best"] = float(max(x["particle_steps_per_s"] for x in y_rounds))
        report["yade"] = y
        report["ratio"] = t["particle_steps_per_s"] / y["particle_steps_per_s"]
        report["ratio_best"] = t["particle_steps_per_s_best"] / y["particle_steps_per_s_best"]
        report["ratio_cpu_time"] = t["particle_steps_per_cpu_s"] / y["particle_steps_per_cpu_s"]
        report["ratio_per_round"] = [a["particle_steps_per_s"] / b["particle_steps_per_s"]
                                     for a, b in zip(t_rounds, y_rounds)]
        report["machine"]["yade"] = y.get("version")
    out.write_text(json.dumps(report, indent=2) + "\n")
    print_report(report)
    print(f"written: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
