"""Conservation in a collision of two free cubes at random orientation (e = 1, mu = 0, gravity 0, no walls).

(a) Momentum, exact in the scheme. The contact kernel puts +f on j and -f on i, both at the overlap centroid c
(torques ``(c - x_j) x f`` and ``-(c - x_i) x f``), so the contact forces and their moments about the origin sum
to zero. Leapfrog: ``m x_{n+1} x v_{n+1/2} - m x_n x v_{n-1/2} = dt x_n x F_n`` (the drift term
``dt v_{n+1/2} x v_{n+1/2}`` vanishes), and for a cube (isotropic inertia, I = m L^2 / 6 on every axis, so
``R I R^T = I`` and no gyroscopic term) the spin part ``I w_{n+1/2} - I w_{n-1/2} = dt tau_n``. Hence

    P = sum m v_{n-1/2},   L = sum (m x_n x v_{n-1/2} + R_n I R_n^T w_{n-1/2})

are conserved exactly in exact arithmetic, i.e. to rounding here: the tolerance is 10 N eps relative to the
magnitude scale ``sum m |x||v| + I |w|`` (N steps of relative rounding eps = 2.2e-16 each, a factor 10 for the
sums within a step).

(b) Energy. The volume law ``F = k_v V S/|S|`` at the overlap centroid is not the gradient of a potential unless
``k_v V / |S|`` is a function of V alone (it is for a face-to-face contact, V = A d; not for edge and vertex
contacts), so a collision with e = 1 does not conserve kinetic energy: the test prints the change (measured on
these seeds between -4 % and +4 %, independent of dt) and asserts only that it does not grow by more than 5 %.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracdem import ContactModel, Scene
from tracdem.core.frame import CONTACT_KINDS
from tracdem.shapes.polyhedron import ConvexPolyhedron
from tracdem.simulation import Simulation

L = 0.01  # m
RHO = 2000.0
K_V = 5.0e7  # N/m^3
V = 0.5  # m/s, approach speed
T_END = 0.06  # s: 0.9 L closing at 0.5 m/s touches by 0.02 s, every contact is over by 0.06 s
EPS = np.finfo(np.float64).eps


def _scene(seed: int) -> Scene:
    rng = np.random.default_rng(seed)
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("m", density=RHO)
    sc.set_contact("particle-particle", ContactModel(model="volume", k_n=K_V, restitution=1.0))
    off = rng.uniform(-0.3, 0.3, 2) * L
    sc.add_polyhedra(ConvexPolyhedron.cube(L), [[-0.9 * L, 0.0, 0.0], [0.9 * L, off[0], off[1]]], material="m",
                     orientations=Rotation.random(2, random_state=seed).as_quat(),
                     velocities=[[0.5 * V, 0.0, 0.0], [-0.5 * V, 0.0, 0.0]],
                     angular_velocities=rng.normal(0.0, 20.0, (2, 3)))
    return sc


def _momenta(sim):
    x, v, w, q = sim.state.pos.numpy(), sim.state.vel.numpy(), sim.state.omega.numpy(), sim.state.quat.numpy()
    m, inertia = sim.model.host["mass"], sim.model.host["inertia"]
    p = np.sum(m[:, None] * v, axis=0)
    lo = np.sum(m[:, None] * np.cross(x, v), axis=0)
    ls = np.zeros(3)
    for k in range(len(m)):
        r = Rotation.from_quat(q[k]).as_matrix()
        ls += r @ np.diag(inertia[k]) @ r.T @ w[k]
    scale_l = float(np.sum(m * np.linalg.norm(x, axis=1) * np.linalg.norm(v, axis=1))
                    + np.sum(inertia.max(axis=1) * np.linalg.norm(w, axis=1)))
    scale_p = float(np.sum(m * np.linalg.norm(v, axis=1)))
    return p, lo + ls, scale_p, scale_l


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_free_collision_conserves_momentum(device, seed):
    sim = Simulation(_scene(seed), dt="auto", device=device)
    p0, l0, sp, sl = _momenta(sim)
    e0 = sim.kinetic_energy()
    n_steps = int(round(T_END / sim.dt))
    every = 50
    n_contact_frames, dp, dl, kinds = 0, 0.0, 0.0, set()
    for _ in range(n_steps // every):
        sim.step(every)
        p, lt, _, _ = _momenta(sim)
        dp, dl = max(dp, float(np.abs(p - p0).max())), max(dl, float(np.abs(lt - l0).max()))
        if sim.step_count % (10 * every) == 0:
            c = sim.frame().contacts
            n_contact_frames += len(c) > 0
            kinds |= {CONTACT_KINDS[int(k)] for k in c.kind}
    fr = sim.frame()
    e1 = sim.kinetic_energy()
    n = sim.step_count
    print(f"\nseed {seed}: {n} steps, {n_contact_frames} sampled frames in contact {sorted(kinds)}; max |dP| = "
          f"{dp / sp:.2e}, max |dL| = {dl / sl:.2e} (relative; tolerance {10 * n * EPS:.1e}); kinetic energy "
          f"after / before - 1 = "
          f"{e1 / e0 - 1:+.4f}")
    assert n_contact_frames >= 1, "the cubes never touched"
    assert len(fr.contacts) == 0, "still in contact at the end"
    # they have rebounded: separating along x
    assert sim.state.vel.numpy()[1, 0] - sim.state.vel.numpy()[0, 0] > 0.0
    assert dp <= 10 * n * EPS * sp
    assert dl <= 10 * n * EPS * sl
    # (b) energy: reported above; the law is not conservative for edge/vertex contacts, but it must not pump much
    assert e1 <= 1.05 * e0
