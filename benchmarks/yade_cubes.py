"""The settled bed of cubes (``benchmarks/cubes.py``) in YADE 2023.02a (Debian package ``yade``), one thread.

Two roles in one file:
- imported by ``cubes.py --peers`` (or run as ``python benchmarks/yade_cubes.py [--n 2000] [--steps 40]
  [--lattice] [--work DIR]``; ``--lattice``: the unsettled start lattice, for a quick check, tests/test_peers.py):
  ``run_yade(bed, steps)`` writes a job file with the cached positions and orientations (at rest) and the
  parameters below to ``benchmarks/work/yade_cubes_N/``, runs ``yade -j1 -n -x benchmarks/yade_cubes.py job.json``
  (OMP_NUM_THREADS=1) and returns the parsed result: particle-steps/s = N S / wall time of ``O.run(S, True)``
  (timed inside YADE, after the warm-up steps), the CPU share, contacts per particle at the last step and the
  time by engine (``O.timingEnabled``, a few extra steps after the timed ones);
- run inside YADE (``yade`` is then in ``sys.modules``): builds and runs the bed. It finds ``peers`` through
  ``sys.argv[0]`` (YADE's launcher execs the script in its own globals: ``__file__`` is ``/usr/bin/yade``).

The YADE model: each cube is ``polyhedra_utils.polyhedra(mat, v=the 8 corners about the centroid)`` (YADE keeps
the axis-aligned cube's frame: ``GetOri()`` is the identity, mass rho L^3 and inertia rho L^5 / 6 as in tracdem),
placed with ``state.ori = Quaternion(w, x, y, z)`` of the cached orientation and ``state.pos`` its centroid (the
script checks the world vertices against tracdem's to 1e-12 m); the box is five ``utils.wall`` bodies (floor
y = 0, sense +1; x = 0, W and z = 0, W facing inwards); engines ``ForceResetter``, ``InsertionSortCollider([
Bo1_Polyhedra_Aabb, Bo1_Wall_Aabb], verletDist = skin / 2)``, ``InteractionLoop([Ig2_Wall_Polyhedra_PolyhedraGeom,
Ig2_Polyhedra_Polyhedra_PolyhedraGeom], [Ip2_PolyhedraMat_PolyhedraMat_PolyhedraPhys],
[Law2_PolyhedraGeom_PolyhedraPhys_Volumetric])``, ``NewtonIntegrator(gravity=(0, -9.81, 0), damping)``;
``O.dt`` = tracdem's step of the case.

Parameter mapping (what YADE can and cannot reproduce; Polyhedra_Ip2.cpp / Polyhedra_Ig2.cpp of YADE 2023.02a):
- normal: YADE's ``F_n = k_n V`` with ``1/k_n = 1/Y_1 + 1/Y_2``: ``young = 2 k_v = 1e8`` gives k_n = 5e7 N/m^3,
  identical to tracdem's volume law (particle-wall too: the wall has the same material).
- tangential: YADE's shear spring is ``k_s = Y P / 2`` in N/m, a constant per contact, where tracdem's is
  ``k_t,v A`` (A the contact area of that contact, changing with it). Mapped with the mean particle-particle
  contact area A_ref of tracdem's bed at its first timed step: ``poisson = 2 k_t,v A_ref / young``.
- friction: ``frictionAngle = atan(mu)`` (YADE's Coulomb limit is |F_s| <= tan(phi) |F_n|; one coefficient).
- damping: YADE's volumetric law has no viscous damping; the only dissipation is NewtonIntegrator's local
  (non-viscous) damping lambda. For one normal impact a linear spring with local damping gives
  e^2 = (1 - lambda) / (1 + lambda) (|F| adds to the restoring force on the way in, subtracts on the way out),
  so e = 0.5 maps to lambda = (1 - e^2) / (1 + e^2) = 0.6. It acts on every body's total force, also on a
  body at rest in the bed, so this is not the same dissipation as tracdem's per-contact dashpots; for a bed at
  rest it mostly damps the creep.
- YADE's contact area is not computed (``equivalentCrossSection = V / 1e-8``) and its normal comes from the
  intersection polyhedron (``FindNormal``), not from tracdem's vector area; the force on a contact is the same
  for the same V only up to that normal.
"""

from __future__ import annotations

import json
import math
import os
import re
import resource
import subprocess
import sys
import time
from pathlib import Path

# YADE runs this file with ``execfile(script, globals())`` of its launcher ``/usr/bin/yade``: ``__file__`` is then
# the launcher's and ``sys.path[0]`` is ``/usr/bin``, so neither finds this folder; ``sys.argv[0]`` is this file.
UNDER_YADE = "yade" in sys.modules and hasattr(__import__("builtins"), "O")
HERE = Path(sys.argv[0] if UNDER_YADE else __file__).resolve().parent
if str(HERE) not in sys.path:  # peers, cubes: also when this module is imported from elsewhere (the tests)
    sys.path.insert(0, str(HERE))

import peers  # noqa: E402

WORK = HERE / "work"
BINARIES = ("yade", "yade-2023.02a", "yadedaily")
TIMING_STEPS = 5
# tracdem's mean particle-particle contact area of the settled 2,000 bed (results/cubes.json, "mapping"): the
# shear-stiffness mapping of --lattice, whose bed has no contacts to measure it on
LATTICE_AREA_REF = 8.88e-6  # m^2


# =================================================================================================================
# host side (the project's Python)
def find_binary() -> str | None:
    return peers.find_binary(BINARIES)


def ensure_installed(log=print) -> str:
    """The YADE binary; installs the Debian package ``yade`` (apt-get, as root) when none is found."""
    return peers.ensure_installed(BINARIES, "yade", "YADE", log)


def yade_version(exe: str) -> str:
    try:
        out = subprocess.run([exe, "--version"], check=False, capture_output=True, text=True, timeout=120).stdout
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    m = re.search(r"Yade version:\s*(\S+)", out)
    return m.group(1) if m else out.strip().splitlines()[-1] if out.strip() else "unknown"


def yade_parameters(area_ref: float) -> dict:
    """The YADE material of the case (see the module docstring for the mapping)."""
    import cubes

    young = 2.0 * cubes.K_V
    k_s = cubes.K_TV * area_ref
    e = cubes.RESTITUTION
    return {"young": young, "poisson": 2.0 * k_s / young, "frictionAngle": math.atan(cubes.MU),
            "density": cubes.DENSITY, "damping": (1.0 - e * e) / (1.0 + e * e), "k_n": young / 2.0, "k_s": k_s,
            "area_ref_m2": area_ref}


def tracdem_area_ref(bed: dict) -> float:
    """Mean particle-particle contact area (m^2) of tracdem's bed at rest (one frame)."""
    import cubes

    sim = cubes.make_sim(bed, "cpu")
    return float(cubes.contact_summary(sim)["mean_contact_area_pp_m2"])


def _expected_vertices(bed: dict, count: int) -> list:
    import cubes
    from scipy.spatial.transform import Rotation

    v = cubes.cube().vertices
    out = []
    for k in range(min(count, bed["positions"].shape[0])):
        r = Rotation.from_quat(bed["orientations"][k]).as_matrix()
        out.append((bed["positions"][k] + v @ r.T).tolist())
    return out


def lattice_bed(n: int) -> dict:
    """The unsettled start lattice of n cubes (``cubes.lattice``, at rest, bounding spheres apart) with the case's
    step, in the form of a cached bed: a quick check that YADE runs (``--lattice``), no tracdem run needed."""
    import cubes

    pos, quat = cubes.lattice(n)
    length = cubes.footprint(n)
    return {"positions": pos, "orientations": quat, "length": length, "n": n,
            "dt": cubes.auto_dt(pos, quat, length), "cached": False}


def run_yade(bed: dict, steps: int, *, warmup: int = 5, area_ref: float | None = None, log=print,
             timeout: float = 3600.0, work: Path | None = None) -> dict:
    """Run the bed in YADE for ``warmup`` + ``steps`` (+ a few timing) steps; returns the parsed result. Files go
    to ``work`` (default ``benchmarks/work/yade_cubes_N/``)."""
    import cubes

    exe = ensure_installed(log)
    n = bed["positions"].shape[0]
    if area_ref is None:
        area_ref = tracdem_area_ref(bed)
    par = yade_parameters(area_ref)
    skin = 0.2 * cubes.cube().bounding_radius  # tracdem's default neighbour skin
    work = Path(work) if work is not None else WORK / f"yade_cubes_{n}"
    work.mkdir(parents=True, exist_ok=True)
    job = {
        "n": n, "side": cubes.SIDE, "length": bed["length"], "gravity": cubes.GRAVITY, "dt": bed["dt"],
        "steps": int(steps), "warmup": int(warmup), "timing_steps": TIMING_STEPS, "verlet_dist": 0.5 * skin,
        "material": par, "positions": bed["positions"].tolist(), "orientations": bed["orientations"].tolist(),
        "check_vertices": _expected_vertices(bed, 20), "result": str(work / "result.json"),
    }
    job_path = work / "job.json"
    job_path.write_text(json.dumps(job))
    result_path = Path(job["result"])
    if result_path.exists():
        result_path.unlink()
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [exe, "-j1", "-n", "-x", str(Path(__file__).resolve()), str(job_path)]
    load = os.getloadavg()[0]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with open(work / "yade.log", "w") as fh:
        proc = subprocess.run(cmd, check=False, cwd=work, stdout=fh, stderr=subprocess.STDOUT, env=env,
                              timeout=timeout)
    wall_total = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0 or not result_path.exists():
        tail = (work / "yade.log").read_text()[-3000:]
        raise RuntimeError(f"YADE failed (exit {proc.returncode}); end of {work / 'yade.log'}:\n{tail}")
    res = json.loads(result_path.read_text())
    res.update({"version": yade_version(exe), "command": " ".join(cmd), "process_wall_s": wall_total,
                "process_cpu_s": (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime),
                "load_average_1min_before": load, "mapping": par})
    return res


def main(argv=None) -> int:
    import argparse

    sys.path.insert(0, str(HERE))
    import cubes

    ap = argparse.ArgumentParser(description="the settled bed of cubes in YADE (uses the cached bed)")
    ap.add_argument("--n", type=int, default=cubes.DEFAULT_N)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--lattice", action="store_true",
                    help="the unsettled start lattice instead of the settled bed (no settling, no tracdem run; a "
                         "quick check that YADE runs, as in tests/test_peers.py: cubes falling, few contacts)")
    ap.add_argument("--area-ref", type=float, default=None,
                    help="contact area (m^2) of the shear-stiffness mapping (default: tracdem's mean on the bed; "
                         f"with --lattice {LATTICE_AREA_REF:.3g}, that of the settled 2,000 bed)")
    ap.add_argument("--work", default=None, help="folder for the job, log and result (default benchmarks/work/)")
    ap.add_argument("--out", default=None, help="JSON file for the result (default: print only)")
    a = ap.parse_args(argv)
    import warp as wp

    wp.config.quiet = True
    if a.lattice:
        bed = lattice_bed(a.n)
        area_ref = LATTICE_AREA_REF if a.area_ref is None else a.area_ref
    else:
        bed = cubes.load_bed(a.n, log=print)
        area_ref = a.area_ref
    res = run_yade(bed, a.steps, warmup=a.warmup, area_ref=area_ref, log=print, work=a.work)
    print(f"YADE {res['version']}: {res['n']} cubes, {res['steps']} steps in {res['wall_s']:.2f} s: "
          f"{res['particle_steps_per_s']:.3e} particle-steps/s (cpu share {res['cpu_share']:.2f}, load "
          f"{res['load_average_1min']:.2f}); {res['contacts_per_particle']:.2f} contacts per particle, wall "
          f"{res['wall_contacts_per_particle']:.3f}; vertex check {res['vertex_check_max_error_m']:.1e} m")
    print("time by engine (%): " + ", ".join(f"{k} {v:.1f}" for k, v in res["engine_percent"].items()))
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=2) + "\n")
    return 0


# =================================================================================================================
# inside YADE
def yade_main(job_path: str) -> None:  # pragma: no cover - runs under the yade launcher
    import builtins

    from yade import Quaternion, Vector3, polyhedra_utils, utils  # Quaternion, Vector3: minieigen
    from yade.wrapper import (
        Bo1_Polyhedra_Aabb,
        Bo1_Wall_Aabb,
        ForceResetter,
        Ig2_Polyhedra_Polyhedra_PolyhedraGeom,
        Ig2_Wall_Polyhedra_PolyhedraGeom,
        InsertionSortCollider,
        InteractionLoop,
        Ip2_PolyhedraMat_PolyhedraMat_PolyhedraPhys,
        Law2_PolyhedraGeom_PolyhedraPhys_Volumetric,
        NewtonIntegrator,
        PolyhedraMat,
    )

    O = builtins.O  # YADE's omega, put in builtins by the launcher
    try:  # Polyhedra_support.cpp warns "Unhandled switch case:0" about 5 times per candidate pair and step
        from yade import log as ylog

        ylog.setLevel("Default", ylog.ERROR)
    except Exception as exc:  # noqa: BLE001 - a YADE built without its logger
        print(f"yade_cubes: could not lower the log level ({exc})")
    job = json.loads(Path(job_path).read_text())
    p = job["material"]
    mat = PolyhedraMat(density=p["density"], young=p["young"], poisson=p["poisson"], frictionAngle=p["frictionAngle"])
    O.materials.append(mat)
    h = 0.5 * job["side"]
    corners = [(sx * h, sy * h, sz * h) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    t_build = time.perf_counter()
    bodies = []
    for (x, y, z), (qx, qy, qz, qw) in zip(job["positions"], job["orientations"]):
        b = polyhedra_utils.polyhedra(mat, v=corners)
        b.state.ori = Quaternion(qw, qx, qy, qz) * b.state.ori
        b.state.pos = Vector3(x, y, z)
        bodies.append(b)
    O.bodies.append(bodies)
    n = len(bodies)
    length = job["length"]
    O.bodies.append([utils.wall(0.0, axis=1, sense=1, material=mat),
                     utils.wall(0.0, axis=0, sense=1, material=mat), utils.wall(length, axis=0, sense=-1, material=mat),
                     utils.wall(0.0, axis=2, sense=1, material=mat), utils.wall(length, axis=2, sense=-1, material=mat)])
    build_s = time.perf_counter() - t_build
    # the same bodies as tracdem's: world vertices of the first cubes
    err = 0.0
    for k, expect in enumerate(job["check_vertices"]):
        b = O.bodies[k]
        world = [b.state.pos + b.state.ori * v for v in b.shape.v]
        for q in expect:
            err = max(err, min((w - Vector3(*q)).norm() for w in world))
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Polyhedra_Aabb(), Bo1_Wall_Aabb()], verletDist=job["verlet_dist"]),
        InteractionLoop([Ig2_Wall_Polyhedra_PolyhedraGeom(), Ig2_Polyhedra_Polyhedra_PolyhedraGeom()],
                        [Ip2_PolyhedraMat_PolyhedraMat_PolyhedraPhys()],
                        [Law2_PolyhedraGeom_PolyhedraPhys_Volumetric()]),
        NewtonIntegrator(damping=p["damping"], gravity=(0.0, -job["gravity"], 0.0)),
    ]
    O.dt = job["dt"]
    t_w = time.perf_counter()
    O.run(job["warmup"], True)
    warmup_s = time.perf_counter() - t_w
    load = os.getloadavg()[0]
    c0 = time.process_time()
    t0 = time.perf_counter()
    O.run(job["steps"], True)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    # contacts at the last timed step: interactions with a positive overlap volume
    n_pp = n_pw = 0
    n_inter = 0
    for i in O.interactions:
        if not i.isReal:
            continue
        n_inter += 1
        v = i.geom.penetrationVolume
        if not math.isnan(v) and v > 0.0 and i.geom.equivalentPenetrationDepth > 1e-18:
            if i.id1 < n and i.id2 < n:
                n_pp += 1
            else:
                n_pw += 1
    # time by engine: a few more steps with timing on
    O.timingEnabled = True
    for e in O.engines:
        e.execTime = 0
    t1 = time.perf_counter()
    O.run(job["timing_steps"], True)
    timing_wall = time.perf_counter() - t1
    eng = {}
    for e in O.engines:
        eng[type(e).__name__] = e.execTime * 1e-9  # ns -> s
    total = sum(eng.values()) or 1.0
    res = {"n": n, "steps": job["steps"], "warmup_steps": job["warmup"], "wall_s": wall, "cpu_s": cpu,
           "cpu_share": cpu / wall if wall > 0 else 0.0, "particle_steps_per_s": n * job["steps"] / wall,
           "us_per_step": wall / job["steps"] * 1e6, "load_average_1min": load, "build_s": build_s,
           "warmup_s": warmup_s, "dt": O.dt, "particle_contacts": n_pp, "wall_contacts": n_pw,
           "real_interactions": n_inter, "contacts_per_particle": 2.0 * n_pp / n, "wall_contacts_per_particle": n_pw / n,
           "us_per_contact_step": wall / job["steps"] / max(n_pp + n_pw, 1) * 1e6,
           "engine_s_per_step": {k: v / job["timing_steps"] for k, v in eng.items()},
           "engine_percent": {k: 100.0 * v / total for k, v in eng.items()},
           "timing_steps": job["timing_steps"], "timing_wall_s": timing_wall,
           "vertex_check_max_error_m": err, "threads": int(os.environ.get("OMP_NUM_THREADS", "0") or 0)}
    Path(job["result"]).write_text(json.dumps(res, indent=2) + "\n")
    print(f"yade_cubes: {n} cubes, {job['steps']} steps, {wall:.2f} s, {res['particle_steps_per_s']:.3e} p-steps/s, "
          f"{n_pp} + {n_pw} contacts", flush=True)


if UNDER_YADE:  # pragma: no cover - under the yade launcher
    yade_main(sys.argv[1])
elif __name__ == "__main__":
    raise SystemExit(main())
