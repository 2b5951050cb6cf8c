"""Frames as the client hands them out: metadata, the raw pixel bytes, and numpy views."""
import os
from typing import Dict, List, NamedTuple, Optional, Tuple, Union

import numpy as np

from . import relit_pb2 as pb
from . import png
from .png import encode_png

#: PixelFormat wire values by client name. RGBA16F (3) is numbered here as well as in the
#: schema, so the client can ask for it while the generated module predates it.
FORMATS: Dict[str, int] = {"rgba8": 0, "png": 1, "exr": 2, "rgba16f": 3}
_ALIASES = {"exr_half": "exr", "rgba16": "rgba16f"}
_NAMES = {v: k for k, v in FORMATS.items()}

Region = Tuple[int, int, int, int]


def format_number(name: str) -> int:
    """The PixelFormat value of a format name (``"rgba8"``, ``"png"``, ``"exr"``, ``"rgba16f"``)."""
    key = _ALIASES.get(name.lower(), name.lower()) if isinstance(name, str) else name
    if key not in FORMATS:
        raise ValueError(f"unknown frame format {name!r}: use one of {', '.join(FORMATS)}")
    return FORMATS[key]


def format_name(number: int) -> str:
    """The client name of a PixelFormat value (unknown values read ``"format_<n>"``)."""
    return _NAMES.get(number, f"format_{number}")


def frame_request(
    session: int, format: str, region: Optional[Region], scale: int, exposure: float, light_aovs: bool = False
) -> "pb.FrameRequest":
    """The FrameRequest for these arguments; ValueError for ones that cannot be sent."""
    req = pb.FrameRequest(session=session, format=format_number(format), exposure=float(exposure))
    if light_aovs:
        if format_number(format) != FORMATS["exr"] or scale != 1 or region is not None:
            raise ValueError("light_aovs: the layers come in 'exr' frames of the whole image (no region, scale 1)")
        req.light_aovs = True
    if not isinstance(scale, int) or isinstance(scale, bool) or scale < 1:
        raise ValueError(f"scale {scale!r}: a positive integer (1 = full size, 2 = half, ...)")
    if scale > 1:
        req.scale = scale
    if region is not None:
        try:
            x, y, w, h = (int(c) for c in region)
        except (TypeError, ValueError):
            raise ValueError(f"region {region!r}: (x, y, width, height) in full-frame pixels") from None
        if min(x, y) < 0 or min(w, h) <= 0:
            raise ValueError(f"region {region!r}: x, y >= 0 and width, height > 0")
        req.region.CopyFrom(pb.Region(x=x, y=y, width=w, height=h))
    return req


class ShadowInfo(NamedTuple):
    """One light's shadow in a frame: ``state`` is ``"SHADOW_EXACT"``, ``"SHADOW_REFINING"``, ..."""

    light: str
    state: str
    samples: int
    target: int


class Frame:
    """A rendered frame.

    ``width`` and ``height`` are the delivered image's (a region or a scale makes them smaller
    than the session's). ``format`` is ``"rgba8"``, ``"png"``, ``"exr"`` or ``"rgba16f"``;
    ``data`` the raw bytes (for ``"png"`` and ``"exr"`` a whole file). ``last_edit_id`` is the
    newest edit the frame includes; ``lights_dispatched`` how many light kernels ran for it.
    """

    def __init__(self, msg: "pb.Frame") -> None:
        self.session: int = msg.session
        self.width: int = msg.width
        self.height: int = msg.height
        self.format: str = format_name(msg.format)
        self.data: bytes = msg.pixels
        self.last_edit_id: int = msg.last_edit_id
        t = msg.timings
        self.timings: Dict[str, float] = {
            "lights_ms": t.lights_ms,
            "reduce_ms": t.reduce_ms,
            "encode_ms": t.encode_ms,
            "total_ms": t.total_ms,
        }
        self.shadows: List[ShadowInfo] = [ShadowInfo(s.light, _shadow_state(s.state), s.samples, s.target) for s in msg.shadows]
        self.settled: bool = msg.settled
        self.lights_dispatched: int = msg.lights_dispatched
        #: Device memory the session's buffers hold (its cache, lights and sums), in bytes.
        self.device_bytes: int = msg.device_bytes
        #: What the frame budget reduced: ``(light name, factor)`` when that light was shaded at
        #: 1/factor of the width and height and upsampled, else None (a settled frame never is).
        self.reduced: Optional[Tuple[str, int]] = (msg.reduced_light, msg.reduced_factor) if msg.reduced_factor > 1 else None

    def __repr__(self) -> str:
        return (
            f"Frame({self.width}x{self.height} {self.format}, last_edit_id={self.last_edit_id}, "
            f"lights_dispatched={self.lights_dispatched}, settled={self.settled})"
        )

    @property
    def array(self) -> np.ndarray:
        """The pixels as an (H, W, 4) array: uint8 sRGB for rgba8 and png (decoded), float16
        linear for rgba16f. EXR frames are files, not arrays: ``save`` them (ValueError)."""
        if self.format == "rgba8":
            return self._raw(np.uint8, 1)
        if self.format == "rgba16f":
            return self._raw(np.dtype("<f2"), 2)
        if self.format == "png":
            a = png.decode(self.data)
            if a.shape[:2] != (self.height, self.width):
                raise ValueError(f"the PNG is {a.shape[1]} x {a.shape[0]}, the frame says {self.width} x {self.height}")
            return a
        if self.format == "exr":
            raise ValueError("an EXR frame's data is an OpenEXR file: write it with save(path) and read it with an EXR library")
        raise ValueError(f"no array view of frame format {self.format!r}")

    def _raw(self, dtype: "np.dtype", size: int) -> np.ndarray:
        want = self.width * self.height * 4 * size
        if len(self.data) != want:
            raise ValueError(f"a {self.width} x {self.height} {self.format} frame is {want} bytes, got {len(self.data)}")
        return np.frombuffer(self.data, dtype=dtype).reshape(self.height, self.width, 4)

    def save(self, path: Union[str, "os.PathLike[str]"]) -> None:
        """Writes the frame to ``path``: a PNG for rgba8 and png frames, the OpenEXR file as
        sent for exr frames. rgba16f frames have no file format here (ValueError): use
        ``numpy.save(path, frame.array)``."""
        if self.format == "png":
            data = self.data
        elif self.format == "rgba8":
            data = encode_png(self.array)
        elif self.format == "exr":
            data = self.data
        else:
            raise ValueError(f"cannot save a {self.format} frame: use numpy.save(path, frame.array)")
        with open(path, "wb") as f:
            f.write(data)


class Placement(NamedTuple):
    """Where ``place_highlight`` / ``place_shadow`` moved a light: its world position and aim."""

    light: str
    position: Tuple[float, ...]
    aim: Tuple[float, ...]


class PickResult(NamedTuple):
    """What is under a pixel: ``object_id`` (0: no surface), the light contributing most there,
    every contributing light, brightest first, and the object's name in the cache ("" when the
    cache names none)."""

    object_id: int
    brightest_light: str
    lights: List[str]
    object_name: str = ""


def _shadow_state(n: int) -> str:
    try:
        return pb.ShadowState.Name(n)
    except ValueError:
        return f"SHADOW_{n}"
