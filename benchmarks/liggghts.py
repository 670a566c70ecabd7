"""The same settled-bed case in LIGGGHTS 3.8 (Debian package ``liggghts``, binary ``/usr/bin/liggghts``).

``run_liggghts(bed, steps)`` writes a data file with the cached positions (atoms at rest, type 1; type 2 is the
walls), an input script of the identical case and runs it on one process; it returns the parsed run summary:
"Loop time of X on 1 procs for S steps with N atoms" gives particle-steps/s = N S / X, together with the
breakdown (Pair, Neigh, Modify = walls + integration + gravity, ...), the neighbour list builds and the
particle-particle contacts per particle at the last step (``compute contact/atom``, both partners counted).

The case, as in benchmarks/README.md, "Warp CPU measurements": ``pair_style gran model hooke/stiffness
tangential history``; walls ``fix wall/gran model hooke/stiffness tangential history primitive type 2
xplane/yplane/zplane``; ``fix property/global`` per type pair: kn 5000, kt 2500, coefficientFriction 0.5,
gamman = 2 zeta sqrt(k_n/m_eff) (LIGGGHTS multiplies it by m_eff: 803.85 particle-particle, m_eff = m/2; 568.41
particle-wall, m_eff = m, for e = 0.5), gammat = gamman / 2; ``fix nve/sphere``, ``timestep 1e-5``,
``neighbor 0.0014 bin``, ``neigh_modify delay 0``. Type pair (2, 2) is never used (wall-wall); it gets the
particle-wall values.

Run as a script: ``python benchmarks/liggghts.py --sizes 1000 --steps 2000`` (uses the cached beds; ``--lattice``
the unsettled start lattice instead, a quick check as in tests/test_peers.py; ``--work DIR`` for the files).
"""

from __future__ import annotations

import os
import re
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import peers

import bed

WORK = bed.HERE / "work"
BINARIES = ("liggghts", "lmp_serial", "lmp_debian", "lmp")


def find_binary() -> str | None:
    return peers.find_binary(BINARIES)


def ensure_installed(log=print) -> str:
    """The LIGGGHTS binary; installs the Debian package ``liggghts`` (apt-get, as root) when none is found."""
    return peers.ensure_installed(BINARIES, "liggghts", "LIGGGHTS", log)
    log("LIGGGHTS not found: installing the Debian package 'liggghts' (apt-get)")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    sudo = [] if os.geteuid() == 0 else ["sudo"]
    subprocess.run(sudo + ["apt-get", "update", "-qq"], check=True, env=env)
    subprocess.run(sudo + ["apt-get", "install", "-y", "-qq", "liggghts"], check=True, env=env)
    exe = find_binary()
    if not exe:
        raise RuntimeError("apt-get installed 'liggghts' but no LIGGGHTS binary is on PATH")
    return exe


def lattice_bed(n: int) -> dict:
    """The unsettled start lattice of n spheres (``bed.lattice``), in the form of a cached bed: a quick check that
    LIGGGHTS runs (``--lattice``), no tracdem settling needed."""
    return {"positions": bed.lattice(n), "length": bed.footprint(n), "n": n, "cached": False}


def write_data(path: Path, positions, length: float) -> tuple[float, float]:
    """LIGGGHTS data file (atom_style granular: id type diameter density x y z); returns the box's y range."""
    n = positions.shape[0]
    pad = bed.DIAMETER
    y_hi = float(positions[:, 1].max()) + 4.0 * bed.DIAMETER
    lines = [f"LIGGGHTS data file: tracdem benchmark, settled bed of {n} spheres", "",
             f"{n} atoms", "2 atom types", "",
             f"{-pad:.17g} {length + pad:.17g} xlo xhi",
             f"{-pad:.17g} {y_hi:.17g} ylo yhi",
             f"{-pad:.17g} {length + pad:.17g} zlo zhi", "", "Atoms", ""]
    for k, (x, y, z) in enumerate(positions):
        lines.append(f"{k + 1} 1 {bed.DIAMETER:.17g} {bed.DENSITY:.17g} {x:.17g} {y:.17g} {z:.17g}")
    path.write_text("\n".join(lines) + "\n")
    return -pad, y_hi


def input_script(data_name: str, length: float, steps: int, warmup: int = 20, ranks: int = 1) -> str:
    g_pp, g_pw = bed.liggghts_gamman()
    kn, kt, mu = bed.K_N, bed.K_T, bed.MU
    wall = "wall/gran model hooke/stiffness tangential history primitive type 2"

    def pair(pp: float, pw: float) -> str:
        return f"{pp:.10g} {pw:.10g} {pw:.10g} {pw:.10g}"

    return f"""# tracdem benchmark: the identical settled bed (written by benchmarks/liggghts.py)
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
processors {ranks} 1 1

read_data {data_name}

neighbor {bed.SKIN:.10g} bin
neigh_modify delay 0

fix m1 all property/global kn peratomtypepair 2 {pair(kn, kn)}
fix m2 all property/global kt peratomtypepair 2 {pair(kt, kt)}
fix m3 all property/global gamman peratomtypepair 2 {pair(g_pp, g_pw)}
fix m4 all property/global gammat peratomtypepair 2 {pair(0.5 * g_pp, 0.5 * g_pw)}
fix m5 all property/global coefficientFriction peratomtypepair 2 {pair(mu, mu)}

pair_style gran model hooke/stiffness tangential history
pair_coeff * *

timestep {bed.DT:.10g}
fix gravi all gravity {bed.GRAVITY:.10g} vector 0.0 -1.0 0.0

fix wx0 all {wall} xplane 0.0
fix wx1 all {wall} xplane {length:.17g}
fix wy0 all {wall} yplane 0.0
fix wz0 all {wall} zplane 0.0
fix wz1 all {wall} zplane {length:.17g}

fix integr all nve/sphere

compute cn all contact/atom
compute cnsum all reduce sum c_cn
thermo_style custom step atoms ke c_cnsum
thermo {steps}
thermo_modify lost ignore norm no

# {warmup} warm-up steps (as tracdem's), then the timed run: its "Loop time" line is the one parsed
run {warmup}
run {steps}
"""


_LOOP = re.compile(r"Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
_OLD_SECTION = re.compile(r"^(\w+)\s+time \(%\) = ([\d.eE+-]+) \(([\d.eE+-]+)\)", re.M)
_NEW_SECTION = re.compile(r"^(\w+)\s*\|\s*([\d.eE+-]+)\s*\|\s*([\d.eE+-]+)\s*\|\s*([\d.eE+-]+)\s*\|"
                          r"\s*([\d.eE+-]+)\s*\|\s*([\d.eE+-]+)", re.M)
_BUILDS = re.compile(r"Neighbor list builds = (\d+)")
_VERSION = re.compile(r"LIGGGHTS \(Version ([^)]*)\)")


def parse_log(text: str) -> dict:
    loops = list(_LOOP.finditer(text))
    if not loops:
        raise RuntimeError("no 'Loop time of ...' line in the LIGGGHTS output")
    m = loops[-1]  # the timed run (the first is the warm-up)
    loop, procs, steps, atoms = float(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4))
    out = {"loop_time_s": loop, "procs": procs, "steps": steps, "atoms": atoms,
           "particle_steps_per_s": atoms * steps / loop if loop > 0 else float("nan")}
    tail = text[m.end():]
    sections = {}
    for name, t, pct in _OLD_SECTION.findall(tail):
        sections[name.lower()] = {"time_s": float(t), "percent": float(pct)}
    if not sections:
        for name, _mn, avg, _mx, _var, pct in _NEW_SECTION.findall(tail):
            sections[name.lower()] = {"time_s": float(avg), "percent": float(pct)}
    out["breakdown"] = sections
    b = _BUILDS.search(tail)
    out["neighbor_builds"] = int(b.group(1)) if b else None
    v = _VERSION.search(text)
    out["version"] = v.group(1) if v else None
    # the thermo line of the last step: step atoms ke c_cnsum
    rows = re.findall(r"^\s*(\d+)\s+(\d+)\s+([\d.eE+-]+)\s+([\d.eE+-]+)\s*$", text[: m.start()], re.M)
    if rows:
        step, n, ke, cn = rows[-1]
        out["final_step"] = int(step)
        out["kinetic_energy"] = float(ke)
        out["contacts_per_particle"] = float(cn) / max(int(n), 1)
        out["particles_left"] = int(n)
    return out


def run_liggghts(bed_rec: dict, steps: int, *, warmup: int = 20, log=print, keep: bool = True,
                 work: Path | None = None, ranks: int = 1) -> dict:
    """Run the case on the cached bed: ``warmup`` steps, then ``steps`` timed steps; returns the parsed summary of
    the timed run (see ``parse_log``). Files go to ``work`` (default ``benchmarks/work/bed_N/``). ``ranks`` > 1:
    ``mpirun -np ranks`` (Open MPI from the Debian package; LIGGGHTS decomposes the box between the ranks)."""
    exe = ensure_installed(log)
    pos = bed_rec["positions"]
    n = pos.shape[0]
    work = Path(work) if work is not None else WORK / f"bed_{n}"
    work.mkdir(parents=True, exist_ok=True)
    write_data(work / "bed.data", pos, bed_rec["length"])
    (work / "in.bench").write_text(input_script("bed.data", bed_rec["length"], steps, warmup, ranks))
    env = dict(os.environ, OMP_NUM_THREADS="1", OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    cmd = [exe, "-in", "in.bench", "-log", "log.lammps", "-echo", "none", "-nocite"]
    if ranks > 1:
        cmd = [shutil.which("mpirun") or "mpirun", "-np", str(ranks), "--bind-to", "core"] + cmd
    proc = subprocess.run(cmd, cwd=work, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    text = proc.stdout + "\n" + proc.stderr
    (work / "screen.txt").write_text(text)
    if proc.returncode != 0 or "ERROR" in text:
        err = [ln for ln in text.splitlines() if "ERROR" in ln]
        raise RuntimeError(f"LIGGGHTS failed (exit {proc.returncode}): {err[:3] or text[-2000:]}")
    out = parse_log(text)
    out["wall_s"] = wall
    out["cpu_share"] = cpu / wall  # the whole process (set-up included): below 1 when it had to wait for a core
    out["binary"] = exe
    out["workdir"] = str(work)
    if not keep:
        shutil.rmtree(work, ignore_errors=True)
    return out


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="1000")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--lattice", action="store_true",
                    help="the unsettled start lattice instead of the settled bed (no settling in tracdem; a quick "
                         "check that LIGGGHTS runs, as in tests/test_peers.py: spheres falling)")
    ap.add_argument("--work", default=None, help="folder for the data file, input and log (default benchmarks/work/)")
    a = ap.parse_args(argv)
    for n in [int(s) for s in a.sizes.split(",")]:
        rec = lattice_bed(n) if a.lattice else bed.load_bed(n)
        work = Path(a.work) / f"bed_{n}" if a.work else None
        r = run_liggghts(rec, a.steps, warmup=a.warmup, work=work)
        print(n, f"{r['particle_steps_per_s']:.3e} particle-steps/s", r["breakdown"], r.get("contacts_per_particle"))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    raise SystemExit(main())
