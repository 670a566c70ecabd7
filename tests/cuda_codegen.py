"""Ahead-of-time CUDA builds of tracdem's kernel modules, for machines without a GPU.

Warp ships NVRTC, so every kernel module can be generated as CUDA C++ and compiled to a cubin (default sm_90, the
H100) on a CPU-only machine: that catches code that compiles for the CPU but not for CUDA (types, builtins,
local arrays, generic kernels) before a GPU is at hand. It does not run anything on a GPU: correctness and speed
on CUDA need a device (the test fixture in conftest.py adds cuda:0 when there is one).

    python tests/cuda_codegen.py [--all] [--arch 90] [--out DIR]

Without ``--all`` the polyhedron contact kernels are left out: they take about 3 minutes each to compile (the
clipping routines are inlined into one large kernel); ``make check-cuda`` builds everything.
``tests/test_cuda_codegen.py`` builds the light set in the test suite (about a minute).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path


def modules(include_polyhedra: bool) -> dict[str, object]:
    """Name -> Warp module (or module name) of every kernel module of the package."""
    import tracdem.simulation as simulation
    from tracdem.collide import gather, neighbors, polyhedra, spheres, walls
    from tracdem.integrate import rigid
    from tracdem.shapes import _overlap_kernel
    from tracdem.walls import motion

    out: dict[str, object] = {}
    # the overlap routines (tracdem.shapes.overlap holds functions only) in both scratch layouts, pair and wall,
    # through the one-pair kernel of tracdem.shapes.polyhedron_overlap
    for small in (False, True):
        out[f"overlap(small={small})"] = _overlap_kernel(small).module
    # on CUDA the contact kernels always write force slots for the gather (the last key): those variants
    for key, kernel in sorted(spheres.SPHERE_CONTACTS.items()):
        if key[-1] == spheres.SLOTS:
            out[f"sphere_contacts{key}"] = kernel.module
    for key, kernel in sorted(spheres.SPHERE_WALL_CONTACTS.items()):
        if key[-1]:
            out[f"sphere_wall_contacts{key}"] = kernel.module
    if include_polyhedra:
        for key, kernel in sorted(polyhedra.POLYHEDRON_CONTACTS.items()):
            out[f"polyhedron_contacts(small={key})"] = kernel.module
    for key, kernel in sorted(rigid.INTEGRATE.items()):
        out[f"integrate_bodies(gather={key})"] = kernel.module
    for m in (walls, motion, gather, neighbors, simulation):
        out[m.__name__] = m.__name__
    return out


def build(name: str, module, arch: int, out_dir: Path) -> list[Path]:
    import warp as wp

    paths = wp.compile_aot_module(module, arch=arch, module_dir=out_dir)
    cubins = [Path(p) for p in paths if Path(p).suffix in (".cubin", ".ptx")]
    if not cubins or any(p.stat().st_size == 0 for p in cubins):
        raise RuntimeError(f"{name}: no CUDA binary was written ({paths})")
    return cubins


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="compile every kernel module for CUDA without a GPU")
    ap.add_argument("--all", action="store_true", help="include the polyhedron contact kernels (minutes each)")
    ap.add_argument("--arch", type=int, default=90)
    ap.add_argument("--out", default=None, help="where the .cu and .cubin files go (default: a temporary folder)")
    a = ap.parse_args(argv)
    import warp as wp

    wp.config.quiet = True
    wp.init()
    out = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="tracdem-cuda-"))
    failed = 0
    for name, module in modules(a.all).items():
        t0 = time.perf_counter()
        try:
            cubins = build(name, module, a.arch, out)
            print(f"ok    {name:40s} {time.perf_counter() - t0:6.1f} s  {cubins[0].name}", flush=True)
        except Exception as exc:  # report every module, then fail
            failed += 1
            print(f"FAIL  {name:40s} {type(exc).__name__}: {exc}", flush=True)
    print(f"{'all' if not failed else failed} module(s) {'built' if not failed else 'failed'} for sm_{a.arch}; "
          f"files in {out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
    raise SystemExit(main())
