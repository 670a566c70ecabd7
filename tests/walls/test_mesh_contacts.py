"""Triangle-mesh walls against their analytic equivalents, and moving walls against exact kinematics.

- A tessellated floor (2 triangles, a regular grid, a random Delaunay tessellation) gives a sphere sliding and
  rolling across its edges and vertices exactly the plane's forces and trajectory (1e-9: the same contact at the
  same closest point, its history carried from triangle to triangle), and a cube at rest or sliding on it the
  plane's (its overlaps with the triangles' cells sum to the half-space's).
- A sphere in a 90-degree concave crease feels two face contacts (the two planes' forces), no edge contact; on a
  convex edge or vertex of a cube's surface, one contact at the edge or vertex.
- A drum rotating empty keeps its vertices on their circles (to rounding) after 10^6 steps: the pose is an exact
  function of time.
- A sphere dropped on a belt (a plane moving along itself) slips until its contact point moves with the belt:
  t_s = 2 v_b / (7 mu g), centre speed 2 v_b / 7 (solid sphere), distance mu g t_s^2 / 2.
- The force of a settled bed on a mesh floor equals its weight within 0.1 %.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay

from tracdem import ContactModel, Scene, Simulation
from tracdem.walls.motion import Linear, Rotation

G = 9.81
R = 0.01
L = 0.2


def floor_mesh(kind: str, seed: int = 0):
    """A square floor y = 0, |x|, |z| <= L, normals +y: 2 triangles, a 6 x 6 grid, or random points."""
    if kind == "two":
        pts = np.array([[-L, -L], [L, -L], [L, L], [-L, L]])
    elif kind == "grid":
        g = np.linspace(-L, L, 7)
        pts = np.array([[a, b] for a in g for b in g])
    else:
        rng = np.random.default_rng(seed)
        pts = np.vstack([[[-L, -L], [L, -L], [L, L], [-L, L]], rng.uniform(-L, L, (60, 2))])
    tri = Delaunay(pts).simplices.copy()
    v = np.column_stack([pts[:, 0], np.zeros(len(pts)), pts[:, 1]])
    n = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    flip = n[:, 1] < 0
    tri[flip] = tri[flip][:, ::-1]
    return v, tri


def _scene(model: ContactModel, floor: str | None) -> Scene:
    sc = Scene()
    sc.add_material("glass", density=2500.0)
    sc.particle_particle = model
    sc.particle_wall = model
    if floor is None:
        sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    else:
        v, t = floor_mesh(floor)
        sc.add_mesh(v, triangles=t)
    return sc


def _track(sim: Simulation, blocks: int, steps: int) -> np.ndarray:
    out = []
    for _ in range(blocks):
        sim.step(steps)
        out.append(np.concatenate([sim.by_id(n)[0] for n in ("pos", "vel", "omega", "quat")]))
    return np.array(out)


@pytest.mark.parametrize("floor", ["two", "grid", "random"])
def test_sphere_sliding_and_rolling_on_a_tessellated_floor_is_the_plane(device, floor):
    model = ContactModel(k_n=1e5, restitution=0.5, friction_static=0.3, rolling_friction=0.01)
    runs = []
    for f in (None, floor):
        sc = _scene(model, f)
        # sliding with backspin, then rolling: it crosses many edges (and passes near vertices)
        sc.add_spheres([[-0.15, R - 2e-5, 0.013]], R, material="glass", velocities=[[0.6, 0.0, 0.23]],
                       angular_velocities=[[3.0, 0.0, 20.0]])
        sim = Simulation(sc, dt=1e-5, device=device)
        runs.append((_track(sim, 30, 1000), sim.frame().contacts))
    (a, ca), (b, cb) = runs
    assert a[-1, 0] - (-0.15) > 0.1  # it travelled across the floor (0.12 m)
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-9)
    assert len(ca) == len(cb) == 1
    np.testing.assert_allclose(cb.force, ca.force, rtol=0, atol=1e-9 * 2500 * 4.19e-6 * G)
    assert cb.triangle[0] >= 0 and ca.triangle[0] == -1


@pytest.mark.parametrize("floor", ["two", "random"])
def test_cube_at_rest_and_sliding_on_a_tessellated_floor_is_the_plane(device, floor):
    from tracdem.shapes.polyhedron import ConvexPolyhedron

    k_v = 1e9
    side = 0.01
    mass = 2500.0 * side**3
    depth = mass * G / (k_v * side * side)  # at rest: k_v V = m g
    model = ContactModel(model="volume", k_n=k_v, restitution=0.5, friction_static=0.3)
    for vel in ((0.0, 0.0, 0.0), (0.15, 0.0, 0.05)):
        runs = []
        for f in (None, floor):
            sc = _scene(model, f)
            sc.add_polyhedra(ConvexPolyhedron.cube(side), [[-0.07, 0.5 * side - depth, 0.021]], material="glass",
                             velocities=[vel])
            sim = Simulation(sc, dt=2e-6, device=device)
            runs.append((_track(sim, 10, 500), sim.frame().contacts))
        (a, ca), (b, cb) = runs
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9)
        np.testing.assert_allclose(cb.force, ca.force, rtol=0, atol=1e-9 * mass * G)
        np.testing.assert_allclose(cb.volume, ca.volume, rtol=1e-9)


def _crease_scene(model: ContactModel, mesh: bool) -> Scene:
    """No gravity; a floor y = 0 and a wall x = 0 meeting in a 90-degree crease along z: one mesh (normals into
    the region x, y > 0), or two planes."""
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("glass", density=2500.0)
    sc.particle_particle = sc.particle_wall = model
    if mesh:
        v = np.array([[0, 0, -L], [L, 0, -L], [L, 0, L], [0, 0, L], [0, L, -L], [0, L, L]], float)
        sc.add_mesh(v, triangles=np.array([[0, 3, 2], [0, 2, 1], [0, 4, 5], [0, 5, 3]]))
    else:
        sc.add_plane((0, 0, 0), (0, 1, 0))
        sc.add_plane((0, 0, 0), (1, 0, 0))
    return sc


def test_sphere_in_a_concave_crease_feels_two_faces(device):
    """A floor y = 0 and a wall x = 0 (one mesh, normals into the corner region x, y > 0): the sphere pressed
    into the crease gets the two planes' contacts, and nothing at the edge."""
    model = ContactModel(k_n=1e5, restitution=0.5, friction_static=0.3)
    d = 1e-4
    pos = [[R - d, R - d, 0.0]]
    res = []
    for mesh in (True, False):
        sc = _crease_scene(model, mesh)
        sc.add_spheres(pos, R, material="glass")
        res.append(Simulation(sc, dt=1e-5, device=device).frame().contacts)
    cm, cp = res
    assert len(cm) == 2 and len(cp) == 2
    np.testing.assert_allclose(np.sort(cm.depth), [d, d], rtol=1e-9)
    np.testing.assert_allclose(cm.force.sum(axis=0), cp.force.sum(axis=0), rtol=1e-9)
    normals = cm.normal[np.argsort(cm.normal[:, 0])]
    np.testing.assert_allclose(normals, [[-1, 0, 0], [0, -1, 0]], atol=1e-12)


def _cube_surface(h: float = 0.05):
    """The outside of the cube [-h, h]^3 as 12 triangles, normals outward (the solid is the cube)."""
    v = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tri = []
    for a, b, c, e in quads:
        tri += [[a, b, c], [a, c, e]]
    tri = np.array(tri)
    n = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    c = v[tri].mean(axis=1)
    flip = np.einsum("ij,ij->i", n, c) < 0
    tri[flip] = tri[flip][:, ::-1]
    return v, tri


@pytest.mark.parametrize("where", ["edge", "vertex", "edge-near-vertex"])
def test_sphere_on_a_convex_edge_or_vertex_feels_one_contact(device, where):
    h = 0.05
    d = 2e-4
    model = ContactModel(k_n=1e5, restitution=0.5, friction_static=0.3)
    if where == "edge":
        u = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
        target = np.array([h, h, 0.013])
    elif where == "edge-near-vertex":
        u = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
        target = np.array([h, h, h - 1e-3])
    else:
        u = np.ones(3) / np.sqrt(3.0)
        target = np.array([h, h, h])
    pos = target + (R - d) * u
    v, tri = _cube_surface(h)
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("glass", density=2500.0)
    sc.particle_particle = sc.particle_wall = model
    sc.add_mesh(v, triangles=tri)
    sc.add_spheres([pos], R, material="glass")
    c = Simulation(sc, dt=1e-5, device=device).frame().contacts
    assert len(c) == 1
    assert c.depth[0] == pytest.approx(d, rel=1e-9)
    np.testing.assert_allclose(c.normal[0], -u, atol=1e-12)
    np.testing.assert_allclose(c.point[0], target, atol=1e-12)
    assert np.linalg.norm(c.force[0]) == pytest.approx(1e5 * d, rel=1e-9)


def test_drum_rotating_empty_keeps_its_vertices_exact(device):
    """10^6 steps of a rotating drum (a 48-gon prism mesh): its vertices stay on their circles, at the angle
    omega t, to rounding (the pose is computed from t = step dt, not accumulated)."""
    n, rad, length = 48, 0.1, 0.05
    a = 2 * np.pi * np.arange(n) / n
    ring = np.column_stack([rad * np.cos(a), rad * np.sin(a)])
    v = np.vstack([np.column_stack([ring, np.zeros(n)]), np.column_stack([ring, np.full(n, length)])])
    tri = []
    for k in range(n):
        k1 = (k + 1) % n
        tri += [[k, n + k, n + k1], [k, n + k1, k1]]  # normals inward (towards the axis)
    omega = 2.0  # rad/s
    sc = Scene(gravity=(0.0, -G, 0.0))
    sc.add_material("glass", density=2500.0)
    sc.particle_particle = sc.particle_wall = ContactModel(k_n=1e5, restitution=0.5, friction_static=0.3)
    wid = sc.add_mesh(v, triangles=np.array(tri), motion=Rotation((0, 0, 0), (0, 0, 1), omega))
    sc.add_spheres([[0.0, -rad + R + 0.02, 0.5 * length]], R, material="glass")
    dt = 1e-5
    sim = Simulation(sc, dt=dt, device=device)
    steps = 1_000_000 if device == "cpu" else 200_000
    sim.step(steps)
    x = sim.wall_vertices(wid)
    t = steps * dt
    c, s = np.cos(omega * t), np.sin(omega * t)
    v = sim.scene.walls[wid].vertices  # the mesh's vertices (merged and numbered by the loader)
    ref = v @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.hypot(x[:, 0], x[:, 1]), rad, rtol=1e-13)


def test_sphere_dropped_on_a_belt_reaches_its_speed_after_the_friction_distance(device):
    v_b, mu = 0.5, 0.4
    model = ContactModel(k_n=1e6, restitution=0.3, friction_static=mu)
    sc = Scene(gravity=(0.0, -G, 0.0))
    sc.add_material("glass", density=2500.0)
    sc.particle_particle = sc.particle_wall = model
    sc.add_plane((0, 0, 0), (0, 1, 0), motion=Linear((v_b, 0.0, 0.0)))
    m = 2500.0 * 4.0 / 3.0 * np.pi * R**3
    sc.add_spheres([[0.0, R - m * G / 1e6, 0.0]], R, material="glass")  # resting on the belt at equilibrium
    dt = 2e-6
    sim = Simulation(sc, dt=dt, device=device)
    t_s = 2.0 * v_b / (7.0 * mu * G)
    x0 = sim.by_id("pos")[0, 0]
    n_s = int(round(t_s / dt))
    sim.step(n_s // 2)
    v_half = sim.by_id("vel")[0, 0]
    assert v_half == pytest.approx(mu * G * t_s / 2, rel=2e-3)  # slipping: accelerated by mu g
    sim.step(n_s - n_s // 2 + 2000)
    x1 = sim.by_id("pos")[0, 0]
    vx = sim.by_id("vel")[0, 0]
    wz = sim.by_id("omega")[0, 2]
    assert vx == pytest.approx(2.0 * v_b / 7.0, rel=2e-3)
    assert vx + wz * R == pytest.approx(v_b, rel=2e-3)  # the contact point moves with the belt
    dist = 0.5 * mu * G * t_s**2 + 2.0 * v_b / 7.0 * 2000 * dt
    assert x1 - x0 == pytest.approx(dist, rel=2e-3)


def test_settled_bed_loads_its_mesh_floor_with_its_weight(device):
    v, tri = floor_mesh("random")
    model = ContactModel(k_n=1e5, restitution=0.3, friction_static=0.3)
    sc = Scene(gravity=(0.0, -G, 0.0))
    sc.add_material("glass", density=2500.0)
    sc.particle_particle = sc.particle_wall = model
    # frictionless side walls: the floor carries the whole weight (no Janssen arching onto the sides)
    sc.add_material("smooth", density=7800.0)
    sc.set_contact_pair(ContactModel(k_n=1e5, restitution=0.3, friction_static=0.0), materials=("glass", "smooth"))
    floor = sc.add_mesh(v * 0.25, triangles=tri)
    h = 0.05
    for quad in ([[-h, 0, -h], [-h, 0, h], [-h, 0.2, h], [-h, 0.2, -h]], [[h, 0, -h], [h, 0.2, -h], [h, 0.2, h], [h, 0, h]],
                 [[-h, 0, -h], [-h, 0.2, -h], [h, 0.2, -h], [h, 0, -h]], [[-h, 0, h], [h, 0, h], [h, 0.2, h], [-h, 0.2, h]]):
        sc.add_polygon(quad, material="smooth")
    g = np.arange(-0.04, 0.041, 0.0201)
    pos = np.array([[x, 0.011 + 0.021 * k, z] for x in g for z in g for k in range(3)])
    rng = np.random.default_rng(1)
    pos[:, [0, 2]] += rng.uniform(-1e-3, 1e-3, (len(pos), 2))
    ids = sc.add_spheres(pos, R * 0.95, material="glass")
    sim = Simulation(sc, dt=2e-5, device=device)
    sim.step(40000)
    f, t = sim.wall_loads()
    weight = float(np.sum(sim.by_id("mass")[ids])) * G
    assert float(np.abs(sim.by_id("vel")).max()) < 5e-3  # settled (the floor's load is steady to 1e-4)
    assert -f[floor, 1] == pytest.approx(weight, rel=1e-3)
    np.testing.assert_allclose(f[1:, 1], 0.0, atol=1e-9 * weight)  # frictionless sides carry none of it


def _box_overlap(lo, hi, cube_lo, cube_hi) -> float:
    """The volume of the intersection of two axis-aligned boxes."""
    d = np.clip(np.minimum(hi, cube_hi) - np.maximum(lo, cube_lo), 0.0, None)
    return float(np.prod(d))


def test_cube_on_a_convex_edge_overlaps_the_solid_once(device):
    """A cube pressed onto the convex edge of a box given as its outside surface (12 triangles): the overlaps
    with the cells of the two faces partition the overlap with the solid box (no volume counted twice), and
    each face gives one contact."""
    from tracdem.shapes.polyhedron import ConvexPolyhedron

    h, side, d = 0.05, 0.01, 4e-4
    v, tri = _cube_surface(h)
    model = ContactModel(model="volume", k_n=1e9, restitution=0.5, friction_static=0.3)
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("glass", density=2500.0)
    sc.particle_particle = sc.particle_wall = model
    sc.add_mesh(v, triangles=tri)
    centre = np.array([h + 0.5 * side - d, h + 0.5 * side - 2 * d, 0.013])
    sc.add_polyhedra(ConvexPolyhedron.cube(side), [centre], material="glass")
    c = Simulation(sc, dt=2e-6, device=device).frame().contacts
    ref = _box_overlap(np.full(3, -h), np.full(3, h), centre - 0.5 * side, centre + 0.5 * side)
    assert len(c) == 2
    assert float(c.volume.sum()) == pytest.approx(ref, rel=1e-9)


def test_cube_in_a_concave_crease_carries_both_contacts(device):
    """A cube pressed into the 90-degree crease of a floor and a wall (one mesh) gets two contacts, one per face,
    with the normals of the two faces. Each face's cell ends at the crease (the plane through the edge along the
    other face), so the corner strip that two half-spaces would both count is counted by neither: each volume is
    (side - d) d side, where two planes give side d side each; the cut face at the crease tilts each contact's
    area vector by d side (its area) against the face's (side - d) side."""
    from tracdem.shapes.polyhedron import ConvexPolyhedron

    side, d = 0.01, 2e-4
    model = ContactModel(model="volume", k_n=1e9, restitution=0.5, friction_static=0.3)
    res = []
    for mesh in (True, False):
        sc = _crease_scene(model, mesh)
        sc.add_polyhedra(ConvexPolyhedron.cube(side), [[0.5 * side - d, 0.5 * side - d, 0.0]], material="glass")
        res.append(Simulation(sc, dt=2e-6, device=device).frame().contacts)
    cm, cp = res
    assert len(cm) == len(cp) == 2
    np.testing.assert_allclose(cm.volume, (side - d) * d * side, rtol=1e-9)
    np.testing.assert_allclose(cp.volume, side * d * side, rtol=1e-9)
    normals = cm.normal[np.argsort(cm.normal[:, 0])]
    tilt = d / (side - d)
    np.testing.assert_allclose(normals, np.array([[-1, tilt, 0], [tilt, -1, 0]]) / np.hypot(1, tilt), atol=1e-12)


def test_no_cap_on_walls(device):
    """Sixty polygon walls (the old limit was 32) and a mesh: every sphere lands on its own tile."""
    model = ContactModel(k_n=1e5, restitution=0.5, friction_static=0.3)
    sc = Scene()
    sc.add_material("glass", density=2500.0)
    sc.particle_particle = sc.particle_wall = model
    tiles = []
    for a in range(6):
        for b in range(10):
            x0, z0 = 0.03 * a, 0.03 * b
            tiles.append(sc.add_polygon([[x0, 0, z0], [x0, 0, z0 + 0.03], [x0 + 0.03, 0, z0 + 0.03],
                                         [x0 + 0.03, 0, z0]]))
    pos = [[0.03 * a + 0.015, 0.012, 0.03 * b + 0.015] for a in range(6) for b in range(10)]
    sc.add_spheres(pos, R, material="glass")
    sim = Simulation(sc, dt=1e-5, device=device)
    sim.step(20000)  # landed, bounced, at rest
    c = sim.frame().contacts
    assert len(c) == 60
    assert sorted((-1 - c.j).tolist()) == tiles  # each sphere on its own tile
    assert sim.contacts.walls.rows == 60  # one row each: memory follows the contacts, not particles x walls


@pytest.mark.parametrize("curvature, contacts", [(0.0, 2), (8.0, 1)])
def test_curvature_makes_a_tessellated_drum_one_surface(device, curvature, contacts):
    """A sphere pressed onto an edge between two facets of a 48-gon drum (7.5 degrees between facets, a
    concave crease seen from inside): two contacts when each facet is its own surface (the doubled force of a
    tessellated curve), one (at a closest point) when ``curvature`` makes the drum one surface."""
    n, rad, length = 48, 0.1, 0.05
    a = 2 * np.pi * np.arange(n) / n - 0.5 * np.pi  # a vertex of the polygon straight below the axis
    ring = np.column_stack([rad * np.cos(a), rad * np.sin(a)])
    v = np.vstack([np.column_stack([ring, np.zeros(n)]), np.column_stack([ring, np.full(n, length)])])
    tri = []
    for k in range(n):
        k1 = (k + 1) % n
        tri += [[k, n + k, n + k1], [k, n + k1, k1]]
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("glass", density=2500.0)
    sc.particle_particle = sc.particle_wall = ContactModel(k_n=1e5, restitution=0.5, friction_static=0.3)
    sc.add_mesh(v, triangles=np.array(tri), curvature=curvature)
    d = 1e-4
    sc.add_spheres([[0.0, -rad + R - d, 0.5 * length]], R, material="glass")
    c = Simulation(sc, dt=1e-5, device=device).frame().contacts
    assert len(c) == contacts
    # inside the drum the facets are nearer than their edge: each facet's contact has depth R - (R - d) cos(pi / n)
    np.testing.assert_allclose(c.depth, R - (R - d) * np.cos(np.pi / n), rtol=1e-9)
    np.testing.assert_allclose(np.abs(c.normal[:, 0]), np.sin(np.pi / n), rtol=1e-9)


def test_a_gate_moving_for_a_moment_shortens_the_list_only_then():
    """The wall rows stay valid until a wall may have moved half a skin: a time table's speed counts over the
    window ahead only."""
    from tracdem.walls.motion import MotionSchedule, Table

    gate = Table([1.0, 1.1], [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])  # 1 m/s between t = 1 and 1.1 s
    sched = MotionSchedule([0.0], [gate])
    dt, half = 1e-5, 1e-4
    assert sched.steps_valid(half, dt, 0.5) >= 30000  # quiet until the gate moves (0.5 s ahead: 50,000 steps)
    assert sched.steps_valid(half, dt, 1.05) == 10  # 1e-4 m at 1 m/s: 10 steps
    assert sched.steps_valid(half, dt, 0.5 + 0.49999) <= 10  # just before it moves
    assert MotionSchedule([0.0], []).steps_valid(half, dt, 0.0) is None
