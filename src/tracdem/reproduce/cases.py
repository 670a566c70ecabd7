"""The registry of the paper's cases: each runs its scenario file(s), draws its figures and checks its claims.

A ``Case`` couples ``measure(out_dir, quick) -> (measured, figures, notes)`` (the simulation and the figures)
with ``check(measured, quick) -> [Claim]`` (the verdicts), so that a check can be fed a perturbed result.
``run_case(case, out_dir, quick)`` times both and returns a ``CaseResult``; an exception in the run becomes a
failed case with its message (the other cases still run).
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from tracdem.reproduce.claims import CaseResult


@dataclass(frozen=True)
class Case:
    """One reproducible result of the paper."""

    name: str
    title: str
    paper_section: str
    scenarios: tuple[str, ...]
    measure: Callable[[Path, bool], tuple[dict, list[Path], list[str]]]
    check: Callable[[dict, bool], list]
    full_cost: str  # the full version's cost on one CPU core, in words
    quick_cost: str


def _lazy(module: str, name: str) -> Callable:
    def call(*args, **kwargs):
        import importlib

        return getattr(importlib.import_module(f"tracdem.reproduce.{module}"), name)(*args, **kwargs)

    call.__name__ = name
    return call


CASES: dict[str, Case] = {c.name: c for c in (
    Case("hertz", "Hertz background: F, A, V, P_mean against d, and the subsurface shear stress", "2.1.1",
         (), _lazy("hertz", "measure"), _lazy("hertz", "check"), "seconds", "seconds"),
    Case("binary-stacks", "Binary cube stacks: vertical, overhang, topple", "4.2.1",
         ("binary-stack-vertical.toml", "binary-stack-overhang.toml", "binary-stack-topple.toml"),
         _lazy("stacks", "measure"), _lazy("stacks", "check"), "about 20 s (the quick case is the full case)",
         "about 20 s"),
    Case("septenary", "Septenary system: seven cubes dropped into a container", "4.2.2", ("septenary.toml",),
         _lazy("septenary", "measure"), _lazy("septenary", "check"),
         "about 10 s (the quick case is the full case)",
         "about 10 s"),
    Case("spheres-4-cases", "Spheres in the slide box: conservative, damped, frictional, both", "4.1",
         ("spheres-conservative.toml", "spheres-damped-frictionless.toml", "spheres-undamped-frictional.toml",
          "spheres-damped-frictional.toml"),
         _lazy("spheres", "measure"), _lazy("spheres", "check"), "about a minute", "about 20 s"),
    Case("cubes-slide-box", "Cubes filling the slide box (about 1150 cubes after 2 s)",
         "4 (figure force_traction_chains)",
         ("cubes-slide-box.toml",), _lazy("slidebox", "measure_cubes"), _lazy("slidebox", "check_cubes"),
         "about 10 minutes", "about 1 minute"),
    Case("large-network", "Large force and traction networks: 2000 cubes, 5 s", "4.2.3", ("large-network.toml",),
         _lazy("slidebox", "measure_large"), _lazy("slidebox", "check_large"), "about half an hour", "about a minute"),
)}


def get_case(name: str) -> Case:
    try:
        return CASES[name]
    except KeyError:
        raise KeyError(f"unknown case {name!r}; one of {', '.join(CASES)} or all") from None


def run_case(case: Case, out_dir: Path, quick: bool) -> CaseResult:
    """Run ``case`` into ``out_dir`` (its own folder) and check its claims."""
    from tracdem.reproduce.runner import machine

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    result = CaseResult(name=case.name, title=case.title, quick=quick, machine=machine(),
                        command=f"tracdem reproduce {case.name}{' --quick' if quick else ''}", out_dir=out_dir,
                        paper_section=case.paper_section, scenarios=case.scenarios)
    t0 = time.perf_counter()
    try:
        measured, figures, notes = case.measure(out_dir, quick)
        result.figures, result.notes = list(figures), list(notes)
        result.claims = list(case.check(measured, quick))
        result.measured = measured
    except Exception as e:  # a failed run is a failed case, reported with the others
        result.error = f"{type(e).__name__}: {e}"
        (out_dir / "error.txt").write_text(traceback.format_exc(), encoding="utf-8")
    result.wall_time = time.perf_counter() - t0
    return result


__all__ = ["CASES", "Case", "get_case", "run_case"]
