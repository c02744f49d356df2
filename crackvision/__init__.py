"""crackvision: measure, simulate and compare polygonal crack mosaics.

The shared core is the :class:`~crackvision.mosaic.Mosaic` type and the metrics
of :mod:`crackvision.metrics`, used identically for photos and simulations.

The public API, small on purpose:

- :class:`Mosaic` and :mod:`crackvision.synth` (exact test mosaics);
- :func:`compute_metrics` (everything of ``docs/metrics.md`` for one mosaic);
- :func:`measure` (a photo or a GeoJSON of cells → mosaic and metrics);
- :func:`compare` (photos, mosaics and simulation runs, pairwise);
- :func:`read_mosaic`, :func:`write_mosaic` (GeoJSON, JSON, npz);
- the simulator is the separate package :mod:`sim`.

Examples
--------
>>> import crackvision as cv
>>> m = cv.synth.hexagon_lattice(8, 8)
>>> r = cv.compute_metrics(m, n_boot=0)
>>> r.n, r.v
(3.0, 6.0)
"""

from importlib import import_module

from .errors import CrackvisionError, InputFileError, MosaicError, NoInteriorCellsError, ParameterError
from .mosaic import Mosaic

__version__ = "0.1.0"

__all__ = [
    "Mosaic",
    "compute_metrics",
    "measure",
    "compare",
    "read_mosaic",
    "write_mosaic",
    "synth",
    "CrackvisionError",
    "MosaicError",
    "NoInteriorCellsError",
    "ParameterError",
    "InputFileError",
    "__version__",
]

# Imported on first use, so that `import crackvision` (and the CLI's start-up) stays light.
_LAZY = {
    "compute_metrics": ("metrics", "compute_metrics"),
    "measure": ("measure", "measure"),
    "compare": ("compare", "compare"),
    "read_mosaic": ("io", "read_mosaic"),
    "write_mosaic": ("io", "write_mosaic"),
    "synth": ("synth", None),
}


def __getattr__(name):
    if name in _LAZY:
        module, attr = _LAZY[name]
        mod = import_module(f".{module}", __name__)
        value = mod if attr is None else getattr(mod, attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'crackvision' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
