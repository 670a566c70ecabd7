"""Every light kernel module builds for CUDA (sm_90, through Warp's NVRTC) even where no GPU is present.

See tests/cuda_codegen.py; the polyhedron contact kernels (about 3 minutes each) are built by
``make check-cuda``, not here.
"""

from __future__ import annotations

import pytest

from cuda_codegen import build, modules

LIGHT = modules(include_polyhedra=False)


@pytest.mark.parametrize("name", sorted(LIGHT))
def test_module_builds_for_cuda(name, tmp_path):
    cubins = build(name, LIGHT[name], 90, tmp_path)
    assert cubins and all(p.stat().st_size > 1000 for p in cubins)
