"""crackvision: measure, simulate and compare polygonal crack mosaics.

The shared core is the :class:`~crackvision.mosaic.Mosaic` type and the metrics
of :mod:`crackvision.metrics`, used identically for photos and simulations.

The public API, small on purpose:

- :class:`Mosaic` and :mod:`crackvision.synth` (exact test mosaics);
- :func:`compute_metrics` (everything of ``docs/metrics.md`` for one mosaic);
- :func:`measure` (a photo or a GeoJSON of cells → mosaic and metrics);
- :func:`compare` (photos, mosaics and simulation runs, pairwise);
- :func:`read_mosaic`, :func:`write_mosaic` (GeoJSON, JSON, npz);
- :mod:`crackvision.graphs` (a mosaic as networkx graphs; :meth:`Mosaic.to_networkx`);
- the simulator is the separate package :mod:`sim`.

Examples
--------
>>> import crackvision as cv
>>> m = cv.synth.hexagon_lattice(8, 8)
>>> r = cv.compute_metrics(m, n_boot=0)
>>> r.n, r.v
(3.0, 6.0)
"""

from .errors import CrackvisionError, InputFileError, MosaicError, NoInteriorCellsError, ParameterError
from .mosaic import Mosaic
from . import graphs, synth
from .io import read_mosaic, write_mosaic
from .metrics import compute_metrics

# The functions shadow their modules' names on the package; inside crackvision,
# import from the modules (`from .measure import measure`), never `from . import measure`.
from .measure import measure
from .compare import compare

__version__ = "0.1.0"

__all__ = [
    "Mosaic",
    "compute_metrics",
    "measure",
    "compare",
    "read_mosaic",
    "write_mosaic",
    "synth",
    "graphs",
    "CrackvisionError",
    "MosaicError",
    "NoInteriorCellsError",
    "ParameterError",
    "InputFileError",
    "__version__",
]
