"""Shared fixtures: every test that launches kernels runs on each available device (CPU always, CUDA when
present); set TRACDEM_TEST_DEVICES=cpu or =cuda:0 to restrict."""

from __future__ import annotations

import os

import pytest
import warp as wp

# one CPU thread unless a test asks for more (tests/engine/test_threads.py runs 1, 2, 3 and 5 and checks the
# results are the same bits): the suite's small scenes gain nothing from threads, and tests of the one-thread
# path (recorded commands, the step graph) see it
os.environ.setdefault("TRACDEM_THREADS", "1")

wp.config.log_level = getattr(wp, "LOG_WARNING", 30)
wp.init()


def _devices() -> list[str]:
    wanted = os.environ.get("TRACDEM_TEST_DEVICES")
    found = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])
    if wanted:
        return [d for d in wanted.split(",") if d in found]
    return found


DEVICES = _devices()


@pytest.fixture(params=DEVICES)
def device(request) -> str:
    """The Warp device name a kernel test runs on."""
    return request.param
