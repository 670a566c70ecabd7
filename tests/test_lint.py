"""The code passes pyflakes (unused imports and variables, undefined names, redefinitions): src, tests and
benchmarks. pyflakes comes with the test extras (pyproject.toml)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_pyflakes_finds_nothing():
    from pyflakes.api import checkRecursive
    from pyflakes.reporter import Reporter

    class Collect(Reporter):
        def __init__(self):
            self.problems: list[str] = []

        def flake(self, message):
            self.problems.append(str(message))

        def syntaxError(self, filename, msg, lineno, offset, text):  # noqa: N802 (pyflakes' API)
            self.problems.append(f"{filename}:{lineno}: {msg}")

        def unexpectedError(self, filename, msg):  # noqa: N802
            self.problems.append(f"{filename}: {msg}")

    rep = Collect()
    checkRecursive([str(ROOT / d) for d in ("src", "tests", "benchmarks")], rep)
    assert not rep.problems, "\n".join(rep.problems)
