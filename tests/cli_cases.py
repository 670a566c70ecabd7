"""The small scenario the command-line tests run (eight spheres in a box, 0.01 s)."""

SMALL = """\
title = "eight spheres in a box"

[simulation]
end_time = 0.01
output_interval = 0.005

[[materials]]
name = "grain"
density = 2000.0

[contact.particle_particle]
k_n = 5000.0
k_t = 2500.0
restitution = 0.5
friction_kinetic = 0.5

[contact.particle_wall]
k_n = 5000.0
k_t = 2500.0
restitution = 0.5
friction_kinetic = 0.5

[[particles]]
material = "grain"
radius = 0.007
lattice = { lo = [0.0, 0.0, 0.0], hi = [0.03, 0.03, 0.03], spacing = 0.015 }

[[walls]]
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.03, 0.1, 0.03]
"""
