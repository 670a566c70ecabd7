"""``make check-gpu``: correctness and speed on the first CUDA device in one run, one summary at the end.

1. the kernel tests on cuda:0 (``TRACDEM_TEST_DEVICES=cuda:0``): verification, engine, walls and threads; the
   polyhedron tests only with ``--polyhedra`` (each polyhedron kernel variant takes 5-8 minutes to build through
   NVRTC on a fresh machine);
2. repeatability: the 8,000-sphere bed twice on cuda:0, 2,000 steps each: bitwise the same (the force gather has
   no atomics; cells are sorted after the binning), and against the CPU to rounding;
3. speed: the settled sphere beds (``benchmarks/run.py --device cuda:0``) and, with ``--cubes``, the 2,000-cube
   bed (``benchmarks/cubes.py``).

Each part has its own time limit; the whole run stays under ``--budget`` seconds (default 480) and prints what
it skipped for want of time.

    python benchmarks/check_gpu.py [--budget 480] [--polyhedra] [--cubes]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _run(cmd: list[str], timeout: float, env: dict | None = None) -> tuple[int, str, float]:
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=max(1.0, timeout),
                           env=dict(os.environ, **(env or {})))
        return p.returncode, p.stdout + p.stderr, time.perf_counter() - t0
    except subprocess.TimeoutExpired as e:
        out = (e.stdout or b"").decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
        return 124, out + f"\n(timed out after {timeout:.0f} s)", time.perf_counter() - t0


def repeatability(steps: int = 2000) -> dict:
    sys.path.insert(0, str(HERE))
    import numpy as np

    import bed
    from tracdem import Simulation

    rec = bed.load_bed(8000)
    out = {}
    states = []
    for dev in ("cuda:0", "cuda:0", "cpu"):
        sim = Simulation(bed.make_scene(rec["positions"], rec["length"]), dt=bed.DT, skin=bed.SKIN, device=dev,
                         threads=1)
        t0 = time.perf_counter()
        sim.step(steps)
        states.append(np.concatenate([sim.by_id(k).ravel() for k in ("pos", "vel", "omega")]))
        out.setdefault("seconds", []).append(time.perf_counter() - t0)
    out["cuda_runs_bitwise_equal"] = bool(np.array_equal(states[0], states[1]))
    out["cuda_vs_cpu_max_abs_diff"] = float(np.max(np.abs(states[0] - states[2])))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--budget", type=float, default=480.0)
    ap.add_argument("--polyhedra", action="store_true")
    ap.add_argument("--cubes", action="store_true")
    a = ap.parse_args(argv)
    t_end = time.perf_counter() + a.budget
    import warp as wp

    wp.config.quiet = True
    if not wp.is_cuda_available():
        print("check-gpu: no CUDA device on this machine; nothing run")
        return 2
    summary: dict = {"device": wp.get_device("cuda:0").name}
    py = sys.executable
    tests = ["tests/verification", "tests/engine", "tests/walls", "tests/test_cuda_codegen.py"]
    if a.polyhedra:
        tests.append("tests/polyhedra")
    code, text, secs = _run([py, "-m", "pytest", "-q", "-x", *tests], 0.45 * a.budget,
                            {"TRACDEM_TEST_DEVICES": "cuda:0"})
    summary["tests"] = {"exit": code, "seconds": round(secs, 1), "last_line": text.strip().splitlines()[-1:]}
    left = t_end - time.perf_counter()
    if left > 60:
        try:
            summary["repeatability"] = repeatability()
        except Exception as e:  # noqa: BLE001 - report and go on
            summary["repeatability"] = {"error": f"{type(e).__name__}: {e}"}
    else:
        summary["repeatability"] = "skipped: no time left"
    left = t_end - time.perf_counter()
    if left > 60:
        code, text, secs = _run([py, "benchmarks/run.py", "--device", "cuda:0", "--sizes", "8000,64000",
                                 "--rounds", "3", "--out", "benchmarks/results/gpu-spheres.json"], left - 30)
        summary["spheres"] = {"exit": code, "seconds": round(secs, 1), "output": text.strip().splitlines()[-8:]}
    else:
        summary["spheres"] = "skipped: no time left"
    left = t_end - time.perf_counter()
    if a.cubes and left > 60:
        code, text, secs = _run([py, "benchmarks/cubes.py", "--device", "cuda:0", "--rounds", "3"], left - 10)
        summary["cubes"] = {"exit": code, "seconds": round(secs, 1), "output": text.strip().splitlines()[-8:]}
    print(json.dumps(summary, indent=1))
    ok = summary["tests"]["exit"] == 0 and isinstance(summary["repeatability"], dict) and \
        summary["repeatability"].get("cuda_runs_bitwise_equal", False)
    print("check-gpu:", "ok" if ok else "FAILED (see above)")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
