"""The simulator: Gilbert growth, the wetting–drying spring model, runs and trajectories.

- :mod:`sim.gilbert`: exact event-driven Gilbert tessellation of a square.
- :mod:`sim.springs`: one wetting–drying cycle, its parameters and its stable bound.
- :mod:`sim.run`: a run from a Gilbert tessellation or any mosaic until the stopping
  rule, recording the metrics of :mod:`crackvision.metrics` every cycle.
- :mod:`sim.output` and :mod:`sim.plots`: the run directory and its figures.

The model and what its parameters do: ``docs/simulation.md``. Everything here
produces and consumes the core :class:`~crackvision.mosaic.Mosaic`.

Examples
--------
>>> from sim import run_simulation
>>> r = run_simulation(n_seeds=30, size=10.0, rng=1, hausdorff=False)
>>> r.converged
True
"""

from .gilbert import gilbert_cracks, gilbert_tessellation
from .run import SimulationResult, rerun, run_simulation
from .springs import (
    InstabilityError,
    SpringModel,
    SpringParameters,
    monotone_kappa_bound,
    stable_kappa_bound,
    wetting_drying_cycle,
)

__all__ = [
    "gilbert_tessellation",
    "gilbert_cracks",
    "run_simulation",
    "rerun",
    "SimulationResult",
    "SpringParameters",
    "SpringModel",
    "InstabilityError",
    "wetting_drying_cycle",
    "stable_kappa_bound",
    "monotone_kappa_bound",
]
