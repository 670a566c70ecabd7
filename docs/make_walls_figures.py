"""Run the wall scenarios and draw the figures of docs/walls.md.

    .venv/bin/python docs/make_walls_figures.py [--out out/walls] [--figures docs/figures/walls] [--reuse]
                                                 [--only drum-spheres,drum-cubes,hopper,chute]

Runs, through the Python API, each on one CPU core (results folders under ``--out``):

* ``drum-spheres``: scenarios/drum-spheres.toml as it is (770 spheres, 2.5 s);
* ``drum-cubes``: scenarios/drum-cubes.toml as it is (288 cubes, 1.5 s);
* ``hopper-D24``, ``hopper-D30``, ``hopper-D36``: scenarios/hopper.toml with the meshes hopper-D24.stl,
  hopper.stl and hopper-D36.stl (outlets 24, 30 and 36 mm; scenarios/meshes/make_meshes.py), run past the gate's
  opening in steps of 0.2 s until less than 2 % of the mass is left above the outlet (or 3 s, or no mass has
  left for 0.4 s: a clogged outlet);
* ``chute``: scenarios/chute.toml as it is (900 spheres, 2 s).

Then the measurements (tracdem.analysis.walls) and the figures (PNG, matplotlib Agg) in ``--figures``:
``drum-spheres.png``, ``drum-cubes.png`` (the last frame seen along the axis, particles coloured by speed, the
fitted free surface), ``drum-angle.png`` (the angle against time), ``hopper-mass.png`` (mass in the hopper
against time, the fitted lines), ``hopper-beverloo.png`` (W against D: measured, fitted and Beverloo's
C = 0.58, k = 1.5), ``hopper-snapshot.png`` (a slice through the 30 mm hopper while it drains), ``chute.png``
(side and top views). The numbers go to ``<out>/summary.json`` and are printed. ``--reuse`` takes the results
folders of an earlier run instead of running again (their run times come from the earlier summary).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"
HOPPERS = {24: "meshes/hopper-D24.stl", 30: "meshes/hopper.stl", 36: "meshes/hopper-D36.stl"}
DRUM_AXIS = dict(axis_point=[0.0, 0.0, 0.0], axis=[0.0, 0.0, 1.0], up=[0.0, 1.0, 0.0])
STEADY_FROM = {"drum-spheres": 1.0, "drum-cubes": 0.7}  # s: the frames averaged for the angle


# ---------------------------------------------------------------------------------------------------------
# runs


def _simulation(sc):
    from tracdem.simulation import Simulation

    r = sc.run
    return Simulation(sc.scene, dt=r.dt, device=r.device, force_dt=r.force_dt, skin=r.skin, seed=r.seed,
                      output_interval=r.output_interval, sort_every=r.sort_every)


def _copy_meshes(sc, out: Path) -> None:
    """The mesh files a scenario names, next to the results folder's scenario.toml (as ``tracdem run`` does), so
    that ``tracdem resume`` finds them."""
    import shutil

    for w in sc.data.walls:
        f = getattr(w, "file", None)
        if f and not Path(f).is_absolute():
            (out / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(SCEN / f, out / f)


def run_file(sc, out: Path) -> dict:
    """Run a loaded scenario to its end_time into ``out``; returns the run's facts."""
    t0 = time.perf_counter()
    sim = _simulation(sc)
    sim.run(sc.run.end_time, out_dir=out, output_interval=sc.run.output_interval, vtk=False,
            scenario_text=sc.text, overwrite=True)
    _copy_meshes(sc, out)
    return {"wall_s": time.perf_counter() - t0, "steps": int(sim.step_count), "end_time": float(sim.time),
            "particles": int(sim.n_active), "dt": float(sim.dt)}


def hopper_scenario(D: int):
    from tracdem.io.scenario import parse_scenario

    path = SCEN / "hopper.toml"
    text = path.read_text(encoding="utf-8")
    text = text.replace('file = "meshes/hopper.stl"', f'file = "{HOPPERS[D]}"')
    text = re.sub(r'^title = ".*"$', f'title = "Conical hopper, {D} mm outlet (docs/make_walls_figures.py)"',
                  text, count=1, flags=re.M)
    return parse_scenario(text, source=str(path), path=path)


def run_hopper(D: int, out: Path, t_max: float = 3.0, chunk: float = 0.2, left: float = 0.02) -> dict:
    """Run a hopper until less than ``left`` of its mass is above the outlet (z > 0), or ``t_max``, or a clog."""
    from tracdem.analysis.walls import mass_above

    sc = hopper_scenario(D)
    t0 = time.perf_counter()
    sim = _simulation(sc)
    mass = sim.by_id("mass")
    t_open = float(sc.scene.walls[1].motion.times[0])

    def inside():
        return mass_above(sim.by_id("pos"), mass)

    m0 = inside()
    until, resume, history, clogged = t_open + 0.3, False, [], False
    while True:
        sim.run(until, out_dir=out, output_interval=sc.run.output_interval, vtk=False, scenario_text=sc.text,
                overwrite=not resume, resume=resume)
        resume = True
        m = inside()
        history.append((sim.time, m))
        done = m < left * m0
        stalled = len(history) >= 3 and history[-3][1] - m <= 1e-12
        if done or stalled or sim.time >= t_max - 1e-9:
            clogged = stalled and not done
            break
        until = min(t_max, sim.time + chunk)
    _copy_meshes(sc, out)
    return {"wall_s": time.perf_counter() - t0, "steps": int(sim.step_count), "end_time": float(sim.time),
            "particles": int(sim.n_active), "dt": float(sim.dt), "mass_left_fraction": m / m0,
            "clogged": bool(clogged), "D": D / 1000.0}


# ---------------------------------------------------------------------------------------------------------
# measurements


def _results(out: Path):
    from tracdem.io.results import open_results

    return open_results(out)


def _tops_above_centre(sc, frame) -> np.ndarray:
    """Per particle, how far it reaches above its centre along +y: the radius of a sphere, the highest vertex of
    a polyhedron."""
    from scipy.spatial.transform import Rotation

    p = frame.particles
    if not sc.scene.shapes:
        return p.radius
    verts = list(sc.shapes.values())[0].vertices
    rot = Rotation.from_quat(p.orientation)
    return np.array([np.max(rot[i].apply(verts)[:, 1]) for i in range(len(p.id))])


def _bed(frame) -> np.ndarray:
    """The particles of a frame that touch something (another particle or a wall): the bed, without the ones in
    flight (thrown by the lifters), which would set the highest surface of their bins."""
    c = frame.contacts
    touching = np.concatenate([c.i, c.j[c.j >= 0]])
    return np.isin(frame.particles.id, touching)


def surface_fit(sc, frame):
    from tracdem.analysis.walls import dynamic_angle_of_repose

    bed = _bed(frame)
    return dynamic_angle_of_repose(frame.particles.position[bed], _tops_above_centre(sc, frame)[bed], **DRUM_AXIS)


def drum_angles(name: str, out: Path) -> dict:
    from tracdem.io.scenario import load_scenario

    sc = load_scenario(SCEN / f"{name}.toml")
    res = _results(out)
    g = float(np.linalg.norm(sc.scene.gravity))
    times, angles, torque, gravity_torque = [], [], [], []
    for k in range(len(res)):
        fr = res.frame(k)
        if np.count_nonzero(_bed(fr)) < 10:  # the first frames: the particles still falling
            continue
        fit = surface_fit(sc, fr)
        times.append(float(fr.time))
        angles.append(fit.angle)
        # the particles' torque on the drum about its axis (z), from the frame's wall loads, and what a bed at
        # rest would give: its weight at its centre of mass, -M g x_cm
        torque.append(float(fr.extra["wall0_torque_z"]))
        p = fr.particles
        gravity_torque.append(-g * float(np.sum(p.mass * p.position[:, 0])))
    times, angles = np.array(times), np.array(angles)
    steady = times >= STEADY_FROM[name]
    return {"times": times.tolist(), "angles": angles.tolist(), "steady_from": STEADY_FROM[name],
            "angle_mean": float(angles[steady].mean()), "angle_std": float(angles[steady].std(ddof=1)),
            "n_frames": int(steady.sum()), "torque_z_mean": float(np.mean(np.array(torque)[steady])),
            "torque_z_std": float(np.std(np.array(torque)[steady], ddof=1)),
            "weight_torque_z_mean": float(np.mean(np.array(gravity_torque)[steady]))}


def packing_fraction(positions, radius: float, D: float, z0: float = 0.010, z1: float = 0.035,
                     margin: float = 0.008, n: int = 200_000, seed: int = 0) -> float:
    """The solid fraction of a monodisperse bed in the cone (half-angle 30 degrees, outlet D at z = 0) between z0
    and z1, more than ``margin`` from the cone's wall, by Monte Carlo: random points inside any sphere."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    t30 = math.tan(math.radians(30.0))
    r_top = 0.5 * D + z1 * t30 - margin / math.cos(math.radians(30.0))
    pts = np.column_stack([rng.uniform(-r_top, r_top, (3 * n, 2)), rng.uniform(z0, z1, 3 * n)])
    r_in = 0.5 * D + pts[:, 2] * t30 - margin / math.cos(math.radians(30.0))
    pts = pts[np.hypot(pts[:, 0], pts[:, 1]) < r_in][:n]
    dist, _ = cKDTree(positions).query(pts)
    return float(np.mean(dist < radius))


def hopper_measure(D: int, out: Path) -> dict:
    from tracdem.analysis.walls import discharge, mass_above

    sc = hopper_scenario(D)
    t_open = float(sc.scene.walls[1].motion.times[0])
    res = _results(out)
    t = np.asarray(res.times, float)
    m = np.array([mass_above(res.particles(k).position, res.particles(k).mass) for k in range(len(res))])
    fit = discharge(t, m)
    before = res.particles(res.index_at(t_open - 0.02))
    rho = sc.scene.materials[0].density
    r = float(before.radius[0])
    phi = packing_fraction(before.position, r, D / 1000.0)
    return {"times": t.tolist(), "mass": m.tolist(), "W": fit.rate, "fit_t": [fit.t_start, fit.t_end],
            "fit_intercept": fit.intercept, "fit_points": fit.n_points, "fit_rms": fit.rms, "M0": fit.mass_initial,
            "packing_fraction": phi, "rho_b": phi * rho, "d": 2 * r, "t_open": t_open}


# ---------------------------------------------------------------------------------------------------------
# figures


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _wall_mesh(sc, w: int):
    return sc.scene.walls[w].mesh


def _circles(ax, xy, r, c, norm, cmap="viridis"):
    from matplotlib.collections import EllipseCollection

    col = EllipseCollection(2 * r, 2 * r, np.zeros(len(r)), units="xy", offsets=xy, offset_transform=ax.transData,
                            cmap=cmap, norm=norm, linewidths=0.2, edgecolors="k")
    col.set_array(np.asarray(c))
    ax.add_collection(col)
    return col


def fig_drum(name: str, out: Path, angles: dict, figdir: Path) -> None:
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.colors import Normalize
    from scipy.spatial import ConvexHull
    from scipy.spatial.transform import Rotation

    from tracdem.io.scenario import load_scenario
    from tracdem.walls.motion import transform

    plt = _plt()
    sc = load_scenario(SCEN / f"{name}.toml")
    res = _results(out)
    fr = res.frame(-1)
    p = fr.particles
    speed = np.linalg.norm(p.velocity, axis=1)
    fit = surface_fit(sc, fr)
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    norm = Normalize(0.0, max(0.5, float(np.percentile(speed, 99))))
    order = np.argsort(p.position[:, 2])  # nearer the viewer (+z) drawn last
    if sc.scene.shapes:
        verts = list(sc.shapes.values())[0].vertices
        rot = Rotation.from_quat(p.orientation)
        polys = []
        for i in order:
            w = rot[i].apply(verts)[:, :2] + p.position[i, :2]
            polys.append(w[ConvexHull(w).vertices])
        col = PolyCollection(polys, cmap="viridis", norm=norm, linewidths=0.2, edgecolors="k")
        col.set_array(speed[order])
        ax.add_collection(col)
    else:
        col = _circles(ax, p.position[order, :2], p.radius[order], speed[order], norm)
    mesh = _wall_mesh(sc, 0)
    v = transform(mesh.vertices, sc.scene.walls[0].motion, float(fr.time))
    tri = mesh.triangles
    n = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    side = np.abs(n[:, 2]) < 1e-6 * np.linalg.norm(n, axis=1)
    segs = []
    for t in tri[side]:
        q = v[t][v[t][:, 2] < 0.025][:, :2]  # the edge at z = 0
        if len(q) == 2:
            segs.append(q)
    ax.add_collection(LineCollection(segs, colors="0.2", linewidths=1.5))
    ln = fit.line
    ax.plot(ln[:, 0], ln[:, 1], "r-", lw=2.0, label=f"fitted surface: {fit.angle:.1f}$^\\circ$")
    ax.plot(fit.bin_centres, fit.bin_tops, "r.", ms=6)  # (h, v) = (x, y) here: axis z through the origin, up y
    ax.set_aspect("equal")
    ax.set_xlim(-0.105, 0.105)
    ax.set_ylim(-0.105, 0.105)
    ax.set_xticks(np.arange(-0.1, 0.101, 0.05))
    ax.set_yticks(np.arange(-0.1, 0.101, 0.05))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    what = "cubes" if sc.scene.shapes else "spheres"
    ax.set_title(f"{name}: {len(p.id)} {what} at t = {fr.time:.2f} s, $\\omega$ = 2 rad/s\n"
                 f"dynamic angle of repose {angles['angle_mean']:.1f} $\\pm$ {angles['angle_std']:.1f}$^\\circ$ "
                 f"(t $\\geq$ {angles['steady_from']} s, {angles['n_frames']} frames)", fontsize=9)
    ax.legend(loc="upper left", fontsize=8)
    fig.colorbar(col, ax=ax, label="speed (m/s)", shrink=0.85)
    fig.tight_layout()
    fig.savefig(figdir / f"{name}.png", dpi=130)
    plt.close(fig)


def fig_drum_angle(all_angles: dict, figdir: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    for name, a in all_angles.items():
        (line,) = ax.plot(a["times"], a["angles"], ".-", label=f"{name}: {a['angle_mean']:.1f} $\\pm$ "
                                                                f"{a['angle_std']:.1f}$^\\circ$")
        ax.axvline(a["steady_from"], color=line.get_color(), ls=":", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("free-surface angle (deg)")
    ax.set_title("Rotating drum, 2 rad/s: the fitted surface's angle per frame (mean from the dotted line on)",
                 fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(figdir / "drum-angle.png", dpi=130)
    plt.close(fig)


def fig_hopper_mass(hop: dict, figdir: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for D, h in hop.items():
        t, m = np.array(h["times"]), np.array(h["mass"])
        (line,) = ax.plot(t, 1e3 * m, ".", ms=3, label=f"D = {D} mm: W = {1e3 * h['W']:.1f} g/s")
        tt = np.array(h["fit_t"])
        ax.plot(tt, 1e3 * (h["fit_intercept"] - h["W"] * tt), "-", color=line.get_color(), lw=2.5, alpha=0.6)
    ax.axvline(list(hop.values())[0]["t_open"], color="0.5", ls=":", lw=1)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("mass above the outlet (g)")
    ax.set_title("Hopper discharge (the gate opens at the dotted line);\nlines: the fits between 20 % and 80 % "
                 "discharged", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(figdir / "hopper-mass.png", dpi=130)
    plt.close(fig)


def fig_beverloo(hop: dict, bev, figdir: Path) -> None:
    from tracdem.analysis.walls import beverloo_rate

    plt = _plt()
    D = np.array([h["D"] for h in hop.values()])
    W = np.array([h["W"] for h in hop.values()])
    Dg = np.linspace(0.9 * D.min(), 1.1 * D.max(), 100)
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    ax.plot(1e3 * D, 1e3 * W, "ko", label="measured (20-80 % discharged)")
    ax.plot(1e3 * Dg, 1e3 * bev.rate(Dg), "r-", label=f"fit: C = {bev.C:.3f}, k = {bev.k:.2f}")
    ax.plot(1e3 * Dg, 1e3 * beverloo_rate(Dg, 0.58, 1.5, bev.rho_b, bev.d), "b--",
            label="Beverloo C = 0.58, k = 1.5")
    ax.set_xlabel("outlet diameter D (mm)")
    ax.set_ylabel("discharge rate W (g/s)")
    ax.set_title(f"W = C $\\rho_b$ $\\sqrt{{g}}$ (D - k d)$^{{5/2}}$, d = {1e3 * bev.d:.0f} mm, "
                 f"$\\rho_b$ = {bev.rho_b:.0f} kg/m$^3$ (measured), cone half-angle 30$^\\circ$", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(figdir / "hopper-beverloo.png", dpi=130)
    plt.close(fig)


def fig_hopper_snapshot(out: Path, h: dict, figdir: Path) -> None:
    from matplotlib.colors import Normalize

    from tracdem.walls.motion import transform

    plt = _plt()
    sc = hopper_scenario(30)
    res = _results(out)
    t_snap = 0.5 * (h["fit_t"][0] + h["fit_t"][1])
    fr = res.at(t_snap)
    p = fr.particles
    sl = np.abs(p.position[:, 1]) < 0.006
    speed = np.linalg.norm(p.velocity, axis=1)
    fig, ax = plt.subplots(figsize=(5.2, 6.0))
    norm = Normalize(0.0, max(0.5, float(np.percentile(speed[sl & (p.position[:, 2] > -0.1)], 99))))
    col = _circles(ax, p.position[sl][:, [0, 2]], p.radius[sl], speed[sl], norm, cmap="plasma")
    v = _wall_mesh(sc, 0).vertices
    for sgn in (1.0, -1.0):
        q = v[(np.abs(v[:, 1]) < 1e-9) & (sgn * v[:, 0] > 0)]
        q = q[np.argsort(q[:, 2])]
        ax.plot(q[:, 0], q[:, 2], "k-", lw=1.5)
    gate = transform(np.asarray(sc.scene.walls[1].vertices, float), sc.scene.walls[1].motion, float(fr.time))
    ax.plot(gate[[0, 1], 0], gate[[0, 1], 2], "-", color="0.4", lw=3, label="gate")
    ax.axhline(-0.1, color="0.4", lw=1)
    ax.set_aspect("equal")
    ax.set_xlim(-0.09, 0.12)
    ax.set_ylim(-0.105, 0.21)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(f"hopper, D = 30 mm, t = {fr.time:.2f} s: spheres with |y| < 6 mm", fontsize=9)
    ax.legend(fontsize=8, loc="upper right")
    fig.colorbar(col, ax=ax, label="speed (m/s)", shrink=0.8)
    fig.tight_layout()
    fig.savefig(figdir / "hopper-snapshot.png", dpi=130)
    plt.close(fig)


def fig_chute(out: Path, figdir: Path, t_snap: float = 1.2) -> dict:
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize

    from tracdem.io.scenario import load_scenario

    plt = _plt()
    sc = load_scenario(SCEN / "chute.toml")
    res = _results(out)
    fr = res.at(t_snap)
    p = fr.particles
    speed = np.linalg.norm(p.velocity, axis=1)
    x = p.position
    on = (x[:, 0] > 0.0) & (x[:, 0] < 0.433) & (x[:, 2] > -0.04)
    mesh = _wall_mesh(sc, 0)
    v, tri = mesh.vertices, mesh.triangles
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 6.4), layout="constrained")
    norm = Normalize(0.0, max(0.5, float(np.percentile(speed, 99))))
    for ax, (i, j), label in ((a1, (0, 2), "z (m)"), (a2, (0, 1), "y (m)")):
        order = np.argsort(x[:, 1] if j == 2 else x[:, 2])
        col = _circles(ax, x[order][:, [i, j]], p.radius[order], speed[order], norm, cmap="plasma")
        ax.add_collection(LineCollection(v[edges][:, :, [i, j]], colors="0.3", linewidths=0.6))
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel(label)
    a1.axhline(-0.05, color="0.4", lw=1)
    a1.axvline(0.8, color="0.4", lw=1)
    a1.set_xlim(-0.02, 0.82)
    a1.set_ylim(-0.06, 0.32)
    a2.set_xlim(-0.02, 0.82)
    a2.set_ylim(-0.2, 0.2)
    a1.set_title("side view", fontsize=9)
    a2.set_title("top view", fontsize=9)
    fig.suptitle(f"chute at t = {fr.time:.2f} s: {len(p.id)} spheres, {int(on.sum())} on the chute, mean speed "
                 f"there {speed[on].mean():.2f} m/s", fontsize=10)
    fig.colorbar(col, ax=[a1, a2], label="speed (m/s)", shrink=0.8)
    fig.savefig(figdir / "chute.png", dpi=130)
    plt.close(fig)
    return {"t": float(fr.time), "n": int(len(p.id)), "on_chute": int(on.sum()),
            "mean_speed_on_chute": float(speed[on].mean()), "max_speed_on_chute": float(speed[on].max())}


# ---------------------------------------------------------------------------------------------------------


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "walls")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures" / "walls")
    ap.add_argument("--reuse", action="store_true", help="take the results of an earlier run")
    ap.add_argument("--only", default="drum-spheres,drum-cubes,hopper,chute")
    a = ap.parse_args(argv)
    only = set(a.only.split(","))
    a.out.mkdir(parents=True, exist_ok=True)
    a.figures.mkdir(parents=True, exist_ok=True)
    summary_path = a.out / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    runs = summary.setdefault("runs", {})
    summary["machine"] = {"cpu": platform.processor() or platform.machine(), "cores_visible": os.cpu_count(),
                          "python": platform.python_version()}
    try:
        with open("/proc/cpuinfo") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        summary["machine"]["cpu"] = names[0] if names else summary["machine"]["cpu"]
    except OSError:
        pass
    from tracdem.io.scenario import load_scenario

    def save():
        summary_path.write_text(json.dumps(summary, indent=1))

    for name in ("drum-spheres", "drum-cubes", "chute"):
        if name in only and not a.reuse:
            print(f"running {name} ...", flush=True)
            runs[name] = run_file(load_scenario(SCEN / f"{name}.toml"), a.out / name)
            print(f"  {runs[name]}", flush=True)
            save()
    if "hopper" in only and not a.reuse:
        for D in HOPPERS:
            print(f"running hopper-D{D} ...", flush=True)
            runs[f"hopper-D{D}"] = run_hopper(D, a.out / f"hopper-D{D}")
            print(f"  {runs[f'hopper-D{D}']}", flush=True)
            save()

    angles = summary.setdefault("drum", {})
    for name in ("drum-spheres", "drum-cubes"):
        if name in only:
            angles[name] = drum_angles(name, a.out / name)
            fig_drum(name, a.out / name, angles[name], a.figures)
            a_ = angles[name]
            print(f"{name}: angle {a_['angle_mean']:.2f} +- {a_['angle_std']:.2f} deg; torque on the drum about z "
                  f"{a_['torque_z_mean']:.4f} +- {a_['torque_z_std']:.4f} N m (bed weight: "
                  f"{a_['weight_torque_z_mean']:.4f} N m)")
    if angles:
        fig_drum_angle({k: v for k, v in angles.items() if k in runs}, a.figures)
    if "hopper" in only:
        from tracdem.analysis.walls import beverloo_fit

        hop = {D: hopper_measure(D, a.out / f"hopper-D{D}") for D in HOPPERS}
        for D, h in hop.items():
            h["D"] = D / 1000.0
            print(f"hopper D = {D} mm: W = {h['W']:.4f} kg/s (fit {h['fit_t'][0]:.2f}-{h['fit_t'][1]:.2f} s), "
                  f"packing fraction {h['packing_fraction']:.3f}, rho_b = {h['rho_b']:.0f} kg/m^3")
        rho_b = float(np.mean([h["rho_b"] for h in hop.values()]))
        d = list(hop.values())[0]["d"]
        bev = beverloo_fit([h["D"] for h in hop.values()], [h["W"] for h in hop.values()], rho_b, d)
        print(f"Beverloo: C = {bev.C:.4f}, k = {bev.k:.4f}, relative residuals {np.round(bev.relative, 4)}")
        # each diameter alone, k held at 1.5: the C that Beverloo's usual k would need
        c_at_k = {D: beverloo_fit([h["D"]], [h["W"]], rho_b, d).C for D, h in hop.items()}
        print("C at k = 1.5, per diameter: " + ", ".join(f"{D} mm: {c:.3f}" for D, c in c_at_k.items()))
        summary["hopper"] = {str(D): {k: v for k, v in h.items() if k not in ("times", "mass")}
                             for D, h in hop.items()}
        summary["beverloo"] = {"C": bev.C, "k": bev.k, "rho_b": rho_b, "d": d, "relative": bev.relative.tolist(),
                               "residuals": bev.residuals.tolist(), "k_fixed": bev.k_fixed,
                               "D_over_d": [h["D"] / d for h in hop.values()],
                               "C_at_k_1.5": {str(D): c for D, c in c_at_k.items()}}
        fig_hopper_mass(hop, a.figures)
        fig_beverloo(hop, bev, a.figures)
        fig_hopper_snapshot(a.out / "hopper-D30", hop[30], a.figures)
    if "chute" in only:
        summary["chute"] = fig_chute(a.out / "chute", a.figures)
        print(f"chute: {summary['chute']}")
    save()
    print(f"figures in {a.figures}; numbers in {summary_path}")
    return summary


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
