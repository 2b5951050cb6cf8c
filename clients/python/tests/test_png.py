"""The PNG encoder and decoder (no server needed)."""
import struct
import zlib

import numpy as np
import pytest

from relit.png import decode, decode_png, encode_png


def image(h: int = 7, w: int = 11, seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, size=(h, w, 4), dtype=np.uint8)


def test_encode_then_decode_gives_the_same_pixels():
    a = image()
    assert np.array_equal(decode_png(encode_png(a)), a)


def test_a_one_pixel_image_round_trips():
    a = np.array([[[1, 2, 3, 4]]], dtype=np.uint8)
    assert np.array_equal(decode_png(encode_png(a)), a)


def _paeth(a: int, b: int, c: int) -> int:
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    return a if pa <= pb and pa <= pc else (b if pb <= pc else c)


def _filtered_png(a: np.ndarray, kinds) -> bytes:
    """A PNG of ``a`` whose rows use the given filter types (the spec's filters, written out
    plainly as the reference the decoder's faster paths are checked against)."""
    h, w, _ = a.shape
    rows, prior = b"", [0] * (4 * w)
    for y in range(h):
        line, kind = a[y].reshape(-1).tolist(), kinds[y % len(kinds)]
        out = []
        for i, x in enumerate(line):
            left = line[i - 4] if i >= 4 else 0
            up, upleft = prior[i], (prior[i - 4] if i >= 4 else 0)
            pred = [0, left, up, (left + up) >> 1, _paeth(left, up, upleft)][kind]
            out.append((x - pred) & 0xFF)
        rows += bytes([kind] + out)
        prior = line

    def chunk(t: bytes, d: bytes) -> bytes:
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")


@pytest.mark.parametrize("kinds", [[0], [1], [2], [3], [4], [0, 1, 2, 3, 4]])
def test_every_filter_type_decodes(kinds):
    a = image(6, 9, seed=sum(kinds) + 3)
    assert np.array_equal(decode_png(_filtered_png(a, kinds)), a)


def _with_header(depth: int, colour: int, interlace: int = 0) -> bytes:
    png = bytearray(encode_png(image(2, 2)))
    # IHDR payload starts at 16: width, height, depth, colour, compression, filter, interlace.
    png[24], png[25], png[28] = depth, colour, interlace
    crc = zlib.crc32(bytes(png[12:29]))
    png[29:33] = struct.pack(">I", crc)
    return bytes(png)


@pytest.mark.parametrize(
    "data, says",
    [
        (b"GIF89a", "signature"),
        (_with_header(8, 2), "only 8-bit RGBA"),
        (_with_header(16, 6), "only 8-bit RGBA"),
        (_with_header(8, 6, interlace=1), "interlaced"),
    ],
)
def test_other_pngs_are_refused_with_the_reason(data, says):
    with pytest.raises(ValueError, match=says):
        decode_png(data)


def test_a_corrupt_chunk_is_refused():
    png = bytearray(encode_png(image()))
    png[40] ^= 0xFF  # inside IDAT
    with pytest.raises(ValueError, match="CRC"):
        decode_png(bytes(png))


def test_encode_refuses_arrays_that_are_not_rgba8():
    with pytest.raises(ValueError):
        encode_png(np.zeros((2, 2, 3), dtype=np.uint8))
    with pytest.raises(ValueError):
        encode_png(np.zeros((2, 2, 4), dtype=np.float32))


def test_decode_uses_pillow_when_installed_and_agrees_with_the_built_in_decoder():
    pytest.importorskip("PIL")
    import relit.png

    a = image(33, 57, seed=4)
    data = _filtered_png(a, [0, 1, 2, 3, 4])  # every filter type, Paeth included
    assert np.array_equal(decode(data), a)
    assert np.array_equal(decode(data), decode_png(data))
    # Pillow, not the built-in decoder, did it: the built-in one is not called.
    calls = []
    original = relit.png.decode_png
    relit.png.decode_png = lambda d: calls.append(d) or original(d)
    try:
        decode(data)
    finally:
        relit.png.decode_png = original
    assert calls == []
    with pytest.raises(ValueError):
        decode(data[:40])
