"""Contact table conventions and geometric areas/tractions of static sphere contacts (physics.md, core/frame.py).

References:
- equal spheres, overlap d (centre distance L = 2R - d): the surfaces meet in a circle at h = L/2 from each centre,
  ``a^2 = R^2 - h^2 = R d - d^2/4``, so a linear spring ``F = k_n d`` gives the traction
  ``|F| / A = k_n d / (pi (R d - d^2/4)) = k_n / (pi (R - d/4))``, which is ``k_n / (pi R)`` within d/(4R):
  within 0.1 % while d < 0.004 R (the paper's 0.23 MPa for k = 5000 N/m, R = 7 mm);
- unequal spheres: the circle's plane is at ``h_i = (L^2 + R_i^2 - R_j^2) / (2 L)`` from centre i along the normal,
  the contact point is its centre ``x_i + h_i n``, ``a^2 = R_i^2 - h_i^2 = R_j^2 - (L - h_i)^2``;
- sphere-plane: ``s = R - d`` the centre's distance to the plane, ``A = pi (R^2 - s^2)``, point = the foot of the
  perpendicular (centre of the circle);
- the normal points from i to j (into the wall for a wall), the force is the one on j from i, repulsive
  (force . normal > 0), and a wall contact has ``j = -1 - wall_id``.

Rounding: the area is ``pi (R^2 - h^2)`` with h close to R, which loses ``log10(R/d)`` digits; the relative
tolerance is ``8 eps R / d`` (1e-12 at d = 1e-3 R), checked down to d = 1e-6 R.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracdem import ContactModel, Scene
from tracdem.simulation import Simulation

RHO = 2500.0
K_N = 5000.0  # N/m, the paper's sphere stiffness
R = 0.007  # m, the paper's 7 mm spheres
EPS = np.finfo(np.float64).eps


def _sim(device, positions, radii, walls=()) -> Simulation:
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("glass", density=RHO)
    model = ContactModel(k_n=K_N, restitution=1.0)
    sc.set_contact("particle-particle", model)
    for point, normal in walls:
        sc.add_plane(point, normal)
    if walls:
        sc.set_contact("particle-wall", model)
    sc.add_spheres(positions, radii, material="glass")
    return Simulation(sc, dt=1e-6, device=device)


@pytest.mark.parametrize("d_over_r", [1e-6, 1e-4, 1e-3, 3.9e-3, 1e-2, 0.1, 0.5])
def test_equal_pair_traction(device, d_over_r):
    d = d_over_r * R
    # an arbitrary direction so that no component is special
    direction = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    x0 = np.array([0.01, 0.02, -0.03])
    ct = _sim(device, [x0, x0 + (2.0 * R - d) * direction], R).frame().contacts
    assert len(ct) == 1
    rel = max(1e-12, 8.0 * EPS / d_over_r)
    depth = ct.depth[0]
    assert depth == pytest.approx(d, rel=8.0 * EPS / d_over_r)  # |x_j - x_i| rounds at eps R
    assert ct.area[0] == pytest.approx(math.pi * (R * depth - 0.25 * depth**2), rel=rel)
    assert np.linalg.norm(ct.force[0]) == pytest.approx(K_N * depth, rel=1e-14)
    assert ct.traction_magnitude[0] == pytest.approx(K_N / (math.pi * (R - 0.25 * depth)), rel=rel)
    if d < 0.004 * R:
        assert ct.traction_magnitude[0] == pytest.approx(K_N / (math.pi * R), rel=1e-3)
    if d_over_r == 1e-6:
        # the paper's number, quoted to four digits: 5000 / (pi * 0.007) = 0.2274 MPa
        assert ct.traction_magnitude[0] == pytest.approx(0.2274e6, abs=50.0)
    # conventions: i < j, normal from i to j, repulsive force on j, point at the middle of the lens
    assert (ct.i[0], ct.j[0], ct.kind[0]) == (0, 1, 0)
    np.testing.assert_allclose(ct.normal[0], direction, rtol=0, atol=1e-12)
    assert np.dot(ct.force[0], ct.normal[0]) > 0.0
    np.testing.assert_allclose(ct.force_tangential[0], 0.0, atol=1e-12 * K_N * d)
    np.testing.assert_allclose(ct.point[0], x0 + 0.5 * (2.0 * R - d) * direction, rtol=0, atol=4 * EPS * 0.05)
    # lens volume of two equal spheres = two caps of height d/2: 2 pi (d/2)^2 (3R - d/2) / 3
    assert ct.volume[0] == pytest.approx(2.0 * math.pi * (0.5 * d) ** 2 * (3.0 * R - 0.5 * d) / 3.0,
                                         rel=max(1e-12, 8.0 * EPS / d_over_r))


def test_unequal_pair_point_area_and_convention(device):
    ri, rj = 0.004, 0.010
    d = 5.0e-4
    big_first = [[0.0, 0.0, 0.0], [0.0, 0.0, ri + rj - d]]
    # particle 0 is the small one; ids decide i < j
    fr = _sim(device, big_first, [ri, rj]).frame()
    ct = fr.contacts
    assert len(ct) == 1 and (ct.i[0], ct.j[0]) == (0, 1)
    dist = ri + rj - d
    h_i = (dist**2 + ri**2 - rj**2) / (2.0 * dist)
    np.testing.assert_allclose(ct.normal[0], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(ct.point[0], [0.0, 0.0, h_i], atol=1e-15)
    a2_i = ri**2 - h_i**2
    a2_j = rj**2 - (dist - h_i) ** 2
    assert a2_i == pytest.approx(a2_j, rel=1e-9)  # the same circle seen from both spheres
    assert ct.area[0] == pytest.approx(math.pi * a2_i, rel=1e-11)
    assert np.dot(ct.force[0], ct.normal[0]) == pytest.approx(K_N * d, rel=1e-11)
    # the force on i is -force: the two particles are pushed apart (the same step's accumulated forces)
    sim = _sim(device, big_first, [ri, rj])
    sim.frame()
    f = sim.state.force.numpy()
    np.testing.assert_allclose(f[1], ct.force[0], rtol=1e-14)
    np.testing.assert_allclose(f[0], -ct.force[0], rtol=1e-14)


@pytest.mark.parametrize("d_over_r", [1e-4, 1e-2, 0.3])
def test_sphere_wall_area_point_normal_and_encoding(device, d_over_r):
    d = d_over_r * R
    # three walls; the sphere touches only wall 2, a tilted plane through p with inward normal nw
    nw = np.array([0.2, 1.0, -0.4]) / np.linalg.norm([0.2, 1.0, -0.4])
    p = np.array([0.5, -0.1, 0.2])
    walls = [((0.0, -10.0, 0.0), (0.0, 1.0, 0.0)), ((10.0, 0.0, 0.0), (-1.0, 0.0, 0.0)), (tuple(p), tuple(nw))]
    foot = p + np.array([0.01, 0.0, 0.02])
    foot = foot - np.dot(foot - p, nw) * nw  # a point of the plane
    centre = foot + (R - d) * nw  # at the distance s = R - d on the particles' side
    ct = _sim(device, [centre], R, walls).frame().contacts
    assert len(ct) == 1
    assert (ct.i[0], ct.j[0], ct.kind[0]) == (0, -1 - 2, 1)
    assert ct.is_wall[0]
    s = R - d
    tol = max(1e-12, 8.0 * EPS / d_over_r)
    assert ct.depth[0] == pytest.approx(d, rel=tol)
    assert ct.area[0] == pytest.approx(math.pi * (R**2 - s**2), rel=tol)
    np.testing.assert_allclose(ct.normal[0], -nw, atol=1e-15)  # from the particle into the wall
    np.testing.assert_allclose(ct.point[0], foot, atol=8 * EPS)  # foot of the perpendicular
    assert np.dot(ct.force[0], ct.normal[0]) == pytest.approx(K_N * d, rel=tol)  # repulsive: pushes the wall
    assert ct.traction_magnitude[0] == pytest.approx(K_N * d / (math.pi * (R**2 - s**2)), rel=tol)
    assert ct.volume[0] == pytest.approx(math.pi * d**2 * (3.0 * R - d) / 3.0, rel=tol)
