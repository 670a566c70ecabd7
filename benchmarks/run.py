"""Settled-bed benchmark: particle-steps per second, contacts per particle and the time per step by phase.

    python benchmarks/run.py [--peers] [--sizes 1000,8000,64000] [--steps S] [--rounds R] [--device cpu|cuda:0]
                             [--out benchmarks/results/latest.json] [--resettle]

For each N the settled bed comes from ``benchmarks/cache/bed_N.npz`` (made by ``bed.py`` with tracdem itself
the first time; see there for the case). A timed round makes a fresh ``Simulation`` of the bed at rest, takes
20 warm-up steps (kernel load, first list build) and times S steps of ``Simulation.step`` (default
S = 1e7 / N, at least 300: 2-5 s a round on one core). R rounds (default 5) are run and the median is
reported, the best in brackets: this machine's timings drift by 10-20 % within seconds (a shared 2-vCPU VM), so
with ``--peers`` tracdem and LIGGGHTS alternate round by round, one after the other (never at the same time),
and the ratio tracdem / LIGGGHTS is that of the medians. Reported for tracdem:

- particle-steps/s = N S / wall time, and us per step;
- contacts per particle at the end of the last round: particle-particle with both partners counted (as
  LIGGGHTS' ``compute contact/atom``), wall contacts separately; neighbour-list pairs per particle; rebuilds;
- the time per step split by phase, measured after the last round on its simulation: real steps timed piece
  by piece (contact launch; integrate launch with its flag read-back; synchronised) alternate step by step with
  replays of the same launches as graphs captured from the simulation's own launches (``wp.ScopedCapture``;
  pure kernel time): contact kernel and integrate kernel are the replays, host overhead is the rest of the
  pieces (Python, launch, the flag read-back), neighbour build is the time of ``Simulation._rebuild()`` times
  the rebuilds per step of the timed run. 'phase run' is the step time of those pieces (drift check). On the
  CPU the pieces are timed in process time, which leaves out waits for a core; the timed rounds are wall time
  (as LIGGGHTS' loop time), with the round's CPU share (process time / wall time) beside them.

``--peers`` runs the identical case in LIGGGHTS 3.8 (``benchmarks/liggghts.py``; installs the Debian package
when missing) for the same 20 + S steps from the same bed, and parses its loop time and section breakdown.
The JSON (``--out``) holds every number, every round, and the machine (CPU model, Warp version, date, commit).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bed  # noqa: E402

DEFAULT_SIZES = (1000, 8000, 64000)
WARMUP_STEPS = 20


def default_steps(n: int) -> int:
    return max(300, int(round(1.0e7 / n, -2)))


def log(msg: str) -> None:
    print(msg, flush=True)


# ---- machine ---------------------------------------------------------------------------------------------------
def machine_info(device: str) -> dict:
    import warp as wp

    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    root = bed.HERE.parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--", "src"], cwd=root, capture_output=True,
                                    text=True).stdout.strip())
    except OSError:
        commit, dirty = "", False
    info = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), "cpu_model": cpu,
            "cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "warp": wp.__version__, "numpy": np.__version__, "device": device, "git_commit": commit,
            "src_modified": dirty, "precision": "float64"}
    if device.startswith("cuda"):
        info["gpu"] = wp.get_device(device).name
    return info


# ---- tracdem ---------------------------------------------------------------------------------------------------
def _sync(device) -> None:
    import warp as wp

    wp.synchronize_device(device)


def _record_step_launches(sim) -> dict:
    """Run one step of ``sim`` with its launches recorded (``record_cmd``); returns {"forces": [Launch, ...],
    "integrate": [Launch, ...]}, the launches of ``_compute_forces`` and of ``_integrate`` in order."""
    import warp

    orig = warp.launch
    cmds = {"forces": [], "integrate": []}
    group = ["forces"]

    def spy(kernel, *args, **kwargs):
        wants_cmd = kwargs.get("record_cmd", False)
        kwargs["record_cmd"] = True
        cmd = orig(kernel, *args, **kwargs)
        cmds[group[0]].append(cmd)
        if wants_cmd:
            return cmd
        cmd.launch()
        return None

    _forget_commands(sim)  # the simulation's own recorded commands: record them again, through the spy
    warp.launch = spy
    try:
        sim._compute_forces(False)
        group[0] = "integrate"
        sim._integrate()
    finally:
        warp.launch = orig
    if not cmds["forces"] or not cmds["integrate"]:
        raise RuntimeError("could not record the step's launches")
    return cmds


def _forget_commands(sim) -> None:
    """Drop the simulation's recorded launches and step graphs, the current ones and the kept ones."""
    for name in ("commands", "_cmds", "_cmd_cache"):
        if hasattr(sim, name):
            getattr(sim, name).clear()
    if hasattr(sim, "_graphs"):
        sim._graphs.clear()


def _rebuild(sim) -> None:
    """``Simulation._rebuild()``, dropping the simulation's recorded launches (they hold the swapped arrays)."""
    sim._rebuild()
    _forget_commands(sim)


def _capture(cmds, dev):
    import warp as wp

    with wp.ScopedCapture(device=dev) as cap:
        for cmd in cmds:
            cmd.launch()
    return cap.graph


def phase_split(sim, steps: int, builds_per_step: float, builds_to_time: int = 3) -> dict:
    """Time per step (s) of each phase (see the module docstring). Real steps, timed piece by piece (contact
    launch; integrate launch with its flag read-back; synchronised), alternate step by step with replays of the
    same launches as captured graphs (pure kernel time), so that drifts of the machine's speed cancel in the
    difference, the host overhead. On the CPU every piece is timed in process time (``time.process_time``):
    time spent waiting for a core does not count. Leaves ``sim`` at the start of a step."""
    import warp as wp

    dev = sim.device
    clock = time.process_time if dev.is_cpu else time.perf_counter
    if sim._forces_done:
        sim._integrate()
    acc = {"contact_wall": 0.0, "integrate_wall": 0.0, "contact_kernel": 0.0, "wall_kernel": 0.0,
           "integrate_kernel": 0.0}
    graphs = None
    cmds = None
    done = 0
    while done < steps:
        if sim.rebuild_due:
            _rebuild(sim)
            graphs = None
        if graphs is None:
            # record the simulation's own launches (one untimed step) and capture each as a graph: the contact
            # kernel, the sphere-wall kernel (spheres with walls), the integrator
            cmds = _record_step_launches(sim)
            graphs = ([_capture([c], dev) for c in cmds["forces"]], _capture(cmds["integrate"], dev))
            continue
        # a real step, by piece
        _sync(dev)
        a = clock()
        sim._compute_forces(False)
        _sync(dev)
        b = clock()
        sim._integrate()
        _sync(dev)
        c = clock()
        real_c, real_i = b - a, c - b
        if sim.rebuild_due:
            continue  # the next step rebuilds (the graphs would hold the old list): this step is left out
        # a replayed step
        for k, g in enumerate(graphs[0]):
            a = clock()
            wp.capture_launch(g)
            _sync(dev)
            acc["contact_kernel" if k == 0 else "wall_kernel"] += clock() - a
        b = clock()
        wp.capture_launch(graphs[1])
        _sync(dev)
        c = clock()
        acc["contact_wall"] += real_c
        acc["integrate_wall"] += real_i
        acc["integrate_kernel"] += c - b
        done += 1
        # the replay skipped the integrator's flag check: do it here
        flags = sim.state.flags.numpy()
        if flags[0] != 0:
            sim.request_rebuild()
            sim.state.flags.zero_()
    # the recorded commands without a graph (Warp's cheapest launch outside a graph)
    n_cmd = min(steps, 50)
    _sync(dev)
    a = clock()
    for _ in range(n_cmd):
        for cmd in cmds["forces"] + cmds["integrate"]:
            cmd.launch()
    _sync(dev)
    cmd_launch = (clock() - a) / n_cmd
    flags = sim.state.flags.numpy()
    if flags[0] != 0:
        sim.request_rebuild()
        sim.state.flags.zero_()
    t_b = 0.0
    for _ in range(builds_to_time):
        _sync(dev)
        a = clock()
        _rebuild(sim)
        _sync(dev)
        t_b += clock() - a
    build_s = t_b / builds_to_time
    contact_k, integrate_k = acc["contact_kernel"] / done, acc["integrate_kernel"] / done
    wall_k = acc["wall_kernel"] / done
    wall_step = (acc["contact_wall"] + acc["integrate_wall"]) / done
    return {
        "neighbor_build": build_s * builds_per_step,
        "contact_kernel": contact_k,
        "wall_kernel": wall_k,
        "integrate_kernel": integrate_k,
        "host_overhead": wall_step - contact_k - wall_k - integrate_k,
        "_build_s_per_build": build_s,
        "_phase_run_step_s": wall_step + build_s * builds_per_step,
        "_contact_launch_wall_s": acc["contact_wall"] / done,
        "_integrate_launch_wall_s": acc["integrate_wall"] / done,
        "_recorded_launch_step_s": cmd_launch,
        "_steps": done,
    }


def timed_round(make_sim, n: int, steps: int):
    """One timed round: ``make_sim()`` (a fresh simulation of a cached bed at rest), WARMUP_STEPS steps, then
    ``steps`` timed steps of ``Simulation.step``. Returns (the round's numbers, the simulation, positions at the
    timed start). Shared by the sphere and the cube benchmarks."""
    t_setup = time.perf_counter()
    sim = make_sim()
    sim.step(WARMUP_STEPS)
    _sync(sim.device)
    setup_s = time.perf_counter() - t_setup
    x_start = sim.by_id("pos")
    b0 = sim.contacts.nbr.builds
    load = os.getloadavg()[0]
    c0 = time.process_time()
    t0 = time.perf_counter()
    sim.step(steps)
    _sync(sim.device)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    return ({"steps": steps, "wall_s": wall, "cpu_s": cpu, "particle_steps_per_s": n * steps / wall,
             "particle_steps_per_cpu_s": n * steps / cpu,
             "us_per_step": wall / steps * 1e6, "neighbor_builds": sim.contacts.nbr.builds - b0,
             "cpu_share": cpu / wall, "load_average_1min": load, "load_average_1min_after": os.getloadavg()[0],
             "setup_and_warmup_s": setup_s}, sim, x_start)


def time_tracdem(rec: dict, steps: int, device: str):
    """One timed round of the cached sphere bed (see ``timed_round``)."""
    from tracdem import Simulation

    return timed_round(lambda: Simulation(bed.make_scene(rec["positions"], rec["length"]), dt=bed.DT,
                                          device=device, skin=bed.SKIN), rec["positions"].shape[0], steps)


def describe_tracdem(sim, x_start: np.ndarray, rounds: list[dict], phase_steps: int) -> dict:
    """Contacts at the end of the last round and the phase split (run after it, on the same simulation)."""
    n = sim.capacity
    x_end = sim.by_id("pos")
    fr = sim.frame()
    kind = np.asarray(fr.contacts.kind)
    n_pp = int(np.count_nonzero(kind == 0))
    n_pw = int(np.count_nonzero(kind == 1))
    start, count = sim.contacts.nbr.start.numpy(), sim.contacts.nbr.count.numpy()
    list_pairs = int(start[-1] + count[-1])
    rates = [r["particle_steps_per_s"] for r in rounds]
    med = float(np.median(rates))
    steps = rounds[-1]["steps"]
    builds = rounds[-1]["neighbor_builds"]
    phases = phase_split(sim, phase_steps, builds / steps)
    keys = ("neighbor_build", "contact_kernel", "wall_kernel", "integrate_kernel", "host_overhead")
    total = sum(phases[k] for k in keys)
    return {
        "steps": steps, "warmup_steps": WARMUP_STEPS, "rounds": rounds,
        "particle_steps_per_s": med, "particle_steps_per_s_best": float(max(rates)),
        "us_per_step": n / med * 1e6,
        "neighbor_builds": builds,
        "contacts_per_particle": 2.0 * n_pp / n, "wall_contacts_per_particle": n_pw / n,
        "particle_contacts": n_pp, "wall_contacts": n_pw, "list_pairs_per_particle": list_pairs / n,
        "kinetic_energy_end_J": float(fr.kinetic_energy),
        "max_displacement_mm": float(np.max(np.linalg.norm(x_end - x_start, axis=1)) * 1e3),
        "phase_us_per_step": {k: phases[k] * 1e6 for k in keys},
        "phase_percent": {k: 100.0 * phases[k] / total for k in keys},
        "phase_run_us_per_step": phases["_phase_run_step_s"] * 1e6,
        "phase_steps": phases["_steps"],
        "contact_launch_us_per_step": phases["_contact_launch_wall_s"] * 1e6,
        "integrate_launch_us_per_step": phases["_integrate_launch_wall_s"] * 1e6,
        "recorded_cmd_kernels_us_per_step": phases["_recorded_launch_step_s"] * 1e6,
        "build_ms_per_build": phases["_build_s_per_build"] * 1e3,
        "contact_kernel_ns_per_contact": phases["contact_kernel"] / max(n_pp, 1) * 1e9,
        "wall_kernel_ns_per_wall_contact": phases["wall_kernel"] / max(n_pw, 1) * 1e9,
        "contact_kernel_ns_per_list_pair": phases["contact_kernel"] / max(list_pairs, 1) * 1e9,
    }


# ---- report ----------------------------------------------------------------------------------------------------
def _fmt_rate(x) -> str:
    return "-" if x is None else f"{x:.3e}"


def print_table(results: list[dict]) -> None:
    peers = any(r.get("liggghts") for r in results)
    print()
    print("particle-steps/s: median of the rounds (best in brackets); contacts per particle at the last step")
    head = f"{'N':>7} {'steps':>6} {'tracdem p-steps/s':>24}"
    if peers:
        head += f" {'LIGGGHTS p-steps/s':>24} {'ratio':>6}"
    head += f" {'contacts/p':>10}" + (f" {'(LIGGGHTS)':>10}" if peers else "") + f" {'wall c/p':>8}"
    head += f" {'rebuilds':>8}" + (" (L)" if peers else "")
    print(head)
    for r in results:
        t, lg = r["tracdem"], r.get("liggghts")
        rate = f"{_fmt_rate(t['particle_steps_per_s'])} ({_fmt_rate(t['particle_steps_per_s_best'])})"
        line = f"{r['n']:>7} {t['steps']:>6} {rate:>24}"
        if peers:
            lrate = "-" if not lg else (f"{_fmt_rate(lg['particle_steps_per_s'])} "
                                        f"({_fmt_rate(lg['particle_steps_per_s_best'])})")
            ratio = f"{r['ratio']:.2f}" if r.get("ratio") else "-"
            line += f" {lrate:>24} {ratio:>6}"
        line += f" {t['contacts_per_particle']:>10.2f}"
        if peers:
            cp = lg.get("contacts_per_particle") if lg else None
            line += f" {('-' if cp is None else f'{cp:.2f}'):>10}"
        line += f" {t['wall_contacts_per_particle']:>8.3f} {t['neighbor_builds']:>8}"
        if peers:
            line += f" ({lg.get('neighbor_builds') if lg else '-'})"
        print(line)
    print()
    print("tracdem time per step by phase, us (% of their sum); 'step' = timed run (median), "
          "'phase run' = the steps timed by phase:")
    print(f"{'N':>7} {'step':>8} {'phase run':>9} {'nbr build':>16} {'contact kernel':>16} {'wall kernel':>16}"
          f" {'integrate':>16} {'host overhead':>16} {'ns/contact':>10}")
    for r in results:
        t = r["tracdem"]
        us, pc = t["phase_us_per_step"], t["phase_percent"]
        cells = [f"{us.get(k, 0.0):.1f} ({pc.get(k, 0.0):.1f}%)" for k in (
            "neighbor_build", "contact_kernel", "wall_kernel", "integrate_kernel", "host_overhead")]
        print(f"{r['n']:>7} {t['us_per_step']:>8.1f} {t['phase_run_us_per_step']:>9.1f} "
              + " ".join(f"{c:>16}" for c in cells) + f" {t['contact_kernel_ns_per_contact']:>10.1f}")
    if peers:
        print()
        print("LIGGGHTS time per step by section (round of median speed), us (% of the loop); "
              "'modify'/'other' = walls, integration, gravity:")
        for r in results:
            lg = r.get("liggghts")
            if not lg:
                continue
            s = lg["steps"]
            parts = ", ".join(f"{k} {v['time_s'] / s * 1e6:.1f} ({v['percent']:.1f}%)"
                              for k, v in lg["breakdown"].items() if v["percent"] >= 0.05)
            print(f"{r['n']:>7} {lg['loop_time_s'] / s * 1e6:8.1f}  {parts}")
    print()


def _median_round(rounds: list[dict]) -> dict:
    order = sorted(range(len(rounds)), key=lambda k: rounds[k]["particle_steps_per_s"])
    return rounds[order[len(order) // 2]]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="tracdem settled-bed benchmark (and LIGGGHTS with --peers)")
    ap.add_argument("--peers", action="store_true", help="also run the identical case in LIGGGHTS 3.8")
    ap.add_argument("--sizes", default=",".join(map(str, DEFAULT_SIZES)), help="comma-separated N")
    ap.add_argument("--steps", type=int, default=None, help="timed steps a round, every size (default 1e7/N, at least 300)")
    ap.add_argument("--rounds", type=int, default=5,
                    help="timed rounds per size (with --peers tracdem and LIGGGHTS alternate); median reported")
    ap.add_argument("--device", default="cpu", help="cpu or cuda:0")
    ap.add_argument("--out", default=str(bed.HERE / "results" / "latest.json"), help="JSON output file")
    ap.add_argument("--resettle", action="store_true", help="settle the beds again instead of using the cache")
    a = ap.parse_args(argv)
    sizes = [int(s) for s in a.sizes.split(",") if s.strip()]
    rounds = max(1, a.rounds)

    import warp as wp

    wp.config.quiet = True
    wp.config.log_level = getattr(wp, "LOG_WARNING", 30)  # warp 1.19 logs by level
    wp.init()
    lg_mod = None
    if a.peers:
        import liggghts as lg_mod

        lg_mod.ensure_installed(log)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    report = {"benchmark": "settled bed of spheres", "machine": machine_info(a.device),
              "case": {"diameter_m": bed.DIAMETER, "density": bed.DENSITY, "k_n": bed.K_N, "k_t": bed.K_T,
                       "mu": bed.MU, "restitution": bed.RESTITUTION, "dt": bed.DT, "skin_m": bed.SKIN,
                       "liggghts_gamman_pp_pw": list(bed.liggghts_gamman())},
              "command": " ".join(["python"] + sys.argv), "rounds": rounds, "results": []}
    for n in sizes:
        rec = bed.load_bed(n, device=a.device, log=log, resettle=a.resettle)
        steps = a.steps or default_steps(n)
        log(f"N = {n}: bed {'from cache' if rec['cached'] else 'settled now'} (footprint {rec['length'] * 1e3:.0f} mm, "
            f"top {rec['positions'][:, 1].max() * 1e3:.0f} mm); {rounds} rounds of {steps} steps")
        t_rounds, l_rounds = [], []
        sim = x_start = None
        for k in range(rounds):
            tr, sim, x_start = time_tracdem(rec, steps, a.device)
            t_rounds.append(tr)
            msg = (f"  round {k + 1}: tracdem {tr['particle_steps_per_s']:.3e} particle-steps/s "
                   f"(cpu share {tr['cpu_share']:.2f})")
            if lg_mod is not None:
                if k < rounds - 1:
                    sim = None  # free it before LIGGGHTS runs; the last round's stays for the phase split
                lr = lg_mod.run_liggghts(rec, steps, warmup=WARMUP_STEPS, log=log)
                l_rounds.append(lr)
                msg += (f", LIGGGHTS {lr['particle_steps_per_s']:.3e} (cpu share {lr['cpu_share']:.2f}); "
                        f"ratio {tr['particle_steps_per_s'] / lr['particle_steps_per_s']:.2f}, "
                        f"load average {os.getloadavg()[0]:.2f}")
            log(msg)
        t = describe_tracdem(sim, x_start, t_rounds, steps if steps < 2000 else max(2000, steps // 5))
        del sim
        log(f"  tracdem: {t['particle_steps_per_s']:.3e} particle-steps/s (median), "
            f"{t['contacts_per_particle']:.2f} contacts/particle, {t['neighbor_builds']} rebuilds")
        row = {"n": n, "bed": {"footprint_m": rec["length"], "top_m": float(rec["positions"][:, 1].max()),
                                "settle_time_s": rec["settle_time_s"], "relax_time_s": rec["relax_time_s"],
                                "rms_speed_at_cache": rec["final_rms_speed"]}, "tracdem": t}
        if lg_mod is not None:
            r = dict(_median_round(l_rounds))
            r["rounds"] = [{k: v for k, v in x.items() if k in ("loop_time_s", "particle_steps_per_s",
                                                                  "neighbor_builds", "wall_s", "cpu_share")}
                           for x in l_rounds]
            r["particle_steps_per_s_best"] = max(x["particle_steps_per_s"] for x in l_rounds)
            row["liggghts"] = r
            row["ratio"] = t["particle_steps_per_s"] / r["particle_steps_per_s"]
            row["ratio_best"] = t["particle_steps_per_s_best"] / r["particle_steps_per_s_best"]
            report["machine"]["liggghts"] = r.get("version")
            log(f"  LIGGGHTS: {r['particle_steps_per_s']:.3e} particle-steps/s (median), "
                f"{r.get('contacts_per_particle', float('nan')):.2f} contacts/particle; "
                f"ratio tracdem / LIGGGHTS {row['ratio']:.2f}")
        report["results"].append(row)
        out.write_text(json.dumps(report, indent=2) + "\n")
    print_table(report["results"])
    print(f"written: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
