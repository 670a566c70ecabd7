"""Conservation: energy of an undamped frictionless gas in a closed box; momentum of a free colliding cloud.

Energy. With e = 1 and mu = 0 the only forces are the linear springs ``k_n d`` (pairs and walls), so

    E = sum_i 1/2 m_i |v_i|^2 + sum_contacts 1/2 k_n d_c^2                          (reference: constant)

Leapfrog is symplectic: the energy of the synchronised state has no drift, only a bounded fluctuation of relative
size ``(omega dt)^2 / 4`` of the energy held in springs at that moment (omega = sqrt(k_n/m*); 3e-4 of a small
fraction of E at dt = "auto", T_c/50 or finer), plus the O((omega dt)^3) random errors of each contact's onset and
end (the force has a kink there). The brief's 0.1 % is therefore a wide bound. The state's velocities lag the
positions by dt/2; the kinetic energy uses the synchronised velocity ``v_n = v_{n-1/2} + dt/2 F(x_n)/m`` built from
the frame's own contact forces (the half-step velocity would add a first-order term ``dt/2 F.v`` per contact).

Momentum. Every pair force is applied as +f on j and -f on i, and its torques about the contact point (one point
``x_i + arm_i = x_j + arm_j``) and the rolling torque are equal and opposite. So without walls and gravity

    P = sum m_i v_i,   L = sum (m_i x_i x v_i + I_i omega_i)

are conserved exactly by the scheme (for L: ``x_{n+1} x v_{n+1/2} = x_n x v_{n+1/2}`` and the kicks sum to zero
torque about the origin), up to float64 rounding of the sums: checked to 1e-12 of ``sum m |v|`` (P) and of
``sum m |x x v| + I |omega|`` (L), with damping, friction and rolling resistance on.
"""

from __future__ import annotations

import math

import numpy as np

from tracdem import ContactModel, Scene
from tracdem.simulation import Simulation

R = 0.005  # m
RHO = 2500.0
K_N = 1.0e4  # N/m


def _lattice_cloud(rng, n: int, lo: float, hi: float, r: float) -> np.ndarray:
    """n non-overlapping centres (spacing 2.4 r, jittered by 0.1 r) in the cube [lo, hi]^3."""
    g = np.arange(lo + 1.2 * r, hi - 1.2 * r, 2.4 * r)
    pts = np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T
    assert len(pts) >= n
    return pts[rng.choice(len(pts), n, replace=False)] + rng.uniform(-0.1 * r, 0.1 * r, (n, 3))


def _total_energy(fr, dt: float) -> tuple[float, float, int]:
    ct, p = fr.contacts, fr.particles
    assert np.array_equal(p.id, np.arange(len(p)))
    force = np.zeros((len(p), 3))
    pair = ct.j >= 0
    np.add.at(force, ct.j[pair], ct.force[pair])  # force on j from i
    np.add.at(force, ct.i, -ct.force)  # and on i (pairs and walls)
    v_sync = p.velocity + 0.5 * dt * force / p.mass[:, None]
    kinetic = 0.5 * float(np.sum(p.mass * np.sum(v_sync**2, axis=1)))
    kinetic += 0.5 * float(np.sum(0.4 * p.mass * p.radius**2 * np.sum(p.angular_velocity**2, axis=1)))
    elastic = 0.5 * K_N * float(np.sum(ct.depth**2))  # same k_n for pairs and walls
    return kinetic + elastic, elastic, len(ct)


def test_energy_conserved_in_closed_box(device):
    rng = np.random.default_rng(20261213)
    n, box = 150, 0.1
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("glass", density=RHO)
    model = ContactModel(k_n=K_N, restitution=1.0, friction_static=0.0)
    sc.set_contact("particle-particle", model)
    sc.set_contact("particle-wall", model)
    sc.add_box((0.0, 0.0, 0.0), (box, box, box), open_top=False)
    sc.add_spheres(_lattice_cloud(rng, n, 0.0, box, R), rng.uniform(0.8 * R, R, n), material="glass",
                   velocities=rng.normal(0.0, 1.0, (n, 3)))
    sim = Simulation(sc, dt="auto", device=device)
    e0, _, _ = _total_energy(sim.frame(), sim.dt)
    devs, n_contacts, spring_energy = [], 0, 0.0
    for _ in range(100):
        sim.step(100)
        e, el, nc = _total_energy(sim.frame(), sim.dt)
        devs.append(e / e0 - 1.0)
        n_contacts += nc
        spring_energy = max(spring_energy, el / e0)
    devs = np.array(devs)
    print(f"energy over {sim.step_count} steps: max |E/E0 - 1| = {np.max(np.abs(devs)):.2e},"
          f" final {devs[-1]:+.2e}; {n_contacts / 100:.1f} contacts per frame,"
          f" max spring share {spring_energy:.1e}, {sim.contacts.nbr.builds} builds")
    assert sim.step_count == 10_000
    assert n_contacts > 100  # the gas does collide (walls and pairs)
    assert np.max(np.abs(devs)) <= 1.0e-3


def test_momentum_conserved_in_free_cloud(device):
    rng = np.random.default_rng(7)
    n = 120
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("glass", density=RHO)
    sc.set_contact("particle-particle", ContactModel(k_n=K_N, restitution=0.5, friction_static=0.5,
                                                     rolling_friction=0.05))
    offset = np.array([0.3, -0.2, 0.1])  # away from the origin: L about the origin has a large orbital part
    pts = _lattice_cloud(rng, n, -0.036, 0.036, R) + offset
    centre = pts.mean(axis=0)
    vel = -20.0 * (pts - centre) + rng.normal(0.0, 0.3, (n, 3)) + np.array([0.5, 0.2, -0.1])  # converging
    sc.add_spheres(pts, rng.uniform(0.6 * R, R, n), material="glass", velocities=vel,
                   angular_velocities=rng.normal(0.0, 50.0, (n, 3)))
    sim = Simulation(sc, dt="auto", device=device)
    m, inertia = sim.model.host["mass"], sim.model.host["inertia"][:, 0]

    def momenta():
        x, v, w = sim.state.pos.numpy(), sim.state.vel.numpy(), sim.state.omega.numpy()
        p = np.sum(m[:, None] * v, axis=0)
        orbital = m[:, None] * np.cross(x, v)
        spin = inertia[:, None] * w
        l_tot = np.sum(orbital + spin, axis=0)
        scale_p = float(np.sum(m * np.linalg.norm(v, axis=1)))
        scale_l = float(np.sum(np.linalg.norm(orbital, axis=1) + np.linalg.norm(spin, axis=1)))
        return p, l_tot, scale_p, scale_l

    p0, l0, scale_p, scale_l = momenta()
    ke0 = sim.kinetic_energy()
    n_contacts = 0
    for _ in range(40):
        sim.step(100)
        n_contacts += len(sim.frame().contacts)
    p1, l1, _, _ = momenta()
    dp = float(np.max(np.abs(p1 - p0))) / scale_p
    dl = float(np.max(np.abs(l1 - l0))) / scale_l
    print(f"free cloud, {sim.step_count} steps, {n_contacts / 40:.1f} contacts per frame, KE lost"
          f" {1 - sim.kinetic_energy() / ke0:.1%}: |dP|/sum m|v| = {dp:.1e}, |dL|/scale = {dl:.1e}")
    assert n_contacts > 40 and sim.kinetic_energy() < 0.9 * ke0  # collisions happened and dissipated
    assert dp <= 1e-12
    assert dl <= 1e-12
    assert math.isfinite(dp)
