"""Python values -> wire Values for deltas (no server needed)."""
import json
import math

import numpy as np
import pytest

from relit import relit_pb2 as pb
import relit
from relit.values import CLEAR, to_fields, to_value


def kind(v: pb.Value) -> str:
    return v.WhichOneof("kind")


def test_scalars_map_to_their_kinds():
    assert kind(to_value("mute", True)) == "flag" and to_value("mute", True).flag is True
    assert kind(to_value("solo", np.bool_(False))) == "flag"
    assert to_value("intensity", 3).number == 3.0 and kind(to_value("intensity", 3)) == "number"
    assert to_value("intensity", 2.5).number == 2.5
    assert to_value("intensity", np.float32(1.5)).number == 1.5
    assert kind(to_value("shadowmode", "map")) == "text" and to_value("shadowmode", "map").text == "map"


def test_sequences_of_two_or_three_numbers_are_vectors():
    assert list(to_value("position", [1, 2, 3]).vector.v) == [1.0, 2.0, 3.0]
    assert list(to_value("size", (1.2, 0.9)).vector.v) == [1.2, 0.9]
    assert list(to_value("color", np.array([1.0, 0.5, 0.25])).vector.v) == [1.0, 0.5, 0.25]


def test_id_fields_are_id_lists_whatever_their_length():
    assert list(to_value("include", [4, 5]).ids.ids) == [4, 5]
    assert kind(to_value("exclude", [1, 2, 3])) == "ids"
    assert kind(to_value("shadownoncasters", [])) == "ids"
    assert list(to_value("include", np.array([4], dtype=np.int64)).ids.ids) == [4]


def test_id_fields_take_object_names_beside_ids():
    v = to_value("shadownoncasters", [3, "crate*", 7, "stone_blob"]).ids
    assert list(v.ids) == [3, 7] and list(v.names) == ["crate*", "stone_blob"]


def test_nan_is_sent_and_left_to_the_server():
    # The server refuses it naming the light and the field, exactly as in a rig file.
    assert math.isnan(to_value("intensity", float("nan")).number)


@pytest.mark.parametrize(
    "field, value, says",
    [
        ("position", [1, 2, 3, 4], "2 or 3 numbers"),
        ("position", [1], "2 or 3 numbers"),
        ("color", [1, "a", 2], "2 or 3 numbers"),
        ("include", [1.5], "object id"),
        ("include", [-1], "object id"),
        ("include", [2**32], "object id"),
        ("include", 4, "list of object ids"),
        ("blockers", [1, 2, 3], "list of blocker dicts"),
        ("blockers", [{"center": [0, float("nan"), 0]}], "JSON"),
        ("shape", {"width": 1}, "object"),
        ("intensity", None, "NoneType"),
    ],
)
def test_values_the_client_cannot_send_are_refused_naming_the_field(field, value, says):
    with pytest.raises(ValueError) as e:
        to_value(field, value)
    assert repr(field) in str(e.value) and says in str(e.value)


def test_to_fields_converts_every_field_and_passes_values_through():
    v = pb.Value(number=1.0)
    out = to_fields({"intensity": 2, "mute": False, "raw": v})
    assert set(out) == {"intensity", "mute", "raw"}
    assert out["raw"] is v
    with pytest.raises(ValueError):
        to_fields({"": 1})


def test_clear_is_sent_as_the_clear_kind():
    v = to_value("cookie", relit.CLEAR)
    assert kind(v) == "clear"
    # One value: the package's and the module's are the same, and it survives a round trip.
    assert relit.CLEAR is CLEAR and repr(CLEAR) == "relit.CLEAR"
    assert kind(pb.Value.FromString(v.SerializeToString())) == "clear"
    assert kind(to_fields({"roundness": CLEAR, "intensity": 2})["roundness"]) == "clear"
    import copy
    import pickle

    assert copy.deepcopy(CLEAR) is CLEAR and pickle.loads(pickle.dumps(CLEAR)) is CLEAR


def test_empty_blockers_are_an_empty_vector_and_other_empty_lists_are_refused():
    v = to_value("blockers", [])
    assert kind(v) == "vector" and list(v.vector.v) == []
    assert kind(pb.Value.FromString(v.SerializeToString())) == "vector"
    with pytest.raises(ValueError) as e:
        to_value("position", [])
    assert "2 or 3 numbers" in str(e.value)


def test_blockers_are_sent_as_json_as_a_rig_file_holds_them():
    blockers = [{"name": "flag", "center": [0, 1.5, 2], "width": 0.3}, {"center": (1, 1, 1)}]
    v = to_value("blockers", blockers)
    assert kind(v) == "json"
    assert json.loads(v.json) == [{"name": "flag", "center": [0, 1.5, 2], "width": 0.3}, {"center": [1, 1, 1]}]
