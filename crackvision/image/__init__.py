"""The image pipeline: photos of crack patterns → :class:`~crackvision.mosaic.Mosaic`.

Stages, one module each: :mod:`~crackvision.image.load` (files → grey + ROI),
:mod:`~crackvision.image.mask` (polarity, flattening, threshold, specks),
:mod:`~crackvision.image.ridge` (ridge response and line evidence),
:mod:`~crackvision.image.gaps` (dead ends joined along minimum-cost paths),
:mod:`~crackvision.image.skeleton` (cells and the medial-axis boundaries between
them), :mod:`~crackvision.image.packing` (scenes of walled cells: comb, foam),
:mod:`~crackvision.image.junctions` (junction nodes and cell rings),
:mod:`~crackvision.image.refine` (sub-pixel node refinement),
:mod:`~crackvision.image.repair` (rings made valid after refinement),
:mod:`~crackvision.image.graph` (those three assembled into the Mosaic),
:mod:`~crackvision.image.network` (traced cracks, widths, generations),
:mod:`~crackvision.image.confidence` (how far a photo is understood), and
:mod:`~crackvision.image.pipeline`, whose :func:`extract_mosaic` runs them all.
"""

from .load import MAX_PIXELS, LoadedImage, load_image
from .pipeline import PRESETS, extract_mosaic

__all__ = ["extract_mosaic", "load_image", "LoadedImage", "PRESETS", "MAX_PIXELS"]
