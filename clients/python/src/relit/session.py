"""A session: one cache, one rig, its edits and frames, on one connection."""
import json
import os
import threading
from typing import TYPE_CHECKING, Any, Iterator, Mapping, Optional, Tuple, Union

from . import relit_pb2 as pb
from .errors import RelitError
from .frame import Frame, PickResult, Placement, Region, frame_request
from .values import CLEAR, to_fields

if TYPE_CHECKING:
    from .client import Client

RigLike = Union[Mapping[str, Any], str, "os.PathLike[str]"]

_UINT32_MAX = 0xFFFFFFFF


def _pixel(name: str, v: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v <= _UINT32_MAX:
        raise ValueError(f"{name} {v!r}: a pixel coordinate is an integer >= 0")
    return v


def rig_json(rig: RigLike) -> str:
    """The rig file text of ``rig``: a dict (written as JSON), a JSON string (sent as it is),
    or a path-like to a rig file on this machine (read here and sent as text)."""
    if isinstance(rig, Mapping):
        return json.dumps(rig)
    if isinstance(rig, os.PathLike):
        with open(rig, encoding="utf-8") as f:
            return f.read()
    if isinstance(rig, str):
        if not rig.lstrip().startswith("{"):
            raise ValueError(f"rig {rig[:40]!r}...: a str is rig JSON; pass a pathlib.Path to read a rig file")
        return rig
    raise ValueError(f"rig: expected a dict, a JSON string or a path, got {type(rig).__name__}")


class Session:
    """A session on the server (make one with ``Client.open``).

    ``id`` is the server's session id; ``width`` x ``height`` the cache's (full-frame) size;
    ``scene_hash`` identifies the baked scene. A context manager: leaving the ``with`` block
    closes the session. Edit methods return the edit id they used: a frame's
    ``last_edit_id`` says the newest edit it includes.
    """

    def __init__(self, client: "Client", opened: "pb.SessionOpened") -> None:
        self.client = client
        self.id: int = opened.session
        self.width: int = opened.width
        self.height: int = opened.height
        self.camera: str = opened.camera
        self.scene_hash: str = opened.scene_hash
        self._lock = threading.Lock()
        self._last_edit = 0
        self._subscribed = False
        #: Where the last place_highlight / place_shadow moved its light (None before one).
        self.placement: Optional[Placement] = None
        self._closed = False

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        try:
            self.close()
        except RelitError:
            if exc_type is None:
                raise  # otherwise the error that ended the block is the one to see

    def __repr__(self) -> str:
        return f"<relit.Session {self.id} {self.width}x{self.height}>"

    def close(self) -> None:
        """Closes the session on the server. Idempotent; a no-op once the connection is gone
        (the server ends a connection's sessions with it)."""
        if self._closed:
            return
        self._closed = True
        self._subscribed = False
        self.client._notify()
        if not self.client.closed:
            self.client.call("close_session", pb.CloseSession(session=self.id))

    # -- edit ids -----------------------------------------------------------------------------

    def _edit_id(self, given: Optional[int]) -> int:
        with self._lock:
            if given is None:
                self._last_edit += 1
                return self._last_edit
            if not isinstance(given, int) or isinstance(given, bool) or given < 0:
                raise ValueError(f"edit_id {given!r}: a non-negative integer")
            self._last_edit = max(self._last_edit, given)
            return given

    @property
    def last_edit_id(self) -> int:
        """The newest edit id this session has used."""
        with self._lock:
            return self._last_edit

    # -- the rig ------------------------------------------------------------------------------

    def set_rig(self, rig: RigLike) -> None:
        """Replaces the session's rig (docs/rig.md format): a dict, a JSON string, or a path to
        a rig file on this machine. Image paths inside it (cookies, environments) are resolved
        under the server's root. Raises RelitError ``BAD_RIG`` listing every problem."""
        self.client.call("set_rig", pb.SetRig(session=self.id, rig_json=rig_json(rig)))

    def edit(self, light: str, edit_id: Optional[int] = None, ack: bool = False, **fields: Any) -> int:
        """Changes the given fields of ``light`` (rig field names: ``intensity=30``,
        ``color=(1, 0.9, 0.8)``, ``include=[4]``, ``mute=True``) and returns the edit id.

        ``ack=False`` streams the delta (no reply; a refusal is raised by the next call that
        waits for a reply); ``ack=True`` waits for the server's Ack and raises its refusal
        (``BAD_RIG`` naming the light, field and reason). ValueError for a value the client
        cannot send (see ``relit.values.to_value``).
        """
        return self.edit_fields(light, fields, edit_id=edit_id, ack=ack)

    def edit_fields(self, light: str, fields: Mapping[str, Any], edit_id: Optional[int] = None, ack: bool = False) -> int:
        """``edit`` with the fields in a dict (for names that are not Python identifiers, or
        fields built at run time). Returns the edit id."""
        values = to_fields(fields)
        eid = self._edit_id(edit_id)
        delta = pb.LightDelta(session=self.id, light=light, edit_id=eid)
        for name, v in values.items():
            delta.fields[name].CopyFrom(v)
        if ack:
            self.client.call("light_delta", delta)
        else:
            self.client.send("light_delta", delta)
        return eid

    def add_light(self, light: Union[Mapping[str, Any], str], edit_id: Optional[int] = None) -> int:
        """Adds one light (a rig-format light object, as a dict or JSON text) at the end of the
        rig; waits for the Ack and returns the edit id. Raises RelitError ``BAD_RIG``."""
        text = light if isinstance(light, str) else json.dumps(light)
        eid = self._edit_id(edit_id)
        self.client.call("add_light", pb.AddLight(session=self.id, light_json=text, edit_id=eid))
        return eid

    def remove_light(self, name: str, edit_id: Optional[int] = None) -> int:
        """Removes the named light; waits for the Ack and returns the edit id."""
        eid = self._edit_id(edit_id)
        self.client.call("remove_light", pb.RemoveLight(session=self.id, light=name, edit_id=eid))
        return eid

    def set_params(self, light: str, edit_id: Optional[int] = None, ack: bool = False, **params: Any) -> int:
        """Sets parameters of the shader light ``light`` by name (``set_params("gobo", offset=0.2,
        tint=(1, 0.9, 0.8))``: the delta's ``params.NAME`` fields, docs/light-shaders.md); ``None``
        puts one back to its default. Checked by the server against the shader's declarations
        (``BAD_RIG`` naming the parameter). Returns the edit id."""
        fields = {f"params.{k}": (CLEAR if v is None else v) for k, v in params.items()}
        return self.edit_fields(light, fields, edit_id=edit_id, ack=ack)

    def load_shader(self, shader: str, edit_id: Optional[int] = None) -> "pb.ShaderLoaded":
        """Reads the light shader file ``shader`` (a path under the server's root, as the rig's
        lights name it) again and compiles it; every light using it takes the new shader and the
        frame is rendered (and pushed when subscribed). Returns the server's ``ShaderLoaded``
        (``lights`` that took it, the declared ``params``, ``compile_ms``). Raises RelitError
        ``BAD_RIG`` with the file and line of a compile error, a value the new declarations
        refuse, or a shader whose loops were stopped; the lights then keep their last working
        shader."""
        msg = pb.LoadShader(session=self.id, shader=shader, edit_id=self._edit_id(edit_id))
        return self.client.call("load_shader", msg)

    def mute(self, name: str, on: bool = True, ack: bool = True) -> int:
        """Mutes (``on=False``: unmutes) the named light. Returns the edit id."""
        return self.edit_fields(name, {"mute": bool(on)}, ack=ack)

    def solo(self, name: str, on: bool = True, ack: bool = True) -> int:
        """Solos (``on=False``: unsolos) the named light. Returns the edit id."""
        return self.edit_fields(name, {"solo": bool(on)}, ack=ack)

    # -- direct manipulation ------------------------------------------------------------------

    def place_highlight(self, light: str, x: int, y: int, edit_id: Optional[int] = None) -> int:
        """Moves ``light`` so its highlight falls on pixel (x, y) (full-frame pixels); waits for
        the reply and returns the edit id; ``placement`` then holds where the light went
        (light, position, aim). ``BAD_INPUT`` for a pixel with no surface."""
        msg = pb.PlaceHighlight(session=self.id, light=light, x=_pixel("x", x), y=_pixel("y", y))
        msg.edit_id = self._edit_id(edit_id)
        self._placed(self.client.call("place_highlight", msg))
        return msg.edit_id

    def _placed(self, reply) -> None:
        # The server answers with where the light went (LightPlaced); older servers with Ack.
        if isinstance(reply, pb.LightPlaced):
            self.placement = Placement(reply.light, tuple(reply.position.v), tuple(reply.aim.v))

    def get_rig(self) -> dict:
        """The session's rig as it is now (every edit so far, from any call: deltas, placing,
        added and removed lights), as a rig-file dict (docs/rig.md): what ``save_rig`` writes."""
        return json.loads(self.client.call("get_rig", pb.GetRig(session=self.id)).rig_json)

    def save_rig(self, path) -> None:
        """Writes ``get_rig()`` to ``path`` as a rig file."""
        with open(path, "w") as f:
            json.dump(self.get_rig(), f, indent=2)
            f.write("\n")

    def place_shadow(self, light: str, from_xy: Tuple[int, int], to_xy: Tuple[int, int], edit_id: Optional[int] = None) -> int:
        """Moves ``light`` so the shadow of the object under pixel ``from_xy`` falls on pixel
        ``to_xy``; waits for the Ack and returns the edit id."""
        (fx, fy), (tx, ty) = from_xy, to_xy
        msg = pb.PlaceShadow(
            session=self.id,
            light=light,
            from_x=_pixel("from x", fx),
            from_y=_pixel("from y", fy),
            to_x=_pixel("to x", tx),
            to_y=_pixel("to y", ty),
        )
        msg.edit_id = self._edit_id(edit_id)
        self._placed(self.client.call("place_shadow", msg))
        return msg.edit_id

    def pick(self, x: int, y: int) -> PickResult:
        """What is under pixel (x, y): the object (id and name) and the lights contributing there."""
        r = self.client.call("pick", pb.Pick(session=self.id, x=_pixel("x", x), y=_pixel("y", y)))
        return PickResult(r.object_id, r.brightest_light, list(r.lights), r.object_name)

    # -- frames -------------------------------------------------------------------------------

    def frame(
        self,
        format: str = "rgba8",
        region: Optional[Region] = None,
        scale: int = 1,
        exposure: float = 0.0,
        timeout: Optional[float] = None,
        light_aovs: bool = False,
    ) -> Frame:
        """Renders the session's current state (every edit sent so far) and returns the frame.

        ``format``: ``"rgba8"`` (sRGB bytes), ``"png"``, ``"exr"`` (an OpenEXR file, linear
        half) or ``"rgba16f"`` (linear half floats). ``region``: (x, y, width, height) in
        full-frame pixels; ``scale``: 2 for half size (box filtered), ...; ``exposure`` in
        stops. ``timeout`` (seconds) replaces the client's for this wait. ``light_aovs``
        (``"exr"``, whole frame): the file also holds each active light's layer, the rig's
        light groups and the emission (``<name>.R``, ``.G``, ``.B``).
        """
        req = frame_request(self.id, format, region, scale, exposure, light_aovs)
        kw = {} if timeout is None else {"timeout": timeout}
        return Frame(self.client.call("frame_request", req, **kw))

    def subscribe(
        self,
        format: str = "rgba8",
        region: Optional[Region] = None,
        scale: int = 1,
        exposure: float = 0.0,
        buffer: Optional[int] = 64,
        max_fps: int = 0,
    ) -> None:
        """Asks the server to push a frame (as ``frame`` would render it) after every rendered
        change, at most ``max_fps`` a second (0: the server's 120); read them with ``frames()``.
        The server renders the next pushed frame only once the last is written, so a slow
        reader never builds a backlog there. The client keeps up to ``buffer`` unread pushed
        frames (None: no limit), dropping the oldest beyond that (``dropped_frames`` counts):
        ``buffer=1`` keeps only the newest, for a viewer that wants the latest state rather than
        every frame. Subscribing again replaces the request. Raises RelitError ``BAD_INPUT``
        for a request the server cannot render (a region outside the frame, ...)."""
        if buffer is not None and buffer < 1:
            raise ValueError(f"buffer {buffer!r}: at least 1, or None for no limit")
        if not isinstance(max_fps, int) or isinstance(max_fps, bool) or not 0 <= max_fps <= 1000:
            raise ValueError(f"max_fps {max_fps!r}: a whole number from 0 (the server's default) to 1000")
        req = frame_request(self.id, format, region, scale, exposure)
        self.client._push_buffer(self.id, buffer)
        self.client.call("subscribe", pb.Subscribe(session=self.id, request=req, enabled=True, max_fps=max_fps))
        self._subscribed = True

    def unsubscribe(self) -> None:
        """Stops pushed frames. Frames already buffered stay readable through ``frames()``."""
        self.client.call("subscribe", pb.Subscribe(session=self.id, enabled=False))
        self._subscribed = False
        self.client._notify()

    @property
    def subscribed(self) -> bool:
        """Whether frames are being pushed to this session."""
        return self._subscribed

    @property
    def dropped_frames(self) -> int:
        """Pushed frames dropped because the buffer was full (see ``subscribe``)."""
        return self.client._pushed_dropped(self.id)

    def frames(self, timeout: Optional[float] = None) -> Iterator[Frame]:
        """The pushed frames, oldest first, as they arrive. Ends when ``timeout`` seconds pass
        with no frame (None: waits for ever), or when the session is not subscribed and no
        frames are buffered. Raises RelitError if the connection closes."""
        while True:
            f = self.client._next_pushed(self.id, timeout, lambda: self._subscribed)
            if f is None:
                return
            yield f

