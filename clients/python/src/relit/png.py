"""A small PNG encoder and decoder for 8-bit RGBA, non-interlaced: what the server sends
(the Rust ``png`` crate's RGBA8 output) and what ``Frame.save`` writes. Anything else is
refused with the reason; this is not a general PNG library. :func:`decode` uses Pillow when
it is installed (``pip install relit-client[png]``): the pure-Python decoder takes seconds on a
1080p PNG whose rows use the Paeth filter, Pillow a fraction of one.
"""
import io
import struct
import zlib
from typing import List

import numpy as np

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_RGBA = 6  # PNG colour type: truecolour with alpha


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def encode_png(rgba: np.ndarray, level: int = 6) -> bytes:
    """PNG bytes of an (H, W, 4) uint8 array (8-bit RGBA, filter 0 on every row, one IDAT)."""
    a = np.asarray(rgba)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 4:
        raise ValueError(f"encode_png takes an (H, W, 4) uint8 array, got {a.shape} {a.dtype}")
    h, w = a.shape[:2]
    if h == 0 or w == 0:
        raise ValueError(f"a PNG needs at least one pixel, got {w} x {h}")
    rows = np.empty((h, 1 + 4 * w), dtype=np.uint8)
    rows[:, 0] = 0  # filter type None
    rows[:, 1:] = np.ascontiguousarray(a).reshape(h, 4 * w)
    ihdr = struct.pack(">IIBBBBB", w, h, 8, _RGBA, 0, 0, 0)
    return _SIGNATURE + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(rows.tobytes(), level)) + _chunk(b"IEND", b"")


def _paeth(a: int, b: int, c: int) -> int:
    p = a + b - c
    pa, pb_, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb_ and pa <= pc:
        return a
    return b if pb_ <= pc else c


def _unfilter(raw: bytes, w: int, h: int) -> np.ndarray:
    bpp, stride = 4, 4 * w
    if len(raw) != h * (stride + 1):
        raise ValueError(f"PNG image data is {len(raw)} bytes, expected {h * (stride + 1)} for {w} x {h} RGBA8")
    rows = np.frombuffer(raw, dtype=np.uint8).reshape(h, stride + 1)
    out = np.zeros((h, stride), dtype=np.uint8)
    prior = np.zeros(stride, dtype=np.uint8)
    for y in range(h):
        kind, line = rows[y, 0], rows[y, 1:]
        if kind == 0:  # None
            cur = line.copy()
        elif kind == 1:  # Sub: a running sum per channel, modulo 256
            cur = np.cumsum(line.reshape(w, bpp), axis=0, dtype=np.uint8).reshape(stride)
        elif kind == 2:  # Up
            cur = line + prior
        elif kind in (3, 4):  # Average, Paeth: each byte depends on its left neighbour
            f: List[int] = line.tolist()
            up: List[int] = prior.tolist()
            r = [0] * stride
            for i in range(stride):
                left = r[i - bpp] if i >= bpp else 0
                if kind == 3:
                    pred = (left + up[i]) >> 1
                else:
                    pred = _paeth(left, up[i], up[i - bpp] if i >= bpp else 0)
                r[i] = (f[i] + pred) & 0xFF
            cur = np.array(r, dtype=np.uint8)
        else:
            raise ValueError(f"PNG row {y} has unknown filter type {kind}")
        out[y] = cur
        prior = cur
    return out.reshape(h, w, 4)


def decode_png(data: bytes) -> np.ndarray:
    """The (H, W, 4) uint8 array of an 8-bit RGBA, non-interlaced PNG; ValueError otherwise."""
    if not data.startswith(_SIGNATURE):
        raise ValueError("not a PNG file (bad signature)")
    pos, header, idat = len(_SIGNATURE), None, []
    while True:
        if pos + 8 > len(data):
            raise ValueError("PNG file truncated (no IEND chunk)")
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + n]
        crc = data[pos + 8 + n : pos + 12 + n]
        if len(body) != n or len(crc) != 4:
            raise ValueError(f"PNG chunk {kind!r} truncated")
        if struct.unpack(">I", crc)[0] != zlib.crc32(kind + body) & 0xFFFFFFFF:
            raise ValueError(f"PNG chunk {kind!r}: CRC mismatch")
        pos += 12 + n
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        elif kind[0] & 0x20 == 0:  # an unknown critical chunk (e.g. PLTE for our purposes)
            raise ValueError(f"PNG chunk {kind!r} is not supported (8-bit RGBA only)")
    if header is None:
        raise ValueError("PNG file has no IHDR chunk")
    w, h, depth, colour, compression, filtering, interlace = header
    if (depth, colour) != (8, _RGBA):
        raise ValueError(f"PNG is bit depth {depth}, colour type {colour}: only 8-bit RGBA (colour type 6) is decoded")
    if interlace != 0:
        raise ValueError("interlaced PNGs are not decoded (the server never sends them)")
    if compression != 0 or filtering != 0:
        raise ValueError(f"PNG compression method {compression} / filter method {filtering} is not standard")
    try:
        raw = zlib.decompress(b"".join(idat))
    except zlib.error as e:
        raise ValueError(f"PNG image data does not inflate: {e}") from None
    return _unfilter(raw, w, h)


def decode(data: bytes) -> np.ndarray:
    """The (H, W, 4) uint8 RGBA array of a PNG: Pillow's decoder when Pillow is installed (any
    PNG it reads, converted to RGBA), else :func:`decode_png`."""
    try:
        from PIL import Image
    except ImportError:
        return decode_png(data)
    try:
        with Image.open(io.BytesIO(data)) as im:
            if im.format != "PNG":
                raise ValueError(f"not a PNG file ({im.format})")
            return np.array(im.convert("RGBA"), dtype=np.uint8)
    except (OSError, SyntaxError) as e:  # what Pillow raises for damaged files
        raise ValueError(f"not a readable PNG file ({e})") from e
