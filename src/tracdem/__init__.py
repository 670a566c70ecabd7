"""tracdem: discrete element method for spheres and convex polyhedra, with contact areas and tractions.

``import tracdem`` stays light: Warp kernels compile on first use, plotting and graph libraries are imported
where they are used.
"""

from tracdem.core.errors import ScenarioError, SimulationBlowUp, TimeStepError, TracdemError
from tracdem.core.frame import ContactTable, Frame, ParticleFrame
from tracdem.scene import ContactModel, ContactPair, InitialOverlapWarning, Inlet, Material, Plane, Polygon, Scene

__version__ = "0.1.0"


def __getattr__(name):
    # lazy: these pull in Warp kernels / h5py only when asked for
    if name == "Simulation":
        from tracdem.simulation import Simulation

        return Simulation
    if name == "open_results":
        from tracdem.io.results import open_results

        return open_results
    if name == "load_scenario":
        from tracdem.io.scenario import load_scenario

        return load_scenario
    raise AttributeError(name)


__all__ = [
    "ContactModel", "ContactPair", "ContactTable", "InitialOverlapWarning", "Frame", "Inlet", "Material", "ParticleFrame", "Plane", "Polygon",
    "Scene", "ScenarioError", "SimulationBlowUp", "TimeStepError", "TracdemError", "Simulation",
    "open_results", "load_scenario", "__version__",
]
