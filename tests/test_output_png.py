"""PNGs are written with no row filter at zlib level 3 (output.PNG_ATTRIBUTES): the setting reaches
the file (every row's filter byte is 0, read from the decompressed IDAT stream here with zlib, not
through OpenImageIO), and the decoded pixels are the ones OpenImageIO's default settings store and
this file's own float64 sRGB formula gives, for gray and RGB images with special values."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from epr import output


def srgb8(x):
    with np.errstate(invalid="ignore"):
        x = np.minimum(np.maximum(np.where(np.isnan(x), 0.0, np.asarray(x, np.float64)), 0.0), 1.0)
        s = np.where(x <= 0.0031308, x * 12.92, 1.055 * x ** (1.0 / 2.4) - 0.055)
    return np.floor(s * 255.0 + 0.5).astype(np.uint8)


def image(h=45, w=70, c=3, seed=0):
    """Flat areas, gradients, noise and special values, like a frame's sky, walls and edges."""
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w, c), np.float32)
    img[:, :, 0] = np.linspace(0, 1.1, w)[None, :]
    img[:, :, 1] = np.linspace(-0.1, 1, h)[:, None]
    img[: h // 2, w // 2:, :] = 0.25
    img[h // 2:, w // 2:, :] = rng.random((h - h // 2, w - w // 2, c), dtype=np.float32)
    img[0, :4, 0] = [np.nan, np.inf, -np.inf, -0.0]
    return img


def decode(path):
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    spec = inp.spec()
    px = inp.read_image(0, 0, 0, spec.nchannels, oiio.UINT8)
    inp.close()
    return px


def png_rows(path):
    """(IHDR fields, the decompressed image stream) of a non-interlaced 8-bit PNG."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, ihdr = 8, b"", None
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    return ihdr, zlib.decompress(idat), idat[:2]


@pytest.mark.parametrize("c", [1, 3])
def test_png_rows_are_unfiltered_and_pixels_exact(tmp_path, c):
    # (RGBA is left out: OpenImageIO un-premultiplies colors by alpha when it writes a PNG)
    img = image(c=3)[:, :, :c]
    path = tmp_path / "f.png"
    output.write_image(path, img)
    (w, h, depth, color, _, _, interlace), raw, zheader = png_rows(path)
    # the zlib header's FLEVEL (RFC 1950): 1 for the fast levels 2-5 (2 is level 6, 0 levels 0-1)
    assert zheader[1] >> 6 == 1 and output.PNG_ATTRIBUTES["png:compressionLevel"] == 3
    assert (w, h, depth, interlace) == (img.shape[1], img.shape[0], 8, 0)
    rows = np.frombuffer(raw, np.uint8).reshape(h, 1 + w * c)
    assert np.all(rows[:, 0] == 0), "a row was filtered"  # filter type 0: the row's bytes as they are
    want = srgb8(img)
    # unfiltered rows are the pixels themselves, and OpenImageIO decodes the same
    np.testing.assert_array_equal(rows[:, 1:].reshape(h, w, c), want)
    np.testing.assert_array_equal(decode(path), want)


def test_same_pixels_as_openimageios_default_settings(tmp_path):
    import OpenImageIO as oiio
    img = image(h=96, w=128, seed=5)
    ours = tmp_path / "ours.png"
    output.write_image(ours, img)
    px = output.to_srgb8(img)
    spec = oiio.ImageSpec(img.shape[1], img.shape[0], 3, oiio.UINT8)
    spec.attribute("oiio:ColorSpace", "sRGB")
    theirs = tmp_path / "default.png"
    output._write_image_file(oiio, str(theirs), spec, px)
    assert ours.read_bytes() != theirs.read_bytes()  # another encoding ...
    np.testing.assert_array_equal(decode(ours), decode(theirs))  # ... of the same pixels
    _, raw, zheader = png_rows(theirs)
    assert zheader[1] >> 6 == 2  # OpenImageIO's default: zlib's level 6
    assert np.any(np.frombuffer(raw, np.uint8).reshape(96, -1)[:, 0] != 0)  # the default filters rows


def test_other_formats_do_not_take_png_attributes(tmp_path):
    img = image()
    output.write_image(tmp_path / "f.tif", img)
    np.testing.assert_array_equal(decode(tmp_path / "f.tif"), srgb8(img))
