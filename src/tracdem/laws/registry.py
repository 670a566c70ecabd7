"""The contact-law registry: one line per law module of ``tracdem.laws``.

Each module exports ``LAW`` (``tracdem.laws.base.Law``): its name, kind, pair types, history, stiffness for the
time step, touch distance and, for cohesion laws, its scenario sub-table and ``@wp.func``. Everything else comes
from here: the scenario schema's choices (``model = ...``, ``cohesion = { model = ... }``), ``Scene.validate``'s
rules (which law serves which pair type), ``dt = "auto"``, the kernels' variants (a kernel is generated for the
cohesion laws a scene uses) and the law table of docs/physics.md (``laws_table``, checked by a test).

To add a law: write its module (its ``LAW``, its physics as a pure ``@wp.func`` with units and equations in the
docstring), add its name below, add its tests and its row in docs/physics.md.
"""

from __future__ import annotations

from importlib import import_module

from tracdem.laws.base import PAIR_TYPES, Law

_MODULES = (
    "linear",
    "hertz",
    "volume",
    "depth",
    "energy",
    "sjkr",
)

LAWS: tuple[Law, ...] = tuple(import_module(f"tracdem.laws.{name}").LAW for name in _MODULES)
NORMAL: dict[str, Law] = {law.name: law for law in LAWS if law.kind == "normal"}
COHESION: dict[str, Law] = {law.name: law for law in LAWS if law.kind == "cohesion"}
#: the cohesion laws in registry order (the kernels unroll a loop over them)
COHESION_LAWS: tuple[Law, ...] = tuple(COHESION.values())


def _check() -> None:
    names = [law.name for law in LAWS]
    if len(set(names)) != len(names):
        raise RuntimeError(f"two contact laws share a name: {names}")
    for kind in ("normal", "cohesion"):
        codes = [law.code for law in LAWS if law.kind == kind]
        if len(set(codes)) != len(codes):
            raise RuntimeError(f"two {kind} laws share a code: {codes}")
    for law in COHESION_LAWS:
        if law.code < 1 or law.schema is None or law.attraction is None or law.pack is None:
            raise RuntimeError(f"cohesion law {law.name!r} needs a code >= 1, a schema, pack and attraction")
    for law in LAWS:
        bad = set(law.pair_types) - set(PAIR_TYPES)
        if bad:
            raise RuntimeError(f"law {law.name!r} names unknown pair types {sorted(bad)}")


_check()


def normal_law(name: str) -> Law:
    return NORMAL[name]


def laws_serving(pair_type: str) -> list[str]:
    """The names of the normal laws that serve ``pair_type``."""
    return [law.name for law in NORMAL.values() if law.serves(pair_type)]


def laws_table() -> str:
    """The law table of docs/physics.md (Markdown), made from the registry."""
    rows = ["| law | kind | pair types | history (3-vectors) | what it computes | reference |",
            "| --- | --- | --- | --- | --- | --- |"]
    for law in LAWS:
        pairs = ", ".join(p for p in PAIR_TYPES if law.serves(p))
        rows.append(f"| `{law.name}` | {law.kind} | {pairs} | {law.history} | {law.summary} | {law.reference} |")
    return "\n".join(rows)
