"""Python values -> ``relit.v1.Value`` for light deltas (docs/rig.md names the fields).

The client refuses only what it cannot put on the wire (a dict, None, a vector of the wrong
length, an id that is neither a uint32 nor a name); whether a value is in range, or is finite, is the server's
call, so that a refusal reads the same as it would for a rig file.

``CLEAR`` as a value clears the field: it goes back to what a rig file that leaves it out gives
(docs/rig.md, "Deltas"). ``"blockers": []`` switches blockers off.
"""
import json
import numbers
from typing import Any, Dict, Mapping

import numpy as np

from . import relit_pb2 as pb

#: Fields whose value is a list of object ids (the cache's ``id`` channel) and object names or
#: globs (``"crate*"``: the cache's object names), sent as ``IdList``.
ID_FIELDS = frozenset({"include", "exclude", "shadownoncasters"})

_UINT32_MAX = 0xFFFFFFFF


class _Clear:
    """The type of :data:`CLEAR` (one instance: compare with ``is``)."""

    _instance = None

    def __new__(cls) -> "_Clear":
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "relit.CLEAR"

    def __reduce__(self) -> str:
        # Pickled and copied, it stays the one instance.
        return "CLEAR"


#: A delta value that clears the field: ``session.edit("key", cookie=relit.CLEAR)`` switches
#: the cookie off, ``roundness=relit.CLEAR`` makes it 1 again (the rig file's default). The
#: server refuses clearing a required field (``position``, ...), naming it.
CLEAR = _Clear()


_BOOLS = (bool, np.bool_)


def _is_number(x: Any) -> bool:
    # bool is an int subclass, but a flag is not a number on the wire.
    return isinstance(x, numbers.Real) and not isinstance(x, _BOOLS)


def _is_int(x: Any) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, _BOOLS)


def _is_sequence(x: Any) -> bool:
    if isinstance(x, (str, bytes, bytearray, Mapping)):
        return False
    try:
        iter(x)
        len(x)
    except TypeError:
        return False
    return True


def to_value(field: str, x: Any) -> "pb.Value":
    """The wire Value of rig field ``field`` set to ``x``.

    bool -> flag, int/float -> number, str -> text, a sequence of 2 or 3 numbers -> vector,
    a sequence of ints and names for ``include`` / ``exclude`` / ``shadownoncasters`` -> ids, ``[]`` for
    ``blockers`` -> an empty vector (blockers off), a list of blocker dicts for ``blockers`` ->
    json (as a rig file holds them; the server checks every field), :data:`CLEAR` -> clear; a
    ``relit_pb2.Value`` is passed through. Raises ValueError naming the field otherwise.
    """
    if isinstance(x, pb.Value):
        return x
    if x is CLEAR:
        return pb.Value(clear=pb.Clear())
    if isinstance(x, _BOOLS):
        return pb.Value(flag=bool(x))
    if field in ID_FIELDS:
        if not _is_sequence(x):
            raise ValueError(f"field {field!r}: expected a list of object ids, got {type(x).__name__}")
        ids, names = [], []
        for i in x:
            if isinstance(i, str):
                names.append(i)
            elif not _is_int(i) or not 0 <= int(i) <= _UINT32_MAX:
                raise ValueError(f"field {field!r}: {i!r} is neither an object id (an integer in 0 .. 2^32-1) nor a name")
            else:
                ids.append(int(i))
        return pb.Value(ids=pb.IdList(ids=ids, names=names))
    if _is_number(x):
        return pb.Value(number=float(x))
    if isinstance(x, str):
        return pb.Value(text=x)
    if _is_sequence(x):
        v = list(x)
        if field == "blockers" and not v:
            return pb.Value(vector=pb.Vector())
        if field == "blockers":
            if not all(isinstance(b, Mapping) for b in v):
                raise ValueError(f"field 'blockers': a list of blocker dicts (docs/rig.md, \"Blockers\"), got {x!r}")
            try:
                return pb.Value(json=json.dumps([dict(b) for b in v], allow_nan=False))
            except (TypeError, ValueError) as e:
                raise ValueError(f"field 'blockers': cannot be written as JSON: {e}") from None
        if len(v) not in (2, 3) or not all(_is_number(c) for c in v):
            raise ValueError(f"field {field!r}: a vector is 2 or 3 numbers, got {x!r}")
        return pb.Value(vector=pb.Vector(v=[float(c) for c in v]))
    if isinstance(x, Mapping):
        raise ValueError(f"field {field!r}: an object cannot be sent as a delta field (set the whole rig, or add the light again)")
    raise ValueError(f"field {field!r}: cannot send a {type(x).__name__} as a rig value")


def to_fields(fields: Mapping[str, Any]) -> Dict[str, "pb.Value"]:
    """``{field: Value}`` for a delta; ValueError names the first field that cannot be sent."""
    out: Dict[str, pb.Value] = {}
    for name, x in fields.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"field name {name!r}: rig field names are non-empty strings")
        out[name] = to_value(name, x)
    return out
