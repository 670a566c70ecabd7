"""Shared pieces of the sweep tests (imported as ``sweep_cases``): a tiny base scenario (27 spheres settling in
a box, 2000 steps), its 2 x 2 grid of particle-particle friction and restitution, a run made by hand, and a
bitwise comparison of results files."""

from __future__ import annotations

import json
import time
from pathlib import Path

import h5py
import numpy as np

BASE = """\
title = "sweep test: 27 spheres settling in a box"

[simulation]
end_time = {end}
output_interval = 0.02
dt = {dt}
vtk = false

[[materials]]
name = "grain"
density = 2000.0

[contact.particle_particle]
k_n = 5000.0
k_t = 2500.0
restitution = {e}
friction_kinetic = {mu}

[contact.particle_wall]
k_n = 5000.0
k_t = 2500.0
restitution = 0.5
friction_kinetic = 0.5

[[particles]]
material = "grain"
radius = 0.007
lattice = {{ lo = [0.0, 0.0, 0.0], hi = [0.045, 0.045, 0.045], spacing = 0.0145, jitter = 0.5 }}

[[walls]]
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.045, 0.2, 0.045]
"""

END = 0.2  # s: 2000 steps
MUS = (0.0, 0.5)
ES = (1.0, 0.5)

GRID_SWEEP = """\
title = "2 x 2 grid"
base = "base.toml"

[grid]
"contact.particle_particle.friction_kinetic" = [0.0, 0.5]
"contact.particle_particle.restitution" = [1.0, 0.5]
"""


def grid_name(mu: float, e: float) -> str:
    def f(x: float) -> str:
        t = repr(float(x))
        return t[:-2] if t.endswith(".0") else t

    return f"friction_kinetic={f(mu)}_restitution={f(e)}"


def base_text(mu: float = 0.5, e: float = 0.5, end: float = END, dt: float = 1e-4) -> str:
    return BASE.format(mu=repr(float(mu)), e=repr(float(e)), end=repr(float(end)), dt=repr(float(dt)))


def write_grid_sweep(folder: Path, end: float = END) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(base_text(end=end))
    path = folder / "grid.sweep.toml"
    path.write_text(GRID_SWEEP)
    return path


def run_one(text: str, out_dir: Path) -> Path:
    """One run made by hand, as ``tracdem run`` makes it."""
    from tracdem.io.scenario import parse_scenario
    from tracdem.simulation import Simulation

    sc = parse_scenario(text)
    r = sc.run
    sim = Simulation(sc.scene, dt=r.dt, device="cpu", force_dt=r.force_dt, skin=r.skin, seed=r.seed,
                     output_interval=r.output_interval)
    sim.run(r.end_time, out_dir=out_dir, output_interval=r.output_interval, checkpoint_interval=r.checkpoint_every,
            vtk=r.vtk, scenario_text=sc.text)
    return out_dir


def _datasets(f: h5py.File) -> dict[str, np.ndarray]:
    out = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and name.split("/")[0] in ("frames", "particles", "contacts", "static"):
            out[name] = obj[()]

    f.visititems(visit)
    return out


def assert_same_results(a: Path, b: Path) -> None:
    """Every frame, particle, contact and static array of two results folders is bitwise the same."""
    with h5py.File(Path(a) / "results.h5", "r") as fa, h5py.File(Path(b) / "results.h5", "r") as fb:
        da, db = _datasets(fa), _datasets(fb)
    assert sorted(da) == sorted(db)
    assert da["frames/step"].size > 2
    for name in da:
        x, y = np.asarray(da[name]), np.asarray(db[name])
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), f"{name} differs"


def status(folder: Path) -> dict:
    try:
        return json.loads((Path(folder) / "status.json").read_text())
    except (OSError, ValueError):
        return {}


def wait_for(predicate, timeout: float, what: str, every: float = 0.05):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")
