"""Running the paper's scenario files for a case: locating them, reduced (quick) variants, one run each.

``run_scenario(path, out_dir, modify=...)`` loads a scenario file, optionally rewrites its TOML data (the quick
variants: fewer particles, shorter time), runs it with ``Simulation.run`` to ``end_time`` and writes
``results.h5`` (no VTK) and the ``scenario.toml`` that actually ran into ``out_dir``. A modified scenario keeps
the file's path, so relative paths in it still resolve.

Helpers to read what the cases need from a frame: ``pair_contacts`` (particle-particle contacts with force,
area and traction), ``network_measures`` (the contact with the largest force against the one with the largest
traction, Spearman, top-10 % Jaccard, where the largest forces and tractions sit in the slide box).
"""

from __future__ import annotations

import copy
import math
import os
import platform
import re
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

#: the project's root (scenarios/, docs/) for an editable install or a checkout
ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"


def _default_log(message: str) -> None:
    print(message, flush=True)


#: where the cases report progress (the command sets a rich console)
LOG: list[Callable[[str], None]] = [_default_log]


def log(message: str) -> None:
    LOG[0](message)


def scenario_path(name: str) -> Path:
    """``scenarios/<name>`` of the project (``name`` with or without ``.toml``)."""
    p = SCENARIOS / (name if name.endswith(".toml") else f"{name}.toml")
    if not p.is_file():
        raise FileNotFoundError(f"scenario file {p} not found (the reproduce cases run from a checkout)")
    return p


def machine() -> str:
    """A one-line description of this machine: CPU model, cores, OS, Python and Warp versions."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import warp as wp

        warp = f"warp {wp.config.version}"
    except Exception:  # pragma: no cover - warp is a dependency
        warp = "warp ?"
    return (f"{cpu}, {os.cpu_count()} cores (one used: Warp CPU kernels run serially), {platform.system()}, "
            f"Python {platform.python_version()}, {warp}, device cpu")


# ---------------------------------------------------------------------------------------------- TOML out
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write {v!r} to TOML")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def toml_dumps(data: dict, header: str = "") -> str:
    """TOML text of the data of a scenario file (tables, arrays of tables, numbers, strings, booleans, arrays).
    ``header``: comment lines put first."""
    lines = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []
    plain = {k: v for k, v in data.items() if not isinstance(v, dict) and not _table_array(v)}
    lines += [f"{_key(k)} = {_toml_value(v)}" for k, v in plain.items()]

    def table(prefix: str, tab: dict) -> None:
        simple = {k: v for k, v in tab.items() if not isinstance(v, dict) and not _table_array(v)}
        lines.append("")
        lines.append(f"[{prefix}]")
        lines.extend(f"{_key(k)} = {_toml_value(v)}" for k, v in simple.items())
        for k, v in tab.items():
            if isinstance(v, dict):
                table(f"{prefix}.{_key(k)}", v)
            elif _table_array(v):
                for item in v:
                    lines.append("")
                    lines.append(f"[[{prefix}.{_key(k)}]]")
                    lines.extend(f"{_key(kk)} = {_toml_value(vv)}" for kk, vv in item.items())

    for k, v in data.items():
        if isinstance(v, dict):
            table(_key(k), v)
        elif _table_array(v):
            for item in v:
                lines.append("")
                lines.append(f"[[{_key(k)}]]")
                lines.extend(f"{_key(kk)} = {_toml_value(vv)}" for kk, vv in item.items())
    return "\n".join(lines) + "\n"


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_value(k)


def _table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


# ---------------------------------------------------------------------------------------------- running
def load_variant(path: Path, modify: Callable[[dict], None] | None = None, note: str = ""):
    """The scenario of ``path``, with its TOML data changed in place by ``modify`` (None: as it is)."""
    from tracdem.io.scenario import load_scenario, parse_scenario

    path = Path(path)
    if modify is None:
        return load_scenario(path)
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data = copy.deepcopy(data)
    modify(data)
    header = (f"Reduced (--quick) variant of {path.name}, written by tracdem reproduce."
              + (f"\n{note}" if note else "")
              + f"\nThe full scenario, with its comments, is scenarios/{path.name}.")
    return parse_scenario(toml_dumps(data, header), source=f"{path} (quick variant)", path=path)


class _Progress:
    def __init__(self, label: str, every: float = 20.0):
        self.label, self.every, self.last = label, every, time.perf_counter()

    def __call__(self, p: Any) -> None:
        now = time.perf_counter()
        if now - self.last >= self.every:
            self.last = now
            log(f"  {self.label}: t = {p.time:.3f} / {p.end_time:.3g} s, {p.n_particles} particles, "
                f"{p.n_contacts} contacts, {p.steps_per_second:,.0f} steps/s")


def run_scenario(path: Path, out_dir: Path, *, modify: Callable[[dict], None] | None = None, note: str = "",
                 output_interval: float | None = None, device: str | None = None) -> dict[str, Any]:
    """Run the scenario file ``path`` (changed by ``modify``) to its end time; results in ``out_dir``.

    Returns ``{"out_dir", "dt", "steps", "wall_time" (s), "particle_steps_per_s", "end_time", "title"}``.
    """
    import warp as wp

    wp.config.log_level = getattr(wp, "LOG_WARNING", 30)
    from tracdem.simulation import Simulation

    sc = load_variant(path, modify, note)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    interval = output_interval or sc.run.output_interval
    sim = Simulation(sc.scene, dt=sc.run.dt, device=device or sc.run.device, force_dt=sc.run.force_dt,
                     skin=sc.run.skin, seed=sc.run.seed, output_interval=interval, sort_every=sc.run.sort_every,
                     threads=sc.run.threads)
    (out_dir / "scenario.toml").write_text(sc.text, encoding="utf-8")
    log(f"  {path.name}{' (quick)' if modify else ''}: up to {sc.scene.capacity} particles, dt = {sim.dt:.3g} s, "
        f"until {sc.run.end_time:g} s -> {out_dir}")
    t0 = time.perf_counter()
    sim.run(sc.run.end_time, out_dir=out_dir, output_interval=interval, checkpoint_interval=sc.run.end_time,
            vtk=False, scenario_text=sc.text, progress=_Progress(path.stem), overwrite=True)  # the case's own folder
    wall = time.perf_counter() - t0
    (out_dir / "checkpoint.h5").unlink(missing_ok=True)
    return {"out_dir": out_dir, "dt": sim.dt, "steps": sim.step_count, "wall_time": wall,
            "end_time": sc.run.end_time, "title": sc.title}


# ---------------------------------------------------------------------------------------------- measures
def pair_contacts(frame) -> dict[str, np.ndarray]:
    """The particle-particle contacts of a frame: ``index`` (rows of the contact table), ``force`` (|F|, N),
    ``area`` (m^2), ``traction`` (|F|/A, Pa; NaN where A = 0), ``point`` (m), ``kind``, ``depth`` (m)."""
    from tracdem.analysis.quantities import contact_values

    c = frame.contacts
    k = np.flatnonzero(np.asarray(c.j) >= 0)
    return {"index": k, "force": contact_values(frame, "force")[k], "area": np.asarray(c.area, float)[k],
            "traction": contact_values(frame, "traction")[k],
            "point": np.asarray(c.point, float).reshape(-1, 3)[k],
            "kind": np.asarray(c.kind)[k], "depth": np.asarray(c.depth, float)[k],
            "i": np.asarray(c.i)[k], "j": np.asarray(c.j)[k]}


def surface_height(frame, x: np.ndarray, *, bin_width: float = 0.02) -> np.ndarray:
    """Height (m) of the free surface above each ``x``: the highest particle top (centre + bounding radius) in
    the ``bin_width`` wide column around it."""
    p = frame.particles
    px = np.asarray(p.position, float)[:, 0]
    top = np.asarray(p.position, float)[:, 1] + np.asarray(p.radius, float)
    out = np.full(np.shape(x), np.nan)
    for n, xv in enumerate(np.asarray(x, float).reshape(-1)):
        sel = np.abs(px - xv) <= 0.5 * bin_width
        out.flat[n] = top[sel].max() if sel.any() else np.nan
    return out


def network_measures(frame, *, corner: tuple[float, float] | None = None, fraction: float = 0.1) -> dict[str, Any]:
    """Force against traction over the particle-particle contacts of a frame.

    ``same_max``: the contact with the largest force is the one with the largest traction; ``spearman``,
    ``jaccard``: rank correlation and top-``fraction`` overlap (``tracdem.analysis.stats``);
    ``max_force_traction_rank``: the percentile of the largest-force contact's traction among all tractions (0
    lowest, 1 highest);
    ``force_area_spearman``. With ``corner`` (x, y) of the slide box: the mean distance (m, in the x-y plane) of
    the top-``fraction`` force contacts, of the top-``fraction`` traction contacts and of all contacts from it, and
    the median depth below the free surface (m) of each set; ``face_face_traction`` and ``other_traction``: mean
    traction of face-face contacts and of the others (edge, vertex); ``top_traction_non_face``: the share of
    non-face-face contacts among the top traction contacts, ``all_non_face`` among all.
    """
    from tracdem.analysis.stats import spearman, top_fraction_jaccard, top_indices

    pc = pair_contacts(frame)
    f, t = pc["force"], pc["traction"]
    ok = np.isfinite(t)
    out: dict[str, Any] = {"n_pair_contacts": int(f.size)}
    if f.size < 2 or ok.sum() < 2:
        return out | {"same_max": True, "spearman": math.nan, "jaccard": math.nan}
    f, t, pts, kind, area = f[ok], t[ok], pc["point"][ok], pc["kind"][ok], pc["area"][ok]
    kf, kt = int(np.argmax(f)), int(np.argmax(t))
    out.update(same_max=bool(kf == kt), max_force=float(f[kf]), max_traction=float(t[kt]),
               traction_at_max_force=float(t[kf]), force_at_max_traction=float(f[kt]),
               area_at_max_force=float(area[kf]), area_at_max_traction=float(area[kt]),
               max_force_traction_rank=float(np.mean(t < t[kf])),
               spearman=spearman(f, t), jaccard=top_fraction_jaccard(f, t, fraction),
               force_area_spearman=spearman(f, area), mean_area=float(area.mean()))
    if corner is not None:
        top_f, top_t = top_indices(f, fraction), top_indices(t, fraction)
        dist = np.hypot(pts[:, 0] - corner[0], pts[:, 1] - corner[1])
        depth = surface_height(frame, pts[:, 0]) - pts[:, 1]
        face = kind == 2  # CONTACT_KINDS[2] == "face-face"
        out.update(corner_distance_top_force=float(dist[top_f].mean()),
                   corner_distance_top_traction=float(dist[top_t].mean()),
                   corner_distance_all=float(dist.mean()),
                   surface_depth_top_force=float(np.nanmedian(depth[top_f])),
                   surface_depth_top_traction=float(np.nanmedian(depth[top_t])),
                   surface_depth_all=float(np.nanmedian(depth)),
                   face_face_traction=float(t[face].mean()) if face.any() else math.nan,
                   other_traction=float(t[~face].mean()) if (~face).any() else math.nan,
                   face_face_fraction=float(face.mean()),
                   top_traction_non_face=float(np.mean(~face[top_t])), all_non_face=float(np.mean(~face)))
    return out
