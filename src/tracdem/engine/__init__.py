"""The engine: the three kinds of data of a run and the step that flows through them.

- ``Model`` (``model.py``): built once from a ``Scene``: per-particle static data (radius, mass, inertia,
  material, shape), the parameter tables per pair type (``tracdem.laws.params``), the walls, the shape table,
  gravity, the domain, and the kernels' variants.
- ``State`` (``state.py``): the per-particle arrays that a step reads and writes (position, velocities,
  orientation, active flag, force sums), which know their own names, dtypes, and whether they are reordered and
  checkpointed.
- ``Contacts`` (``contacts.py``): the neighbour list with its tangential and rolling histories, the per
  (particle, wall) histories and masks, and the per-contact output records.
- ``step.py``: the launches of one step, in order: contact kernels (collide -> law -> sums) then the
  integrator; and the list rebuild between steps.

``tracdem.Simulation`` is the runner over these: inlets, output, checkpoints, progress, recorded commands.
"""

from tracdem.engine.contacts import Contacts
from tracdem.engine.model import Model
from tracdem.engine.state import State

__all__ = ["Contacts", "Model", "State"]
