"""Tiny real runs for the report tests: a sphere heap, a binary cube stack (overhang) and a mixed scene, each a
few seconds of simulation on the CPU."""

from __future__ import annotations

from pathlib import Path

SCENES = {
    # six glass spheres (radius 5 mm) in a pyramid, settling in a thin box
    "spheres": """title = "tiny sphere heap"
[simulation]
end_time = 0.06
dt = 2e-5
output_interval = 0.01
vtk = false
[[materials]]
name = "glass"
density = 2000.0
[contact.particle_particle]
k_n = 5000.0
restitution = 0.5
friction_static = 0.5
[contact.particle_wall]
k_n = 5000.0
restitution = 0.3
friction_static = 0.8
[[walls]]
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.04, 0.1, 0.012]
[[particles]]
material = "glass"
radius = 0.005
positions = [[0.006, 0.0051, 0.006], [0.0172, 0.0051, 0.006], [0.0284, 0.0051, 0.006],
             [0.0116, 0.0148, 0.006], [0.0228, 0.0148, 0.006], [0.017, 0.025, 0.006]]
""",
    # two 10 mm cubes, the top one shifted 2.5 mm (the paper's overhang stack): one cube-cube and one cube-floor
    # contact, the cube-cube one the weaker (the smallest line of the force network)
    "cubes": """title = "Binary cube stack: overhang"
[simulation]
end_time = 0.03
dt = "auto"
output_interval = 0.005
vtk = false
[[materials]]
name = "cube"
density = 1000.0
[[shapes]]
name = "cube10"
type = "cube"
side = 0.01
[contact.particle_particle]
model = "volume"
k_n = 5.0e7
k_t = 2.5e7
restitution = 0.1
friction_static = 0.5
[contact.particle_wall]
model = "volume"
k_n = 5.0e7
k_t = 2.5e7
restitution = 0.1
friction_static = 0.5
[[particles]]
material = "cube"
shape = "cube10"
positions = [[0.0, 0.005, 0.0], [0.0025, 0.015, 0.0]]
[[walls]]
type = "plane"
name = "floor"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
""",
    # the cube stack beside three spheres: particle_shape -1 and 0 in one file
    "mixed": """title = "two cubes and three spheres"
[simulation]
end_time = 0.03
dt = "auto"
output_interval = 0.005
vtk = false
[[materials]]
name = "glass"
density = 2500.0
[[materials]]
name = "cube"
density = 1000.0
[[shapes]]
name = "cube10"
type = "cube"
side = 0.01
[contact.particle_particle]
model = "volume"
k_n = 5.0e7
k_t = 2.5e7
restitution = 0.1
friction_static = 0.5
[contact.particle_wall]
model = "volume"
k_n = 5.0e7
k_t = 2.5e7
restitution = 0.1
friction_static = 0.5
[[contact.pairs]]
shapes = ["sphere", "sphere"]
k_n = 3000.0
restitution = 0.3
friction_static = 0.3
[[contact.pairs]]
shapes = ["sphere", "polyhedron"]
k_n = 3000.0
restitution = 0.3
friction_static = 0.4
[[contact.pairs]]
shapes = ["sphere", "wall"]
k_n = 3000.0
restitution = 0.3
friction_static = 0.5
[[particles]]
material = "cube"
shape = "cube10"
positions = [[0.0, 0.005, 0.0], [0.0025, 0.015, 0.0]]
[[particles]]
material = "glass"
radius = 0.005
positions = [[0.0105, 0.005, 0.0], [0.0205, 0.005, 0.0], [0.0155, 0.0137, 0.0]]
[[walls]]
type = "plane"
name = "floor"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
""",
}


def make_run(folder: Path, name: str) -> Path:
    """Simulate scene ``name`` of ``SCENES`` into ``folder`` (results.h5 with the scenario text); returns it."""
    from tracdem.io.scenario import parse_scenario
    from tracdem.simulation import Simulation

    sc = parse_scenario(SCENES[name])
    sim = Simulation(sc.scene, dt=sc.run.dt, device="cpu")
    sim.run(sc.run.end_time, out_dir=folder, output_interval=sc.run.output_interval, vtk=False,
            scenario_text=sc.text)
    return Path(folder)
