"""The peer-code scripts of the benchmarks run: ``benchmarks/liggghts.py`` (LIGGGHTS, spheres, ``make bench-peers``
via ``benchmarks/run.py --peers``) and ``benchmarks/yade_cubes.py`` (YADE, cubes, via ``benchmarks/cubes.py
--peers``), each for a few steps of a tiny unsettled bed (``--lattice``: no settling in tracdem, no cached bed),
when its peer's binary is on PATH (Debian packages ``liggghts`` and ``yade``); skipped, with the reason, when not.
Each run must exit 0 and print its timing line (particle-steps/s), which the test prints too (``pytest -s``)."""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
RATE = r"([0-9.]+e[+-]\d+) particle-steps/s"


def _binaries(script: str) -> tuple[str, ...]:
    """The script's ``BINARIES`` (the names it looks the peer up by), read without importing it."""
    for node in ast.parse((BENCH / script).read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "BINARIES" for t in node.targets):
            return tuple(ast.literal_eval(node.value))
    raise AssertionError(f"no BINARIES in benchmarks/{script}")


def _peer(script: str, label: str, package: str) -> str:
    names = _binaries(script)
    for name in names:
        exe = shutil.which(name)
        if exe:
            return exe
    pytest.skip(f"{label} not installed: none of {', '.join(names)} on PATH (Debian: apt-get install {package})")


def _run(args: list[str], timeout: float) -> subprocess.CompletedProcess:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, *args], cwd=BENCH, capture_output=True, text=True, timeout=timeout,
                          env=env)
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def test_liggghts_script_runs(tmp_path):
    _peer("liggghts.py", "LIGGGHTS", "liggghts")
    n, steps = 125, 1000
    proc = _run(["liggghts.py", "--lattice", "--sizes", str(n), "--warmup", "2000", "--steps", str(steps),
                 "--work", str(tmp_path)], timeout=120)
    m = re.search(rf"^{n} {RATE}", proc.stdout, re.M)
    assert m, proc.stdout
    assert float(m.group(1)) > 0.0
    screen = (tmp_path / f"bed_{n}" / "screen.txt").read_text()
    assert f"for {steps} steps with {n} atoms" in screen
    print(f"\nLIGGGHTS, {n} spheres (lattice), {steps} steps: {m.group(1)} particle-steps/s")


def test_yade_script_runs(tmp_path):
    _peer("yade_cubes.py", "YADE", "yade")
    n, steps = 16, 20
    # 6,000 warm-up steps: the lowest cubes of the lattice reach the floor (a few wall contacts at the timed steps)
    proc = _run(["yade_cubes.py", "--lattice", "--n", str(n), "--warmup", "6000", "--steps", str(steps),
                 "--work", str(tmp_path)], timeout=300)
    m = re.search(rf"^YADE (\S+): {n} cubes, {steps} steps in [0-9.]+ s: {RATE}", proc.stdout, re.M)
    assert m, proc.stdout + (tmp_path / "yade.log").read_text()[-3000:]
    assert "time by engine (%)" in proc.stdout
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["n"] == n and res["steps"] == steps and res["particle_steps_per_s"] > 0.0
    assert res["vertex_check_max_error_m"] < 1e-9  # YADE's bodies are tracdem's
    print(f"\nYADE {m.group(1)}, {n} cubes (lattice), {steps} steps: {m.group(2)} particle-steps/s; "
          f"{res['wall_contacts_per_particle']:.3f} wall contacts per particle")


def test_yade_script_finds_its_folder_under_the_launcher(tmp_path):
    """Without YADE: the script executed as YADE's launcher does (``execfile(script, globals())`` of
    ``/usr/bin/yade``: ``__file__`` is the launcher's, ``sys.path[0]`` its folder, ``sys.argv[0]`` the script, ``yade``
    imported, ``O`` in builtins) gets past its own imports (``peers``: the ModuleNotFoundError of YADE 2023.02a)
    and stops only at YADE's classes, which the stand-in module lacks."""
    script = BENCH / "yade_cubes.py"
    code = f"""
import builtins, sys, types
sys.modules["yade"] = types.ModuleType("yade")
builtins.O = object()
sys.path[0] = "/usr/bin"
sys.argv = [{str(script)!r}, {str(tmp_path / "job.json")!r}]
g = {{"__name__": "__main__", "__file__": "/usr/bin/yade"}}
try:
    exec(compile(open(sys.argv[0]).read(), sys.argv[0], "exec"), g)
except ImportError as exc:
    print("ImportError:", getattr(exc, "name", None), exc)
print("peers imported:", "peers" in sys.modules, "HERE:", g.get("HERE"))
"""
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "No module named 'peers'" not in proc.stdout
    assert f"peers imported: True HERE: {BENCH}" in proc.stdout, proc.stdout
    assert "cannot import name 'Quaternion'" in proc.stdout, proc.stdout
