"""Contact parameters as a Warp struct, and their device tables per pair type and material pair.

Each pair type (``tracdem.laws.base.PAIR_TYPES``) has its own table, so that a kernel reads only the table of the
pairs it meets. Particle pairs: index ``mat_a * n_materials + mat_b`` (a sphere-polyhedron pair: ``a`` the
sphere). Particle-wall pairs: ``mat_i * (n_materials + 1) + wall_material + 1`` (``wall_material = -1``: a wall
without a material, rigid). The entry of a pair is the set ``Scene.contact_for`` picks. Quantities (SI):

- ``model``: the normal law's code (``tracdem.laws.registry``); ``area_model``: 0 geometric, 1 Hertzian
  (``a^2 = R* d``).
- ``k_n`` (N/m), ``k_t`` (N/m): linear spring stiffnesses (N/m^3 for the volume and energy laws); unused by
  Hertz-Mindlin.
- ``zeta``: damping ratio of the linear laws, ``zeta = -ln e / sqrt(pi^2 + ln^2 e)``.
- ``beta``: Hertz-Mindlin damping factor ``ln e / sqrt(ln^2 e + pi^2)`` (<= 0).
- ``e_star`` (Pa), ``g_star`` (Pa): effective Young's and shear moduli of the pair (Hertz-Mindlin).
- ``mu_s``, ``mu_k``: static and kinetic Coulomb coefficients; ``mu_r``: rolling resistance coefficient.
- ``damp_t``: tangential / normal damping ratio ``c_t / c_n`` of the linear law.
- ``cohesion``: the cohesion law's code (0: none); ``coh``: its parameters (the law's ``pack``); ``touch`` (m):
  the distance between the surfaces below which the pair interacts (0: at contact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from tracdem.core.types import Real
from tracdem.laws.base import COHESION_SLOTS, PAIR_TYPES
from tracdem.laws.registry import NORMAL
from tracdem.scene.model import ContactModel, Material, Scene

MODEL_LINEAR = NORMAL["linear"].code
MODEL_HERTZ = NORMAL["hertz"].code
MODEL_VOLUME = NORMAL["volume"].code
MODEL_DEPTH = NORMAL["depth"].code
MODEL_ENERGY = NORMAL["energy"].code


@wp.struct
class ContactParams:
    model: wp.int32
    area_model: wp.int32
    k_n: Real
    k_t: Real
    zeta: Real
    beta: Real
    e_star: Real
    g_star: Real
    mu_s: Real
    mu_k: Real
    mu_r: Real
    damp_t: Real
    cohesion: wp.int32
    coh: wp.vec4d
    touch: Real


def effective_moduli(a: Material, b: Material | None) -> tuple[float, float]:
    """E* and G* (Pa) of a material pair; ``b=None`` is a rigid wall.

    1/E* = (1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b,  1/G* = 2(2 - nu_a)(1 + nu_a)/E_a + 2(2 - nu_b)(1 + nu_b)/E_b
    (Di Renzo & Di Maio 2004; the LIGGGHTS convention).
    """
    if a.youngs_modulus is None or a.poisson_ratio is None:
        return 0.0, 0.0
    inv_e = (1.0 - a.poisson_ratio**2) / a.youngs_modulus
    inv_g = 2.0 * (2.0 - a.poisson_ratio) * (1.0 + a.poisson_ratio) / a.youngs_modulus
    if b is not None and b.youngs_modulus is not None and b.poisson_ratio is not None:
        inv_e += (1.0 - b.poisson_ratio**2) / b.youngs_modulus
        inv_g += 2.0 * (2.0 - b.poisson_ratio) * (1.0 + b.poisson_ratio) / b.youngs_modulus
    return 1.0 / inv_e, 1.0 / inv_g


def make_params(model: ContactModel, a: Material, b: Material | None) -> ContactParams:
    """The device parameters of a set for a pair of materials (``b=None``: a rigid wall)."""
    p = ContactParams()
    law = model.law
    p.model = law.code
    p.area_model = 1 if model.area == "hertz" else 0
    p.k_n = float(model.k_n)
    p.k_t = float(model.kt)
    p.zeta = float(model.zeta)
    le = math.log(float(model.restitution))
    p.beta = le / math.sqrt(le * le + math.pi**2)
    e_star, g_star = effective_moduli(a, b) if law.needs_moduli else (0.0, 0.0)
    p.e_star = e_star
    p.g_star = g_star
    p.mu_s = float(model.mu_s)
    p.mu_k = float(model.mu_k)
    p.mu_r = float(model.rolling_friction)
    p.damp_t = float(model.tangential_damping)
    coh = model.cohesion_law
    p.cohesion = 0 if coh is None else coh.code
    slots = list(coh.pack(model.cohesion)) if coh is not None else []
    p.coh = wp.vec4d(*(slots + [0.0] * (COHESION_SLOTS - len(slots))))
    p.touch = 0.0 if coh is None else float(coh.touch_distance(model.cohesion))
    return p


def _values(p: ContactParams) -> tuple:
    return tuple(tuple(v) if isinstance(v, wp.vec4d) else v for v in
                 (getattr(p, k) for k in ContactParams.vars))


@dataclass
class ParamTables:
    """The device tables of one scene (``tables[pair_type]``) and what the kernels' variants need to know."""

    n_materials: int
    tables: dict
    present: dict  # pair type -> [ContactParams of the pairs the scene forms]

    def uniform_linear(self, ptype: str) -> bool:
        """Every pair of this type the scene forms has one and the same linear set without rolling resistance
        or cohesion (the kernels' fast variant: no parameter lookup per pair)."""
        ps = self.present.get(ptype, [])
        if not ps:
            return True
        first = _values(ps[0])
        return all(_values(p) == first for p in ps) and ps[0].model == MODEL_LINEAR and ps[0].mu_r == 0.0 \
            and ps[0].cohesion == 0

    def linear_walls(self, ptype: str) -> bool:
        """Every wall contact of this type is linear, without rolling resistance or cohesion."""
        return all(p.model == MODEL_LINEAR and p.mu_r == 0.0 and p.cohesion == 0
                   for p in self.present.get(ptype, []))

    @property
    def rolling(self) -> bool:
        return any(p.mu_r > 0.0 for ps in self.present.values() for p in ps)

    @property
    def cohesive(self) -> bool:
        return any(p.cohesion != 0 for ps in self.present.values() for p in ps)

    @property
    def touch(self) -> float:
        """The largest touch distance (m) of any pair."""
        return max([p.touch for ps in self.present.values() for p in ps] + [0.0])


def params_tables(scene: Scene, device) -> ParamTables:
    """Device tables for every pair type (a one-entry placeholder where the scene forms no pair of the type)."""
    mats = scene.materials
    n = len(mats)
    names = [m.name for m in mats]
    present: dict = {}
    tables = {}
    chosen = {}
    for ptype, a, b in scene.present_pairs():
        model, _ = scene.contact_for(ptype, a, b)
        ia = names.index(a)
        ib = None if b is None else names.index(b)
        p = make_params(model, mats[ia], None if ib is None else mats[ib])
        present.setdefault(ptype, []).append(p)
        if ptype.endswith("-wall"):
            chosen[(ptype, ia * (n + 1) + (0 if ib is None else ib + 1))] = p
        else:
            chosen[(ptype, ia * n + ib)] = p
            if ptype in ("sphere-sphere", "polyhedron-polyhedron"):
                chosen[(ptype, ib * n + ia)] = p
    for ptype in PAIR_TYPES:
        size = n * (n + 1) if ptype.endswith("-wall") else n * n
        entries = [chosen.get((ptype, k)) for k in range(size)] if ptype in present else []
        filler = next((e for e in entries if e is not None), None) or ContactParams()
        entries = [e if e is not None else filler for e in entries] or [filler]
        tables[ptype] = wp.array(entries, dtype=ContactParams, device=device)
    return ParamTables(n_materials=n, tables=tables, present=present)


__all__ = ["ContactParams", "MODEL_DEPTH", "MODEL_ENERGY", "MODEL_HERTZ", "MODEL_LINEAR", "MODEL_VOLUME",
           "ParamTables", "effective_moduli", "make_params", "params_tables", "np"]
