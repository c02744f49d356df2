"""Loading photos: PNG, JPEG (EXIF orientation honoured), TIFF (8/16-bit), BMP.

Every loader returns a :class:`LoadedImage`: the grey intensities as a float32
``(H, W)`` array scaled to [0, 1], the region of interest (from an alpha channel)
and what was read. Failures are :class:`~crackvision.errors.InputFileError` with a
message that names the file and says what to do.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputFileError

__all__ = ["LoadedImage", "load_image", "as_grey", "MAX_PIXELS"]

#: Default limit on width × height, against decompression bombs (a few KB of PNG
#: can declare gigapixels). Pass ``max_pixels=`` to raise it.
MAX_PIXELS = 100_000_000


@dataclass(frozen=True)
class LoadedImage:
    """A photo ready for the pipeline.

    Attributes
    ----------
    grey : (H, W) float32
        Intensities in [0, 1] (luma for colour images).
    roi : (H, W) bool or None
        The region to analyse (alpha > 0), None when the whole frame counts.
    source : str
        File name, or ``"<array>"``.
    mode : str
        What was read, e.g. ``"L"``, ``"RGB"``, ``"RGBA"``, ``"I;16"``.
    full_size : (W, H) or None
        The size in the file when the JPEG was decoded at a reduced size.
    """

    grey: np.ndarray
    roi: np.ndarray | None
    source: str
    mode: str
    full_size: tuple[int, int] | None = None

    @property
    def file_size(self) -> tuple[int, int]:
        """(W, H) of the photo in its file (larger than the array when decoded reduced)."""
        if self.full_size is not None:
            return self.full_size
        return (self.grey.shape[1], self.grey.shape[0])

    @property
    def shape(self) -> tuple[int, int]:
        return self.grey.shape


def _check_pixels(h: int, w: int, max_pixels: int, source: str) -> None:
    if h * w > max_pixels:
        raise InputFileError(
            f"{source}: {w}x{h} = {w * h / 1e6:.0f} megapixels exceeds the limit of {max_pixels / 1e6:.0f} "
            "megapixels (a guard against decompression bombs); crop or downscale the image, "
            "or raise max_pixels"
        )
    if h < 8 or w < 8:
        raise InputFileError(f"{source}: image is only {w}x{h} pixels; it needs at least 8x8")


def as_grey(image, *, source: str = "<array>") -> LoadedImage:
    """Turn an array (grey, RGB or RGBA; uint8, uint16 or float) into a LoadedImage.

    Parameters
    ----------
    image : (H, W), (H, W, 3) or (H, W, 4) array_like
        Float images are taken to be in [0, 1].

    Examples
    --------
    >>> im = as_grey(np.full((10, 12), 255, np.uint8))
    >>> im.shape, float(im.grey.max())
    ((10, 12), 1.0)
    """
    a = np.asarray(image)
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (1, 2, 3, 4)):
        raise InputFileError(f"{source}: expected a grey, RGB or RGBA image, got an array of shape {a.shape}")
    if a.size == 0:
        raise InputFileError(f"{source}: the image is empty")
    if a.dtype == bool:
        a = a.astype(np.uint8) * 255
    if np.issubdtype(a.dtype, np.integer):
        top = float(np.iinfo(a.dtype).max) if np.issubdtype(a.dtype, np.unsignedinteger) else float(max(a.max(), 1))
        f = a.astype(np.float32) / np.float32(top)
    elif np.issubdtype(a.dtype, np.floating):
        if not np.isfinite(a).all():
            raise InputFileError(f"{source}: the image has NaN or infinite values")
        f = a.astype(np.float32)
        lo, hi = float(f.min()), float(f.max())
        if lo < 0 or hi > 1:  # floats outside [0, 1] (a float TIFF of raw counts): stretch to [0, 1]
            f = (f - np.float32(lo)) / np.float32(hi - lo) if hi > lo else np.zeros_like(f)
    else:
        raise InputFileError(f"{source}: unsupported pixel type {a.dtype}")
    roi = None
    mode = "L"
    if f.ndim == 3:
        c = f.shape[2]
        if c in (2, 4):
            alpha = f[..., -1]
            # a fully transparent image is an empty region, which the pipeline refuses with its own message
            roi = alpha > 0.5 * float(alpha.max()) if alpha.max() > 0 else np.zeros(alpha.shape, bool)
            if roi.all():
                roi = None
            f = f[..., :-1]
        mode = {1: "L", 2: "LA", 3: "RGB", 4: "RGBA"}[c]
        if f.shape[2] == 3:
            f = f[..., 0] * np.float32(0.299) + f[..., 1] * np.float32(0.587) + f[..., 2] * np.float32(0.114)
        else:
            f = f[..., 0]
    f = np.ascontiguousarray(f, dtype=np.float32)
    return LoadedImage(f, roi, source, mode)


def _load_tiff(path: str, max_pixels: int, reduce: int = 1) -> LoadedImage:
    import tifffile

    try:
        with tifffile.TiffFile(path) as tf:
            page = tf.pages[0]
            shape = page.shape
            h, w = (shape[0], shape[1]) if page.samplesperpixel == 1 or len(shape) == 3 and shape[2] <= 4 \
                else (shape[-2], shape[-1])
            _check_pixels(int(h), int(w), max_pixels, path)
            a = page.asarray()
            orientation = int(page.tags["Orientation"].value) if "Orientation" in page.tags else 1
    except InputFileError:
        raise
    except Exception as exc:  # tifffile raises many kinds
        # compressions tifffile needs imagecodecs for (LZW, Deflate, ...): OpenCV's libtiff reads them
        a = cv2.imread(path, cv2.IMREAD_UNCHANGED) if "imagecodecs" in str(exc) else None
        if a is None:
            raise InputFileError(f"{path}: cannot read this TIFF ({exc}); is the file complete?") from None
        if a.ndim == 3 and a.shape[2] in (3, 4):
            a = cv2.cvtColor(a, cv2.COLOR_BGR2RGB if a.shape[2] == 3 else cv2.COLOR_BGRA2RGBA)
        orientation = 1   # OpenCV has applied it
    if a.ndim == 3 and a.shape[0] <= 4 and a.shape[2] > 4:  # planar configuration
        a = np.moveaxis(a, 0, -1)
    a = _apply_orientation(a, orientation)
    full = (a.shape[1], a.shape[0])
    a = _block_mean(a, reduce)
    im = as_grey(a, source=path)
    return LoadedImage(im.grey, im.roi, path, f"TIFF {a.dtype}", full if a.shape[1] != full[0] else None)


def _block_mean(a: np.ndarray, reduce: int) -> np.ndarray:
    """`a` (H, W[, C]) averaged over `reduce` × `reduce` blocks (cv2.INTER_AREA), its type kept; itself for 1."""
    if reduce <= 1 or a.dtype not in (np.uint8, np.uint16, np.float32) or a.ndim == 3 and a.shape[2] > 4:
        return a
    h, w = a.shape[:2]
    return cv2.resize(np.ascontiguousarray(a), ((w + reduce - 1) // reduce, (h + reduce - 1) // reduce),
                      interpolation=cv2.INTER_AREA)


def _apply_orientation(a: np.ndarray, orientation: int) -> np.ndarray:
    """Apply an EXIF/TIFF orientation tag (1..8) to an (H, W[, C]) array."""
    if orientation == 2:
        return a[:, ::-1]
    if orientation == 3:
        return a[::-1, ::-1]
    if orientation == 4:
        return a[::-1]
    if orientation == 5:
        return np.swapaxes(a, 0, 1)
    if orientation == 6:
        return np.swapaxes(a, 0, 1)[:, ::-1]
    if orientation == 7:
        return np.swapaxes(a, 0, 1)[::-1, ::-1]
    if orientation == 8:
        return np.swapaxes(a, 0, 1)[::-1]
    return a


# PNG modes that OpenCV decodes as Pillow does (about twice as fast on large photos); palette
# and other modes go through Pillow
CV2_PNG_MODES = ("L", "LA", "RGB", "RGBA", "I;16", "I;16B")


class _Decoded(Exception):
    """Raised inside the Pillow block once OpenCV has decoded the PNG (leaves the block, keeps the array)."""


def _png_with_cv2(path: str, mode: str) -> np.ndarray | None:
    """The PNG's pixels in Pillow's channel order (grey, RGB, RGBA; 16 bits kept); None if OpenCV cannot."""
    a = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if a is None:
        return None
    if a.ndim == 3 and a.shape[2] == 3:
        a = cv2.cvtColor(a, cv2.COLOR_BGR2RGB)
    elif a.ndim == 3 and a.shape[2] == 4:
        a = cv2.cvtColor(a, cv2.COLOR_BGRA2RGBA)
    want = {"L": 2, "I;16": 2, "I;16B": 2, "LA": 3, "RGB": 3, "RGBA": 3}[mode]
    if a.ndim != want:   # OpenCV expanded grey + alpha to BGRA, or similar: let Pillow decode it
        return None
    return a


def _png_chunks_after_pixels(path: str) -> bool:
    """Whether a PNG file has chunks other than pixel data (IDAT) and its end (IEND) after its first IDAT.

    Pillow reads the chunks before the pixels when it opens a PNG; EXIF or XMP placed after
    them (allowed by the PNG specification) is read only by decoding the whole image. The chunk
    headers are read here, skipping their data: a few milliseconds for a 12 MP photo.
    """
    with open(path, "rb") as fh:
        fh.seek(8)
        seen_pixels = False
        while True:
            head = fh.read(8)
            if len(head) < 8:
                return seen_pixels   # truncated: the decoder reports it
            size, kind = int.from_bytes(head[:4], "big"), head[4:]
            if kind == b"IEND":
                return False
            if kind == b"IDAT":
                seen_pixels = True
            elif seen_pixels:
                return True
            fh.seek(size + 4, os.SEEK_CUR)


def _orientation(im, path: str) -> int:
    """The EXIF orientation (1..8; 1 when none) of the Pillow image `im` opened from `path`.

    A PNG whose metadata all precede its pixels is not decoded for it (Pillow's PNG
    ``getexif`` decodes the image to look past the pixels, which OpenCV then decodes again).
    """
    from PIL import Image

    if im.format == "PNG" and "exif" not in im.info and not _png_chunks_after_pixels(path):
        return Image.Image.getexif(im).get(0x0112, 1)   # the chunks Pillow read at opening hold all there is
    return im.getexif().get(0x0112, 1)


def load_image(source, *, max_pixels: int = MAX_PIXELS, reduce: int = 1) -> LoadedImage:
    """Read a photo from a path (or take an array) and return it as grey + ROI.

    Parameters
    ----------
    source : str, os.PathLike or array_like
        A PNG, JPEG, TIFF or BMP file, or an image array.
    max_pixels : int
        Refuse images with more pixels (checked from the header, before decoding).
    reduce : int
        Read the photo at 1/reduce of its size: JPEGs decoded so where the codec can
        (1, 2, 4, 8: libjpeg's DCT scaling), PNGs and TIFFs decoded in full and
        averaged over reduce × reduce blocks (``cv2.INTER_AREA``) before the
        conversion to grey; BMPs at full size. The caller rescales coordinates.

    Returns
    -------
    LoadedImage

    Raises
    ------
    InputFileError
        Missing, unreadable, not an image, truncated, too large.

    Examples
    --------
    >>> import tempfile, os, cv2
    >>> path = os.path.join(tempfile.mkdtemp(), "a.png")
    >>> _ = cv2.imwrite(path, np.zeros((20, 30), np.uint8))
    >>> load_image(path).shape
    (20, 30)
    """
    if not isinstance(source, (str, os.PathLike)):
        return as_grey(source)
    path = os.fspath(source)
    if not os.path.exists(path):
        raise InputFileError(f"{path}: no such file")
    if os.path.isdir(path):
        raise InputFileError(f"{path}: is a directory, not an image")
    if os.path.getsize(path) == 0:
        raise InputFileError(f"{path}: the file is empty (0 bytes)")
    with open(path, "rb") as fh:
        head = fh.read(8)
    if head[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        return _load_tiff(path, max_pixels, reduce)
    from PIL import Image, UnidentifiedImageError

    pillow_limit = Image.MAX_IMAGE_PIXELS
    try:
        # our own limit (checked from the header below) replaces Pillow's fixed one
        Image.MAX_IMAGE_PIXELS = max(int(max_pixels), 1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as im:
                w, h = im.size
                _check_pixels(h, w, max_pixels, path)
                fmt = im.format or "?"
                if fmt not in ("PNG", "JPEG", "BMP", "MPO", "TIFF"):
                    raise InputFileError(f"{path}: {fmt} images are not supported; use PNG, JPEG, TIFF or BMP")
                orientation = _orientation(im, path)
                if fmt == "PNG" and im.mode in CV2_PNG_MODES:
                    a = _png_with_cv2(path, im.mode)
                    if a is not None:
                        mode = im.mode
                        raise _Decoded
                if fmt in ("JPEG", "MPO") and reduce > 1:
                    im.draft("L" if im.mode in ("L", "RGB", "YCbCr", "CMYK") else None, (w // reduce, h // reduce))
                mode = im.mode
                im.load()
                if mode in ("P", "PA"):
                    im = im.convert("RGBA" if "transparency" in im.info or mode == "PA" else "RGB")
                elif mode == "CMYK":
                    im = im.convert("RGB")
                elif mode in ("I;16", "I;16B", "I;16L", "I"):
                    pass
                elif mode == "1":
                    im = im.convert("L")
                a = np.asarray(im)
                if mode in ("I;16B",):
                    a = a.astype(np.uint16)
    except _Decoded:
        pass
    except InputFileError:
        raise
    except UnidentifiedImageError:
        raise InputFileError(f"{path}: not an image file (PNG, JPEG, TIFF or BMP expected)") from None
    except Image.DecompressionBombError:
        raise InputFileError(
            f"{path}: the image declares more than {2 * max_pixels / 1e6:.0f} megapixels, which exceeds the limit "
            f"of {max_pixels / 1e6:.0f} megapixels (a guard against decompression bombs); crop or downscale the "
            "image, or raise --max-pixels") from None
    except (OSError, SyntaxError, ValueError) as exc:
        raise InputFileError(f"{path}: cannot decode the image ({exc}); the file may be truncated or corrupt") from None
    finally:
        Image.MAX_IMAGE_PIXELS = pillow_limit
    if mode == "I" and a.dtype != np.uint16:
        a = np.clip(a, 0, 65535).astype(np.uint16)
    if fmt == "PNG":
        a = _block_mean(a, reduce)
    a = _apply_orientation(a, int(orientation))
    out = as_grey(a, source=path)
    full = None
    if (a.shape[1], a.shape[0]) not in ((w, h), (h, w)):
        full = (w, h) if int(orientation) < 5 else (h, w)
    return LoadedImage(out.grey, out.roi, path, mode, full)
