"""The simplified JKR cohesion law (``tracdem.laws.sjkr``: F_c = k_c A) against its analytic consequences.

Two equal Hertz spheres (R, E, nu) at overlap d: ``1/E* = 2 (1 - nu^2) / E``, ``R* = R / 2``; the geometric area of
the intersection circle is ``A = pi a^2``, ``a^2 = R d - d^2 / 4``; at rest (no damping force, no tangential force)
the normal force on j along n is

    F(d) = 4/3 E* sqrt(R*) d^1.5 - k_c pi (R d - d^2 / 4),

which the engine must give to rounding (1e-12 relative). Its largest attraction, the pull-off force
``F_po = -min_d F(d)``, is found independently by scipy (bounded minimisation of the closed form); the engine's
sampled minimum over a grid of spacing h around the minimiser agrees to O((h / d*)^2).

A sphere under a horizontal plane (gravity along -y, the plane's normal -y): sphere-wall ``E* = E / (1 - nu^2)``,
``R* = R``, ``A = pi (2 R d - d^2)``; it hangs when the pull-off force exceeds its weight m g, at the stable
equilibrium overlap ``k_c A(d) - 4/3 E* sqrt(R) d^1.5 = m g`` on the far side of the pull-off overlap, and falls
when the pull-off force is below its weight. A cohesive cluster of eight spheres survives a drop that breaks a
non-cohesive one apart.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from tracdem import ContactModel, Scene
from tracdem.simulation import Simulation

R = 0.005  # m
RHO = 2500.0  # kg/m^3
E_MOD = 1.0e7  # Pa
NU = 0.3
MASS = 4.0 / 3.0 * math.pi * R**3 * RHO
G = 9.81


def _pair_force(d, k_c):
    e_star = E_MOD / (2.0 * (1.0 - NU**2))
    return 4.0 / 3.0 * e_star * math.sqrt(0.5 * R) * d**1.5 - k_c * math.pi * (R * d - 0.25 * d * d)


def _wall_attraction(d, k_c):
    """Net upward force on a sphere hanging under a plane at overlap d, less its weight (N)."""
    e_star = E_MOD / (1.0 - NU**2)
    return k_c * math.pi * (2.0 * R * d - d * d) - 4.0 / 3.0 * e_star * math.sqrt(R) * d**1.5 - MASS * G


def _model(k_c, restitution=1.0, mu=0.0):
    return ContactModel(model="hertz", restitution=restitution, friction_static=mu,
                        cohesion={"model": "sjkr", "energy_density": k_c})


def test_pair_force_and_pull_off(device):
    k_c = 2.0e5
    depths = np.linspace(2e-7, 2.5e-4, 300)
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("soft", density=RHO, youngs_modulus=E_MOD, poisson_ratio=NU)
    sc.set_contact("particle-particle", _model(k_c))
    pos = []
    for k, d in enumerate(depths):  # pairs far apart from each other, each at its own overlap along x
        x0 = 0.05 * k
        pos += [[x0, 0.0, 0.0], [x0 + 2.0 * R - d, 0.0, 0.0]]
    sc.add_spheres(np.array(pos), R, material="soft")
    sim = Simulation(sc, dt=1e-6, device=device)
    ct = sim.frame().contacts
    assert len(ct) == depths.size
    order = np.argsort(np.asarray(ct.i))
    f = np.einsum("ij,ij->i", np.asarray(ct.force)[order], np.asarray(ct.normal)[order])
    p = np.array(pos)
    realised = 2.0 * R - (p[1::2, 0] - p[0::2, 0])  # the overlaps as the engine sees them (x_j - x_i in doubles)
    expected = np.array([_pair_force(d, k_c) for d in realised])
    np.testing.assert_allclose(f, expected, rtol=1e-12, atol=1e-12 * np.max(np.abs(expected)))
    assert f.min() < 0.0 < f.max()  # attraction at small overlaps, repulsion beyond the equilibrium
    # pull-off force: scipy's minimiser of the closed form against the engine's sampled minimum
    ref = minimize_scalar(lambda d: _pair_force(d, k_c), bounds=(1e-9, 2.5e-4), method="bounded",
                          options={"xatol": 1e-15})
    h = depths[1] - depths[0]
    assert -f.min() == pytest.approx(-ref.fun, rel=4.0 * (h / ref.x) ** 2)
    assert -f.min() <= -ref.fun * (1.0 + 1e-12)


def _hanging(device, k_c, t_end):
    sc = Scene(gravity=(0.0, -G, 0.0))
    sc.add_material("soft", density=RHO, youngs_modulus=E_MOD, poisson_ratio=NU)
    sc.set_contact("particle-particle", _model(k_c))
    sc.set_contact("particle-wall", _model(k_c, restitution=0.3))
    sc.add_plane((0.0, 0.0, 0.0), (0.0, -1.0, 0.0))
    d0 = 1e-5
    sc.add_spheres([[0.0, -(R - d0), 0.0]], R, material="soft")
    sim = Simulation(sc, device=device)
    sim.step(int(round(t_end / sim.dt)))
    return float(sim.by_id("pos")[0, 1]), sim


def test_sphere_hangs_under_a_plane_when_pull_off_exceeds_weight(device):
    k_c = 2.0e5
    e_star = E_MOD / (1.0 - NU**2)
    d_star = (math.pi * k_c * math.sqrt(R) / e_star) ** 2  # pull-off overlap to first order in d / R
    pull_off = max(_wall_attraction(d, k_c) for d in np.linspace(0.2, 5.0, 2000) * d_star)
    assert pull_off > 0.0  # the pull-off force exceeds the weight
    y, sim = _hanging(device, k_c, 0.3)
    d_eq = brentq(lambda d: _wall_attraction(d, k_c), 1.5 * d_star, 50.0 * d_star)  # the stable branch
    # settled (e = 0.3, 0.3 s is hundreds of contact periods): the overlap is the equilibrium one
    assert R + y == pytest.approx(d_eq, rel=1e-6)
    assert abs(float(sim.by_id("vel")[0, 1])) < 1e-6


def test_sphere_falls_when_pull_off_is_below_weight(device):
    k_c = 1.0e5
    e_star = E_MOD / (1.0 - NU**2)
    d_star = (math.pi * k_c * math.sqrt(R) / e_star) ** 2
    assert max(_wall_attraction(d, k_c) for d in np.linspace(0.01, 10.0, 4000) * d_star) < 0.0
    y, sim = _hanging(device, k_c, 0.05)
    # free fall after release: y(t) ~ -R - g t^2 / 2, far below contact
    assert y < -R - 0.25 * 0.5 * G * 0.05**2
    assert len(sim.frame().contacts) == 0


def _cluster_after_drop(device, k_c):
    """Eight spheres in a 2 x 2 x 2 cube (touching at the equilibrium overlap of the cohesive pair, else at zero
    overlap), tilted, dropped at 0.8 m/s onto a plane; returns how many of the 12 cube-edge bonds still touch."""
    sc = Scene(gravity=(0.0, -G, 0.0))
    sc.add_material("soft", density=RHO, youngs_modulus=E_MOD, poisson_ratio=NU)
    model = _model(k_c, restitution=0.5, mu=0.5) if k_c else ContactModel(model="hertz", restitution=0.5,
                                                                         friction_static=0.5)
    sc.set_contact("particle-particle", model)
    sc.set_contact("particle-wall", ContactModel(model="hertz", restitution=0.5, friction_static=0.5))
    sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    d_eq = brentq(lambda d: _pair_force(d, k_c), 1e-7, 1e-3) if k_c else 0.0
    a = 2.0 * R - d_eq
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * a
    corners -= corners.mean(axis=0)
    c, s = math.cos(0.4), math.sin(0.4)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s],
                                                                           [0.0, s, c]])
    pos = corners @ rot.T + np.array([0.0, 0.03, 0.0])
    sc.add_spheres(pos, R, material="soft", velocities=[0.0, -0.8, 0.0])
    sim = Simulation(sc, device=device)
    sim.step(int(round(0.12 / sim.dt)))
    p = sim.by_id("pos")
    bonds = [(i, j) for i in range(8) for j in range(i + 1, 8) if np.sum(corners[i] != corners[j]) == 1]
    assert len(bonds) == 12
    return sum(np.linalg.norm(p[i] - p[j]) < 2.0 * R for i, j in bonds)


def test_cohesive_agglomerate_survives_a_drop_a_loose_one_does_not(device):
    assert _cluster_after_drop(device, 4.0e5) == 12
    assert _cluster_after_drop(device, 0.0) < 12


def _hanging_cube(device, k_c, t_end):
    """A 10 mm cube (volume law, k_v) face up against the underside of a plane, with sjkr cohesion: the overlap is
    a slab of the face's area A = L^2, so the elastic force is k_v A d and the attraction k_c A whatever d is."""
    from tracdem.shapes.polyhedron import ConvexPolyhedron

    side, k_v = 0.01, 5.0e7
    sc = Scene(gravity=(0.0, -G, 0.0))
    sc.add_material("stone", density=2000.0)
    law = ContactModel(model="volume", k_n=k_v, restitution=0.3, friction_static=0.5,
                       cohesion={"model": "sjkr", "energy_density": k_c})
    sc.set_contact("particle-particle", law)
    sc.set_contact("particle-wall", law)
    sc.add_plane((0.0, 0.0, 0.0), (0.0, -1.0, 0.0))
    sc.add_polyhedra(ConvexPolyhedron.cube(side), [[0.0, -(0.5 * side - 1e-6), 0.0]], material="stone")
    sim = Simulation(sc, device=device)
    sim.step(int(round(t_end / sim.dt)))
    return sim, side, k_v


def test_cube_hangs_when_k_c_a_exceeds_its_weight_and_falls_when_not(device):
    weight = 2000.0 * 0.01**3 * G  # 0.0196 N: k_c A > m g for k_c above 196 J/m^3
    sim, side, k_v = _hanging_cube(device, 400.0, 0.2)
    area = side * side
    ct = sim.frame().contacts
    assert len(ct) == 1
    d_eq = (400.0 * area - weight) / (k_v * area)  # k_v A d = k_c A - m g
    assert float(ct.depth[0]) == pytest.approx(d_eq, rel=1e-6)
    assert float(ct.area[0]) == pytest.approx(area, rel=1e-9)
    np.testing.assert_allclose(np.asarray(ct.force[0]), [0.0, -weight, 0.0], rtol=1e-6, atol=1e-9 * weight)
    sim, *_ = _hanging_cube(device, 150.0, 0.05)
    assert float(sim.by_id("pos")[0, 1]) < -0.005 - 0.25 * 0.5 * G * 0.05**2  # fell away from the plane
    assert len(sim.frame().contacts) == 0
