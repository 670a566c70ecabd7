"""Host snapshots of one output frame: the particle state and the contact table, as numpy arrays.

This is the only thing output and analysis receive from a simulation; they never call back into the physics.

Conventions (pinned by tests):
- ``contacts.i`` is a particle index. ``contacts.j`` is a particle index for particle-particle contacts and
  ``-1 - wall_id`` for particle-wall contacts (so ``j < 0`` means a wall; ``wall_id = -1 - j``).
- ``normal`` points from ``i`` towards ``j`` (for a wall contact: from the particle into the wall).
- ``force`` is the total contact force acting on ``j`` from ``i`` (normal + tangential + damping); the force on
  ``i`` is ``-force``. ``force_normal = (force . normal) normal``, ``force_tangential = force - force_normal``.
- ``traction = force / area`` and ``traction_magnitude = |force| / area`` (Pa).
- ``kind``: see ``CONTACT_KINDS``.
- Quaternions are ``(x, y, z, w)``, rotating body-frame vectors into the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

#: contact kind codes stored in ``ContactTable.kind``
CONTACT_KINDS = {0: "sphere-sphere", 1: "sphere-wall", 2: "face-face", 3: "edge-face", 4: "vertex-face",
                 5: "edge-edge", 6: "face-wall", 7: "edge-wall", 8: "vertex-wall", 9: "sphere-polyhedron"}

#: SI unit of every particle field
PARTICLE_UNITS = {
    "id": "-",
    "position": "m",
    "velocity": "m/s",
    "angular_velocity": "rad/s",
    "orientation": "-",
    "radius": "m",
    "mass": "kg",
    "material": "-",
}

#: SI unit of every contact field
CONTACT_UNITS = {
    "i": "-",
    "j": "-",
    "kind": "-",
    "point": "m",
    "normal": "-",
    "depth": "m",
    "volume": "m^3",
    "area": "m^2",
    "force": "N",
    "force_normal": "N",
    "force_tangential": "N",
    "traction": "Pa",
    "traction_magnitude": "Pa",
    "triangle": "-",
}


@dataclass
class ParticleFrame:
    """State of the ``n`` active particles. Shapes: ``(n,)``, ``(n, 3)`` or ``(n, 4)``."""

    id: np.ndarray  # (n,) int64, the particle's index in the scene
    position: np.ndarray  # (n, 3) m
    velocity: np.ndarray  # (n, 3) m/s
    angular_velocity: np.ndarray  # (n, 3) rad/s, world frame
    orientation: np.ndarray  # (n, 4) unit quaternion (x, y, z, w)
    radius: np.ndarray  # (n,) m (bounding radius for non-spheres)
    mass: np.ndarray  # (n,) kg
    material: np.ndarray  # (n,) int32 material index

    def __len__(self) -> int:
        return int(self.id.shape[0])


@dataclass
class ContactTable:
    """The ``m`` touching contacts of one frame (see the module docstring for conventions)."""

    i: np.ndarray  # (m,) int64
    j: np.ndarray  # (m,) int64, -1 - wall_id for walls
    kind: np.ndarray  # (m,) int8
    point: np.ndarray  # (m, 3) m
    normal: np.ndarray  # (m, 3)
    depth: np.ndarray  # (m,) m
    volume: np.ndarray  # (m,) m^3
    area: np.ndarray  # (m,) m^2
    force: np.ndarray  # (m, 3) N, on j from i
    force_normal: np.ndarray  # (m, 3) N
    force_tangential: np.ndarray  # (m, 3) N
    traction: np.ndarray  # (m, 3) Pa
    traction_magnitude: np.ndarray  # (m,) Pa
    triangle: np.ndarray = None  # (m,) int64: a mesh wall contact's triangle (its index in the mesh); else -1

    def __post_init__(self) -> None:
        if self.triangle is None:
            self.triangle = np.full(np.asarray(self.i).shape[0], -1, dtype=np.int64)

    def __len__(self) -> int:
        return int(self.i.shape[0])

    @property
    def is_wall(self) -> np.ndarray:
        return self.j < 0

    @classmethod
    def empty(cls) -> "ContactTable":
        kw = {}
        for f in fields(cls):
            vec = f.name in ("point", "normal", "force", "force_normal", "force_tangential", "traction")
            dtype = np.int64 if f.name in ("i", "j", "triangle") else (np.int8 if f.name == "kind" else np.float64)
            kw[f.name] = np.zeros((0, 3) if vec else (0,), dtype=dtype)
        return cls(**kw)

    @classmethod
    def from_force(cls, *, i, j, kind, point, normal, depth, volume, area, force, triangle=None) -> "ContactTable":
        """Build a table from the primary fields; the decomposition and the tractions are derived here."""
        force = np.asarray(force, dtype=np.float64).reshape(-1, 3)
        normal = np.asarray(normal, dtype=np.float64).reshape(-1, 3)
        area = np.asarray(area, dtype=np.float64)
        fn = np.sum(force * normal, axis=1)[:, None] * normal
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_a = np.where(area > 0.0, 1.0 / np.where(area > 0.0, area, 1.0), 0.0)
        traction = force * inv_a[:, None]
        return cls(
            i=np.asarray(i, dtype=np.int64),
            j=np.asarray(j, dtype=np.int64),
            kind=np.asarray(kind, dtype=np.int8),
            point=np.asarray(point, dtype=np.float64).reshape(-1, 3),
            normal=normal,
            depth=np.asarray(depth, dtype=np.float64),
            volume=np.asarray(volume, dtype=np.float64),
            area=area,
            force=force,
            force_normal=fn,
            force_tangential=force - fn,
            traction=traction,
            traction_magnitude=np.linalg.norm(force, axis=1) * inv_a,
            triangle=None if triangle is None else np.asarray(triangle, dtype=np.int64),
        )


@dataclass
class Frame:
    """One output frame."""

    step: int
    time: float  # s
    particles: ParticleFrame
    contacts: ContactTable
    kinetic_energy: float = 0.0  # J, translational + rotational of the active particles
    extra: dict = field(default_factory=dict)
