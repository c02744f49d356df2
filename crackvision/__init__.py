"""crackvision: measure, simulate and compare polygonal crack mosaics.

The shared core is the :class:`~crackvision.mosaic.Mosaic` type and the metrics
of :mod:`crackvision.metrics`, used identically for photos and simulations.
"""

from .errors import CrackvisionError, MosaicError, NoInteriorCellsError, ParameterError, InputFileError
from .mosaic import Mosaic

__version__ = "0.1.0"

__all__ = [
    "Mosaic",
    "CrackvisionError",
    "MosaicError",
    "NoInteriorCellsError",
    "ParameterError",
    "InputFileError",
    "__version__",
]
