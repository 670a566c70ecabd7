"""Same-run speed comparison of two commits of tracdem, rounds alternating between them.

    python benchmarks/compare_commits.py --base REV [--head REV] [--sizes 1000,8000,64000] [--cubes 2000]
                                         [--rounds 7] [--steps S] [--cube-steps SC] [--warmup 20]
                                         [--step-mode chunk|loop] [--out FILE.json] [--no-prepass]

Each revision is checked out once as a git worktree under /tmp (``/tmp/tracdem-wt-<sha12>``, made with
``git worktree add --detach`` or reused; the main tree's index and working tree are not touched). ``--head``
defaults to ``HEAD``, which is the *committed* HEAD: uncommitted changes of the tree this script lives in are not
part of it (the JSON says whether ``src/`` was modified).

The cases are those of ``benchmarks/run.py`` and ``benchmarks/cubes.py``, built by this tree's own
``benchmarks/bed.py`` and ``benchmarks/cubes.py`` (the scene code of the current tree, for both revisions, so
both run the identical case) from the cached beds of this tree (``benchmarks/cache/bed_N.npz``,
``benchmarks/cache/cubes_N.npz``; make them first with ``bed.load_bed(N)`` / ``cubes.load_bed(N)`` or the two
benchmark scripts): spheres ``Simulation(bed.make_scene(positions, length), dt=bed.DT, skin=bed.SKIN,
device="cpu")``, cubes ``cubes.make_sim(rec, "cpu")`` (the auto step of the case stored in the cache, default
skin). Only ``Simulation(...)``, ``Simulation.step`` and ``Simulation.frame`` are used, which every revision has.

One timing subprocess per (revision, case) and round, one at a time, never two at once: ``PYTHONPATH=<worktree>/src
<this python> /tmp/tracdem-compare/timing_case.py ...`` (the module is written there by this script), which
imports tracdem from the revision's worktree (checked: ``tracdem.__file__`` must lie in it), builds the case,
takes ``--warmup`` steps (default 20: kernel load, first list build) and times S steps (``sim.step(S)``, or S
calls of ``sim.step(1)`` with ``--step-mode loop``) in process time and wall time; particle-steps/s = N S / time.
Default S as the benchmarks: spheres max(300, 1e7 / N rounded to 100), cubes max(100, 5e5 / N rounded to 10).
The order alternates: round 1 base then head, round 2 head then base, and so on (ABBA), case by case.

Before the rounds a pre-pass (``--no-prepass`` to skip) runs each revision once on the smallest sphere bed and
on the cube bed, untimed, so that Warp compiles each revision's kernels (cached per source hash in
``~/.cache/warp``, or ``--warp-cache DIR``: an empty folder measures the cold compile) before any timed round;
Warp's module-load lines are parsed (the timing module sets Warp's log level back to info, which tracdem lowers
on import) and the compile times reported. A module loaded inside a timed window is flagged
(``module_loads_in_timed_steps``).

Reported per case and revision: median and best particle-steps/s in wall time and in process time (CPU time),
CPU share, and head/base of the medians (wall and process time) and per round; every round in the JSON with
the end state (sim time, kinetic energy, contacts, max displacement: a check that both ran the same case). The
JSON (default ``benchmarks/results/compare_<base12>_<head12>.json``) is written after every round.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent  # this tree's benchmarks/
ROOT = HERE.parent
CACHE = HERE / "cache"
WORK = Path("/tmp/tracdem-compare")
TIMING_MODULE = WORK / "timing_case.py"

TIMING_SOURCE = r'''"""Written by benchmarks/compare_commits.py: one timed run of one case with the tracdem found first on sys.path."""
import argparse
import json
import os
import sys
import time

ap = argparse.ArgumentParser()
ap.add_argument("--bench", required=True)  # the benchmarks/ folder holding bed.py and cubes.py
ap.add_argument("--case", choices=("spheres", "cubes"), required=True)
ap.add_argument("--cache", required=True)
ap.add_argument("--steps", type=int, required=True)
ap.add_argument("--warmup", type=int, required=True)
ap.add_argument("--step-mode", choices=("chunk", "loop"), default="chunk")
ap.add_argument("--expect-src", required=True)
a = ap.parse_args()

t_start = time.perf_counter()
sys.path.insert(0, a.bench)
import numpy as np
import warp as wp

wp.init()
import tracdem
from tracdem import Simulation

try:  # tracdem sets Warp's log level to warnings on import (tracdem.core.types): back to info, so that each
    import tracdem.core.types  # noqa: F401  module load is printed, "(compiled)" or "(cached)", with its time
except ImportError:
    pass
wp.config.log_level = getattr(wp, "LOG_INFO", 20)

tfile = os.path.realpath(tracdem.__file__)
print(f"tracdem.__file__ = {tfile}", flush=True)
if not tfile.startswith(os.path.realpath(a.expect_src) + os.sep):
    raise SystemExit(f"tracdem imported from {tfile}, not from {a.expect_src}")

with np.load(a.cache) as f:
    rec = {k: f[k] for k in f.files}
rec["positions"] = np.asarray(rec["positions"], dtype=np.float64)
rec["length"] = float(rec["length"])
n = int(rec["positions"].shape[0])
if a.case == "spheres":
    import bed

    def make():
        return Simulation(bed.make_scene(rec["positions"], rec["length"]), dt=bed.DT, skin=bed.SKIN, device="cpu")
else:
    import cubes

    rec["orientations"] = np.asarray(rec["orientations"], dtype=np.float64)
    rec["dt"] = float(rec["dt"])

    def make():
        return cubes.make_sim(rec, "cpu")

t_import = time.perf_counter() - t_start
t0 = time.perf_counter()
sim = make()
t_build = time.perf_counter() - t0
t0 = time.perf_counter()
sim.step(a.warmup)
wp.synchronize_device("cpu")
t_warm = time.perf_counter() - t0
load0 = os.getloadavg()[0]
print("@@TIMED_START", flush=True)
c0 = time.process_time()
w0 = time.perf_counter()
if a.step_mode == "chunk":
    sim.step(a.steps)
else:
    for _ in range(a.steps):
        sim.step(1)
wp.synchronize_device("cpu")
wall = time.perf_counter() - w0
cpu = time.process_time() - c0
print("@@TIMED_END", flush=True)
fr = sim.frame()
ids = np.asarray(fr.particles.id)
disp = np.linalg.norm(np.asarray(fr.particles.position) - rec["positions"][ids], axis=1)
out = {"n": n, "steps": a.steps, "warmup_steps": a.warmup, "step_mode": a.step_mode,
       "wall_s": wall, "cpu_s": cpu, "particle_steps_per_s": n * a.steps / wall,
       "particle_steps_per_cpu_s": n * a.steps / cpu, "cpu_share": cpu / wall,
       "us_per_step": wall / a.steps * 1e6, "import_s": t_import, "build_s": t_build, "warmup_s": t_warm,
       "load_average_1min": load0, "load_average_1min_after": os.getloadavg()[0],
       "end_step": int(fr.step), "end_time_s": float(fr.time), "end_kinetic_energy_J": float(fr.kinetic_energy),
       "end_contacts": int(len(fr.contacts)), "end_max_displacement_mm": float(disp.max() * 1e3),
       "tracdem_file": tfile, "warp": wp.__version__, "dt_s": float(sim.dt)}
print("@@RESULT " + json.dumps(out), flush=True)
'''

MODULE_LOAD = re.compile(r"^Module (\S+)(?: [0-9a-f]+)? load on device '([^']+)' took ([0-9.]+) ms\s*\((\w+)\)")


def log(msg: str = "") -> None:
    print(msg, flush=True)


def git(*args: str, cwd: Path = ROOT) -> str:
    r = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"git {' '.join(args)} failed: {r.stderr.strip()}")
    return r.stdout.strip()


def resolve(rev: str) -> str:
    return git("rev-parse", "--verify", f"{rev}^{{commit}}")


def worktree(sha: str) -> Path:
    """A clean detached worktree of ``sha`` under /tmp, made or reused."""
    path = Path(f"/tmp/tracdem-wt-{sha[:12]}")
    if path.exists():
        r = subprocess.run(["git", "rev-parse", "HEAD"], cwd=path, capture_output=True, text=True)
        if r.returncode != 0 or r.stdout.strip() != sha:
            raise SystemExit(f"{path} exists but is not a worktree at {sha}: remove it (git worktree remove)")
        if git("status", "--porcelain", "--", "src", cwd=path):
            raise SystemExit(f"{path}/src has local changes: not a clean checkout of {sha}")
        log(f"worktree {path} (reused)")
        return path
    git("worktree", "prune")
    git("worktree", "add", "--detach", str(path), sha)
    log(f"worktree {path} (made)")
    return path


def default_steps(case: str, n: int) -> int:
    if case == "spheres":
        return max(300, int(round(1.0e7 / n, -2)))
    return max(100, int(round(5.0e5 / n, -1)))


def cache_path(case: str, n: int) -> Path:
    return CACHE / (f"bed_{n}.npz" if case == "spheres" else f"cubes_{n}.npz")


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def warp_version() -> str:
    try:
        from importlib.metadata import version

        return version("warp-lang")
    except Exception:  # noqa: BLE001
        return "unknown"


def run_case(python: str, wt: Path, case: str, n: int, steps: int, warmup: int, mode: str,
             timeout: float, warp_cache: str | None = None) -> dict:
    """One timing subprocess; returns its result with the module loads it printed."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(wt / "src")
    if warp_cache:
        env["WARP_CACHE_PATH"] = warp_cache
    cmd = [python, str(TIMING_MODULE), "--bench", str(HERE), "--case", case, "--cache", str(cache_path(case, n)),
           "--steps", str(steps), "--warmup", str(warmup), "--step-mode", mode, "--expect-src", str(wt / "src")]
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout, cwd=str(WORK))
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout:.0f} s", "process_s": time.perf_counter() - t0}
    total = time.perf_counter() - t0
    res, loads, where, tfile = None, [], "setup", None
    for line in r.stdout.splitlines():
        if line.startswith("@@RESULT "):
            res = json.loads(line[len("@@RESULT "):])
        elif line.startswith("@@TIMED_START"):
            where = "timed"
        elif line.startswith("@@TIMED_END"):
            where = "end"
        elif line.startswith("tracdem.__file__ = "):
            tfile = line.split("=", 1)[1].strip()
        else:
            m = MODULE_LOAD.match(line.strip())
            if m:
                loads.append({"module": m.group(1), "ms": float(m.group(3)), "how": m.group(4), "when": where})
    if r.returncode != 0 or res is None:
        tail = (r.stdout + r.stderr).strip().splitlines()[-15:]
        return {"error": f"exit status {r.returncode}", "output_tail": tail, "process_s": total,
                "tracdem_file": tfile}
    res["process_s"] = total
    res["modules_compiled"] = sum(1 for x in loads if x["how"] == "compiled")
    res["compile_ms"] = sum(x["ms"] for x in loads if x["how"] == "compiled")
    res["module_load_ms"] = sum(x["ms"] for x in loads)
    res["module_loads_in_timed_steps"] = [x for x in loads if x["when"] == "timed"]
    res["module_loads"] = loads
    return res


def summarise(rounds: list[dict]) -> dict:
    ok = [r for r in rounds if "error" not in r]
    if not ok:
        return {"rounds_ok": 0}
    w = [r["particle_steps_per_s"] for r in ok]
    c = [r["particle_steps_per_cpu_s"] for r in ok]
    return {"rounds_ok": len(ok), "median_wall": statistics.median(w), "best_wall": max(w),
            "median_cpu": statistics.median(c), "best_cpu": max(c),
            "median_cpu_share": statistics.median(r["cpu_share"] for r in ok)}


def build_summary(report: dict) -> None:
    for key, case in report["cases"].items():
        sb, sh = summarise(case["base"]), summarise(case["head"])
        case["summary"] = {"base": sb, "head": sh}
        if sb.get("rounds_ok") and sh.get("rounds_ok"):
            case["summary"]["ratio_head_base_median_wall"] = sh["median_wall"] / sb["median_wall"]
            case["summary"]["ratio_head_base_median_cpu"] = sh["median_cpu"] / sb["median_cpu"]
            case["summary"]["ratio_head_base_best_wall"] = sh["best_wall"] / sb["best_wall"]
            case["summary"]["ratio_head_base_best_cpu"] = sh["best_cpu"] / sb["best_cpu"]
            per = []
            for b, h in zip(case["base"], case["head"]):
                if "error" in b or "error" in h:
                    per.append(None)
                else:
                    per.append({"wall": h["particle_steps_per_s"] / b["particle_steps_per_s"],
                                "cpu": h["particle_steps_per_cpu_s"] / b["particle_steps_per_cpu_s"]})
            case["summary"]["ratio_head_base_per_round"] = per


def print_table(report: dict) -> None:
    b, h = report["base"]["commit"][:9], report["head"]["commit"][:9]
    log()
    log(f"particle-steps/s, base {b} vs head {h}; {report['machine']['cpu_model']}, Warp {report['machine']['warp']}")
    hdr = (f"{'case':<14} {'rev':<10} {'steps':>6} {'med wall':>10} {'best wall':>10} {'med cpu':>10} "
           f"{'best cpu':>10} {'cpu share':>9}")
    log(hdr)
    log("-" * len(hdr))
    for key, case in report["cases"].items():
        s = case["summary"]
        for which, sha in (("base", b), ("head", h)):
            x = s[which]
            if not x.get("rounds_ok"):
                log(f"{key:<14} {which + ' ' + sha[:5]:<10} {case['steps']:>6}   (no successful round)")
                continue
            log(f"{key:<14} {which + ' ' + sha[:5]:<10} {case['steps']:>6} {x['median_wall']:>10.3e} "
                f"{x['best_wall']:>10.3e} {x['median_cpu']:>10.3e} {x['best_cpu']:>10.3e} {x['median_cpu_share']:>9.2f}")
            key = ""
        if "ratio_head_base_median_wall" in s:
            log(f"{'':<14} {'head/base':<10} {'':>6} {s['ratio_head_base_median_wall']:>10.3f} "
                f"{s['ratio_head_base_best_wall']:>10.3f} {s['ratio_head_base_median_cpu']:>10.3f} "
                f"{s['ratio_head_base_best_cpu']:>10.3f}")
            per = ", ".join("-" if p is None else f"{p['wall']:.3f}/{p['cpu']:.3f}" for p in s["ratio_head_base_per_round"])
            log(f"{'':<14} per round head/base (wall/cpu): {per}")
    log()
    log("rounds (particle-steps/s wall | cpu, in the order run):")
    for key, case in report["cases"].items():
        for k in range(len(case["order"])):
            parts = []
            for which in case["order"][k]:
                r = case[which][k]
                parts.append(f"{which} error" if "error" in r else
                             f"{which} {r['particle_steps_per_s']:.3e} | {r['particle_steps_per_cpu_s']:.3e}")
            log(f"  {key:<14} round {k + 1}: " + ";  ".join(parts))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="alternating same-run speed comparison of two tracdem commits")
    ap.add_argument("--base", required=True, help="base revision (any git rev)")
    ap.add_argument("--head", default="HEAD", help="head revision (default HEAD, the committed one)")
    ap.add_argument("--sizes", default="1000,8000,64000", help="sphere bed sizes, comma separated ('' for none)")
    ap.add_argument("--cubes", type=int, default=2000, help="cube bed size (0 for none)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--steps", type=int, default=None, help="timed steps per sphere round (default 1e7/N, >= 300)")
    ap.add_argument("--cube-steps", type=int, default=None, help="timed steps per cube round (default 5e5/N, >= 100)")
    ap.add_argument("--warmup", type=int, default=20, help="untimed steps before the timed ones (>= 20)")
    ap.add_argument("--step-mode", choices=("chunk", "loop"), default="chunk",
                    help="chunk: sim.step(S); loop: S calls of sim.step(1)")
    ap.add_argument("--no-prepass", action="store_true", help="skip the untimed compile pre-pass")
    ap.add_argument("--warp-cache", default=None,
                    help="Warp kernel cache folder for the subprocesses (WARP_CACHE_PATH; default ~/.cache/warp); "
                         "an empty one measures each revision's cold compile in the pre-pass")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per timing subprocess")
    ap.add_argument("--python", default=sys.executable, help="interpreter of the timing subprocesses")
    ap.add_argument("--out", default=None, help="JSON file (default benchmarks/results/compare_<base>_<head>.json)")
    a = ap.parse_args(argv)
    if a.warmup < 20:
        ap.error("--warmup must be at least 20 (kernel load, first list build)")

    base, head = resolve(a.base), resolve(a.head)
    sizes = [int(s) for s in a.sizes.split(",") if s.strip() and int(s) > 0]
    cases = [("spheres", n) for n in sizes] + ([("cubes", a.cubes)] if a.cubes > 0 else [])
    if not cases:
        ap.error("no case: give --sizes and/or --cubes")
    missing = [str(cache_path(c, n)) for c, n in cases if not cache_path(c, n).exists()]
    if missing:
        raise SystemExit("missing cached beds (make them with bed.load_bed(N) / cubes.load_bed(N) in this tree): "
                         + ", ".join(missing))
    out = Path(a.out) if a.out else HERE / "results" / f"compare_{base[:12]}_{head[:12]}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    WORK.mkdir(parents=True, exist_ok=True)
    TIMING_MODULE.write_text(TIMING_SOURCE)

    trees = {"base": worktree(base), "head": worktree(head)}
    report = {
        "benchmark": "alternating comparison of two commits (settled sphere beds of benchmarks/run.py, cube bed of "
                     "benchmarks/cubes.py)",
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "command": " ".join(["python"] + sys.argv if argv is None else ["compare_commits.py", *argv]),
        "machine": {"cpu_model": cpu_model(), "cpu_count": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version(), "warp": warp_version(), "device": "cpu",
                    "load_average_at_start": os.getloadavg()},
        "base": {"rev": a.base, "commit": base, "subject": git("log", "-1", "--format=%s", base),
                 "worktree": str(trees["base"])},
        "head": {"rev": a.head, "commit": head, "subject": git("log", "-1", "--format=%s", head),
                 "worktree": str(trees["head"])},
        "scene_code": {"tree": str(ROOT), "commit": git("rev-parse", "HEAD"),
                       "benchmarks_modified": bool(git("status", "--porcelain", "--", "benchmarks/bed.py",
                                                       "benchmarks/cubes.py")),
                       "src_modified_in_scene_tree": bool(git("status", "--porcelain", "--", "src"))},
        "rounds": a.rounds, "warmup_steps": a.warmup, "step_mode": a.step_mode, "complete": False,
        "warp_cache": a.warp_cache or os.environ.get("WARP_CACHE_PATH") or "~/.cache/warp",
        "prepass": {}, "cases": {},
    }
    for c, n in cases:
        steps = (a.steps if c == "spheres" else a.cube_steps) or default_steps(c, n)
        report["cases"][f"{c} {n}"] = {"case": c, "n": n, "steps": steps, "cache": str(cache_path(c, n)),
                                       "base": [], "head": [], "order": []}
    log(f"base {base[:12]} ({a.base}): {report['base']['subject'][:90]}")
    log(f"head {head[:12]} ({a.head}): {report['head']['subject'][:90]}")
    log("cases: " + ", ".join(f"{k} ({v['steps']} steps)" for k, v in report["cases"].items())
        + f"; {a.rounds} rounds, {a.warmup} warm-up steps, step mode {a.step_mode}")

    def save() -> None:
        build_summary(report)
        out.write_text(json.dumps(report, indent=2) + "\n")

    if not a.no_prepass:
        kinds = {}  # the smallest bed of each kind
        for c, n in cases:
            kinds[c] = min(n, kinds.get(c, n))
        for which in ("base", "head"):
            for c, n in kinds.items():
                pre_steps = 50 if c == "cubes" else max(20, min(300, int(3.0e5 / n)))
                r = run_case(a.python, trees[which], c, n, pre_steps, a.warmup, a.step_mode, a.timeout,
                             a.warp_cache)
                r.pop("module_loads", None)
                report["prepass"][f"{which} {c} {n}"] = r
                if "error" in r:
                    log(f"pre-pass {which} {c} {n}: ERROR {r['error']}")
                    for line in r.get("output_tail", []):
                        log(f"    {line}")
                    save()
                    return 1
                log(f"pre-pass {which:<4} {c} {n}: {r['process_s']:.1f} s, {r['modules_compiled']} modules compiled "
                    f"({r['compile_ms'] / 1e3:.1f} s), module loads {r['module_load_ms'] / 1e3:.1f} s; "
                    f"tracdem from {r['tracdem_file']}")

    for k in range(a.rounds):
        order = ("base", "head") if k % 2 == 0 else ("head", "base")
        for key, case in report["cases"].items():
            case["order"].append(list(order))
            msg = []
            for which in order:
                r = run_case(a.python, trees[which], case["case"], case["n"], case["steps"], a.warmup, a.step_mode,
                             a.timeout, a.warp_cache)
                r["round"] = k + 1
                r["position_in_round"] = order.index(which)
                loads = r.pop("module_loads", [])
                if loads and r.get("modules_compiled"):
                    r["module_loads_compiled"] = [x for x in loads if x["how"] == "compiled"]
                case[which].append(r)
                if "error" in r:
                    msg.append(f"{which} ERROR {r['error']}")
                    for line in r.get("output_tail", []):
                        log(f"    {line}")
                    continue
                flag = " [module load in timed steps!]" if r["module_loads_in_timed_steps"] else ""
                flag += f" [{r['modules_compiled']} modules compiled in setup]" if r["modules_compiled"] else ""
                msg.append(f"{which} {r['particle_steps_per_s']:.3e} wall / {r['particle_steps_per_cpu_s']:.3e} cpu "
                           f"(share {r['cpu_share']:.2f}, import {r['import_s']:.1f} s, build + warm-up "
                           f"{r['build_s'] + r['warmup_s']:.1f} s){flag}")
            log(f"round {k + 1} {key}: " + ";  ".join(msg))
            save()
    report["complete"] = True
    report["machine"]["load_average_at_end"] = os.getloadavg()
    save()
    print_table(report)
    log(f"written: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
