"""The static model: materials, contact parameter sets, particles, walls and inlets, built on the host."""

from tracdem.scene.model import (
    ContactModel,
    ContactPair,
    InitialOverlapWarning,
    Inlet,
    Material,
    Plane,
    Polygon,
    Scene,
)

__all__ = ["ContactModel", "ContactPair", "InitialOverlapWarning", "Inlet", "Material", "Plane", "Polygon", "Scene"]
