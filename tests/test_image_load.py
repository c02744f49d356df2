"""Loading photos: formats, orientation, bit depth, alpha as ROI, and the errors for bad files."""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np
import pytest
from PIL import Image, ImageOps

from crackvision.errors import InputFileError
from crackvision.image import extract_mosaic, load_image
from crackvision.image.load import as_grey
from crackvision.render import render_mosaic
from crackvision.synth import hexagon_lattice


@pytest.fixture(scope="module")
def scene():
    img, truth = render_mosaic(hexagon_lattice(domain=(0, 0, 240, 200), side=20.0, rotation=5), crack_width=3, rng=0)
    return img, truth


def test_png_jpeg_bmp_tiff_agree(tmp_path, scene):
    import tifffile

    img, _ = scene
    paths = {}
    for ext in ("png", "bmp", "jpg"):
        paths[ext] = tmp_path / f"a.{ext}"
        cv2.imwrite(str(paths[ext]), img)
    paths["tif8"] = tmp_path / "a8.tif"
    tifffile.imwrite(paths["tif8"], img)
    paths["tif16"] = tmp_path / "a16.tif"
    tifffile.imwrite(paths["tif16"], img.astype(np.uint16) * 257)
    ref = img.astype(np.float32) / 255
    for k, p in paths.items():
        g = load_image(p).grey
        assert g.shape == img.shape
        tol = 0.05 if k == "jpg" else 1e-6
        assert np.abs(g - ref).mean() <= tol, k


def test_rgb_is_converted_to_luma(tmp_path, scene):
    img, _ = scene
    rgb = np.dstack([img, img, img])
    p = tmp_path / "rgb.png"
    cv2.imwrite(str(p), rgb)
    assert np.allclose(load_image(p).grey, img / 255.0, atol=1e-5)


def test_jpeg_exif_orientation_is_honoured(tmp_path):
    a = np.zeros((40, 80), np.uint8)
    a[:10, :20] = 255  # a bright block at the top left
    im = Image.fromarray(a)
    exif = Image.Exif()
    exif[0x0112] = 6  # rotate 90 degrees clockwise to display
    p = tmp_path / "o.jpg"
    im.save(p, exif=exif.tobytes(), quality=95)
    expected = np.asarray(ImageOps.exif_transpose(Image.open(p)).convert("L"), dtype=np.float32) / 255
    got = load_image(p).grey
    assert got.shape == (80, 40)
    assert np.abs(got - expected).max() < 0.02



def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


@pytest.mark.parametrize("where", ["before the pixels", "after the pixels", "XMP after the pixels", "none"])
def test_png_orientation_is_honoured_wherever_its_chunk_is(tmp_path, where):
    """PNG allows EXIF (eXIf) and XMP (iTXt) before or after the image data: either way the photo is turned."""
    a = np.zeros((40, 80), np.uint8)
    a[:10, :20] = 255   # a bright block at the top left
    exif = Image.Exif()
    exif[0x0112] = 6    # rotate 90 degrees clockwise to display
    p = tmp_path / "o.png"
    if where == "before the pixels":
        Image.fromarray(a).save(p, exif=exif.tobytes())
        assert p.read_bytes().index(b"eXIf") < p.read_bytes().index(b"IDAT")
    else:
        Image.fromarray(a).save(p)
        raw = p.read_bytes()
        end = raw.index(b"IEND") - 4
        late = {"after the pixels": _png_chunk(b"eXIf", exif.tobytes()[6:] if exif.tobytes().startswith(b"Exif")
                                               else exif.tobytes()),
                "XMP after the pixels": _png_chunk(b"iTXt", b"XML:com.adobe.xmp\x00\x00\x00\x00\x00"
                                                   b'<x:xmpmeta><rdf:Description tiff:Orientation="6"/>'
                                                   b"</x:xmpmeta>"),
                "none": b""}[where]
        p.write_bytes(raw[:end] + late + raw[end:])
    got = load_image(p).grey
    if where == "none":
        assert got.shape == (40, 80) and got[:10, :20].min() == 1.0
    else:
        assert got.shape == (80, 40)
        assert got[:20, -10:].min() == 1.0 and got[20:, :].max() == 0.0   # the block is at the top right


def test_alpha_channel_is_the_roi(tmp_path, scene):
    img, _ = scene
    alpha = np.zeros_like(img)
    alpha[20:180, 30:210] = 255
    p = tmp_path / "rgba.png"
    cv2.imwrite(str(p), np.dstack([img, img, img, alpha]))
    li = load_image(p)
    assert li.roi is not None and li.roi.sum() == 160 * 180
    m, info = extract_mosaic(p)
    assert info["roi"]
    # interior cells lie inside the region, clear of its edge
    c = m.cell_centroids[m.interior]
    assert (c[:, 0] > 30).all() and (c[:, 0] < 210).all() and (c[:, 1] > 20).all() and (c[:, 1] < 180).all()


def test_as_grey_does_not_modify_its_input(scene):
    img, _ = scene
    before = img.copy()
    as_grey(img)
    extract_mosaic(img)
    assert np.array_equal(img, before)


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(InputFileError, match="no such file"):
        load_image(tmp_path / "nope.png")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(InputFileError, match="empty"):
        load_image(tmp_path / "empty.png")


def test_not_an_image_and_truncated(tmp_path, scene):
    img, _ = scene
    (tmp_path / "text.png").write_text("hello, I am not a picture\n")
    with pytest.raises(InputFileError, match="not an image"):
        load_image(tmp_path / "text.png")
    for ext in ("png", "jpg"):
        ok, buf = cv2.imencode(f".{ext}", img)
        (tmp_path / f"trunc.{ext}").write_bytes(buf.tobytes()[: len(buf) // 2])
        with pytest.raises(InputFileError, match="truncated|corrupt"):
            load_image(tmp_path / f"trunc.{ext}")


def huge_png(path, width=100_000, height=100_000):
    """A tiny PNG whose header declares a huge image (a decompression bomb)."""

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    idat = zlib.compress(b"\x00" * 64)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b""))
    return path


def test_pixel_limit_is_checked_before_decoding(tmp_path, scene):
    with pytest.raises(InputFileError, match="exceeds the limit"):
        load_image(huge_png(tmp_path / "bomb.png"))
    img, _ = scene
    p = tmp_path / "small.png"
    cv2.imwrite(str(p), img)
    with pytest.raises(InputFileError, match="exceeds the limit"):
        load_image(p, max_pixels=1000)


def test_float_images_are_scaled_to_unit_range():
    from crackvision.image.load import as_grey

    raw = np.linspace(0, 4000, 400, dtype=np.float32).reshape(20, 20)  # a float TIFF of raw counts
    grey = as_grey(raw).grey
    assert grey.min() == 0.0 and grey.max() == 1.0
    unit = as_grey(raw / 4000).grey  # already in [0, 1]: unchanged
    np.testing.assert_allclose(unit, raw / 4000, rtol=1e-6)


def test_lzw_tiff_is_read_without_imagecodecs(tmp_path):
    """OpenCV writes LZW-compressed TIFFs, which tifffile alone cannot decode: they still load, pixel for pixel."""
    rng = np.random.default_rng(0)
    grey = (rng.random((40, 50)) * 255).astype(np.uint8)
    path = tmp_path / "lzw.tif"
    cv2.imwrite(str(path), grey)
    im = load_image(path)
    assert im.grey.shape == (40, 50)
    back = np.round(im.grey * 255) if im.grey.max() <= 1.0 else im.grey
    assert np.array_equal(back.astype(np.uint8), grey)


@pytest.mark.parametrize("ext", ["png", "tif"])
def test_png_and_tiff_read_at_half_size_are_the_means_of_2x2_blocks(tmp_path, ext):
    import tifffile

    a = np.random.default_rng(3).integers(0, 256, (40, 62), dtype=np.uint8)
    p = tmp_path / f"r.{ext}"
    if ext == "png":
        cv2.imwrite(str(p), a)
    else:
        tifffile.imwrite(p, a)
    im = load_image(p, reduce=2)
    blocks = a.reshape(20, 2, 31, 2).mean(axis=(1, 3)) / 255.0
    assert im.grey.shape == (20, 31) and im.file_size == (62, 40)
    assert np.abs(im.grey - blocks).max() <= 0.5 / 255 + 1e-6   # the mean rounded to 8 bits
    assert load_image(p).full_size is None
