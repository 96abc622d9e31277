"""ros2lite.msgconv: type names, dict <-> message, YAML, interface definitions.

Pure conversions: the generated message modules are imported, no node is made.
"""
import array
import math

import numpy as np
import pytest

from msgfill import fill, interface_types, to_plain
from ros2lite import msgconv
from ros2lite.msgconv import ConversionError, InterfaceError


def roundtrip(cls, values):
    """dict -> message -> dict, and the same through YAML text."""
    msg = msgconv.dict_to_message(cls, values)
    plain = msgconv.message_to_dict(msg)
    text = msgconv.dump_yaml(plain)
    again = msgconv.message_to_dict(msgconv.dict_to_message(cls, msgconv.load_yaml(text)))
    assert again == plain
    return msg, plain


# ------------------------------------------------------------- type names

@pytest.mark.parametrize("name, kind, expected", [
    ("gaze_interfaces/msg/Belief", "msg", "gaze_interfaces/msg/Belief"),
    ("gaze_interfaces/Belief", "msg", "gaze_interfaces/msg/Belief"),
    ("gaze_interfaces.msg.Belief", "msg", "gaze_interfaces/msg/Belief"),
    ("geometry_msgs/Point", None, "geometry_msgs/msg/Point"),
    ("gaze_interfaces/srv/ResetTrial", "srv", "gaze_interfaces/srv/ResetTrial"),
    ("gaze_interfaces/ResetTrial", "srv", "gaze_interfaces/srv/ResetTrial"),
    ("std_srvs/Trigger", None, "std_srvs/srv/Trigger"),
    ("gaze_interfaces/srv/ResetTrial_Request", "msg", "gaze_interfaces/srv/ResetTrial_Request"),
])
def test_type_names_resolve_like_ros2(name, kind, expected):
    cls = msgconv.import_interface(name, kind)
    assert msgconv.type_name_of(cls) == expected


@pytest.mark.parametrize("name, kind, words", [
    ("gaze_interfaces/msg/Beleif", "msg", ["Beleif", "did you mean", "gaze_interfaces/msg/Belief"]),
    ("no_such_pkg/msg/X", "msg", ["no_such_pkg"]),
    ("gaze_interfaces/srv/ResetTrial", "msg", ["srv type, not a message"]),
    ("gaze_interfaces/msg/Score", "srv", ["message type, not a srv type"]),
    ("gaze_interfaces/srv/Scor", "srv", ["has no srv 'Scor'"]),
    ("gaze_interfaces/Score/extra/x", "msg", ["bad type name"]),
    ("gaze_interfaces/foo/Score", "msg", ["middle part"]),
    ("Score", "msg", ["bad type name"]),
])
def test_bad_type_names_say_why(name, kind, words):
    with pytest.raises(InterfaceError) as err:
        msgconv.import_interface(name, kind)
    for word in words:
        assert word in str(err.value)


# ------------------------------------------------------- round trips

def test_belief_round_trip_fixed_array_sequences_and_time():
    from gaze_interfaces.msg import Belief

    values = {"entity_id": 12, "kind": 1, "mean_x": 0.4, "mean_y": -0.125,
              "covariance": np.array([1e-4, 0.0, 0.0, 2e-4]),
              "effective_sample_size": 87.5,
              "last_seen": {"sec": 3, "nanosec": 250},
              "particles": [0.1, 0.2, 0.3, 0.4], "weights": array.array("d", [0.5, 0.5])}
    msg, plain = roundtrip(Belief, values)
    assert isinstance(msg.covariance, np.ndarray) and msg.covariance[3] == 2e-4
    assert plain == {"entity_id": 12, "kind": 1, "mean_x": 0.4, "mean_y": -0.125,
                     "covariance": [1e-4, 0.0, 0.0, 2e-4], "effective_sample_size": 87.5,
                     "last_seen": {"sec": 3, "nanosec": 250},
                     "particles": [0.1, 0.2, 0.3, 0.4], "weights": [0.5, 0.5]}
    assert all(type(v) is float for v in plain["covariance"])


def test_detections_round_trip_nested_messages_and_lists_of_them():
    from gaze_interfaces.msg import Detections

    values = {
        "header": {"stamp": {"sec": 5, "nanosec": 7}, "frame_id": "base"},
        "trial_id": 3, "at_fixation": True, "fixation_seq": 9,
        "oculomotor": {"joint_names": ["neck_pitch", "eyes_tilt"],
                       "joint_positions": [0.1, -0.2],
                       "camera_position": {"x": 0.0, "y": -0.03, "z": 0.5},
                       "optical_axis": {"x": 1.0, "y": 0.0, "z": -0.5}},
        "fixation_point": {"x": 0.35, "y": 0.0, "z": 0.0},
        "fov_horizontal": 0.96, "fov_vertical": 0.72,
        "detections": [
            {"entity_id": 1, "kind": 0, "position": {"x": 0.3, "y": 0.1, "z": 0.0},
             "cut_by_border": False, "pixel_count": 120, "pixel_u": 160.5, "pixel_v": 99.0},
            {"entity_id": 2, "kind": 1, "position": {"x": 0.4, "y": -0.2, "z": 0.0}},
        ]}
    msg, plain = roundtrip(Detections, values)
    assert msg.detections[1].position.y == -0.2 and msg.detections[1].pixel_count == 0
    assert plain["oculomotor"]["joint_names"] == ["neck_pitch", "eyes_tilt"]
    assert plain["detections"][0]["position"] == {"x": 0.3, "y": 0.1, "z": 0.0}
    assert plain["header"] == {"stamp": {"sec": 5, "nanosec": 7}, "frame_id": "base"}


def test_arm_status_round_trip_string_bool_uint_and_infinite_values():
    from gaze_interfaces.msg import ArmStatus

    names = ["moveToObject", "moveToTable", "moveToContainer", "graspObject", "releaseObject"]
    values = {"arm": "right", "state": "onTable/empty/objectsOnTable", "executing": True,
              "option_names": names, "option_values": [1.5, -math.inf, 0.0, "-inf", 2],
              "option_targets": [4, 0, 0, 4, 0],
              "option_admissible": [True, False, True, True, False],
              "q_values": np.linspace(0.0, 1.0, 5), "max_value": 1.5, "threshold": 0.02}
    msg, plain = roundtrip(ArmStatus, values)
    assert plain["option_values"] == [1.5, -math.inf, 0.0, -math.inf, 2.0]
    assert plain["option_admissible"] == [True, False, True, True, False]
    assert plain["option_targets"] == [4, 0, 0, 4, 0]
    assert "-.inf" in msgconv.dump_yaml(plain)


def test_reset_trial_request_round_trip():
    from gaze_interfaces.srv import ResetTrial

    by_name = msgconv.import_interface("gaze_interfaces/srv/ResetTrial_Request", "msg")
    assert by_name is ResetTrial.Request
    values = {"conditions": {"seed": 11, "threshold": 0.02, "noise_factor": 1.5,
                             "trial_length": 180, "initial_objects": 4, "strategy": "reward"}}
    msg, plain = roundtrip(ResetTrial.Request, values)
    assert msg.conditions.trial_length == 180.0 and msg.conditions.strategy == "reward"
    assert plain["conditions"]["trial_id"] == 0 and plain["conditions"]["seed"] == 11


def test_geometry_point_from_yaml_text_with_yaml_1_1_number_spellings():
    from geometry_msgs.msg import Point

    msg = msgconv.dict_to_message(Point, msgconv.load_yaml("{x: 1, y: 1e-3, z: -2.5}"))
    assert (msg.x, msg.y, msg.z) == (1.0, 0.001, -2.5)
    assert msgconv.message_to_dict(msg) == {"x": 1.0, "y": 0.001, "z": -2.5}
    assert msgconv.dump_yaml(msgconv.message_to_dict(msg)) == "x: 1.0\ny: 0.001\nz: -2.5\n"
    assert msgconv.message_to_dict(msgconv.dict_to_message(Point, {})) == {
        "x": 0.0, "y": 0.0, "z": 0.0}


def test_every_custom_type_survives_message_to_dict_and_back():
    msg_types, srv_types = interface_types()
    classes = msg_types + [s.Request for s in srv_types] + [s.Response for s in srv_types]
    for cls in classes:
        msg = fill(cls(), 5)
        plain = msgconv.message_to_dict(msg)
        assert plain == to_plain(msg), cls.__name__
        back = msgconv.dict_to_message(cls, msgconv.load_yaml(msgconv.dump_yaml(plain)))
        assert to_plain(back) == to_plain(msg), cls.__name__


def test_time_fields_take_seconds_now_and_header_auto():
    from gaze_interfaces.msg import Belief, Score

    msg = msgconv.dict_to_message(Belief, {"last_seen": 2.75})
    assert (msg.last_seen.sec, msg.last_seen.nanosec) == (2, 750_000_000)
    msg = msgconv.dict_to_message(Belief, {"last_seen": "now"}, now=lambda: (100, 5))
    assert (msg.last_seen.sec, msg.last_seen.nanosec) == (100, 5)
    score = msgconv.dict_to_message(Score, {"header": "auto"}, now=lambda: (7, 8))
    assert (score.header.stamp.sec, score.header.stamp.nanosec) == (7, 8)
    with pytest.raises(ConversionError, match="'now' is not available"):
        msgconv.dict_to_message(Belief, {"last_seen": "now"})


def test_truncation_and_field_filters_like_ros2_echo():
    from gaze_interfaces.msg import ArmStatus, Belief

    msg = msgconv.dict_to_message(Belief, {"particles": [float(i) for i in range(300)]})
    assert msgconv.message_to_dict(msg)["particles"] == [float(i) for i in range(300)]
    cut = msgconv.message_to_dict(msg, truncate_length=128)["particles"]
    assert len(cut) == 129 and cut[-1] == "..." and cut[127] == 127.0
    status = msgconv.dict_to_message(ArmStatus, {"arm": "x" * 200, "option_values": [1.0]})
    assert msgconv.message_to_dict(status, truncate_length=5)["arm"] == "xxxxx..."
    no_arr = msgconv.message_to_dict(status, no_arr=True)
    assert "option_values" not in no_arr and "arm" in no_arr
    no_str = msgconv.message_to_dict(status, no_str=True)
    assert "arm" not in no_str and "frame_id" not in no_str["header"]
    assert "option_names" in no_str     # a string array is an array, not a string field


# ------------------------------------------------------------------ errors

@pytest.mark.parametrize("values, words", [
    ({"entity_idx": 1}, ["unknown field 'entity_idx'", "did you mean 'entity_id'"]),
    ({"last_seen": {"secs": 1}}, ["unknown field 'last_seen.secs'", "builtin_interfaces/msg/Time"]),
    ({"entity_id": "seven"}, ["'entity_id'", "expected an integer", "'seven'"]),
    ({"entity_id": True}, ["'entity_id'", "expected an integer"]),
    ({"entity_id": 1.5}, ["'entity_id'", "expected an integer"]),
    ({"kind": 256}, ["'kind'", "uint8", "out of range [0, 255]"]),
    ({"entity_id": -1}, ["out of range"]),
    ({"mean_x": "left"}, ["'mean_x'", "expected a number"]),
    ({"mean_x": None}, ["'mean_x'", "null"]),
    ({"covariance": [1.0, 2.0]}, ["'covariance'", "exactly 4"]),
    ({"covariance": 1.0}, ["'covariance'", "expected a list"]),
    ({"particles": [0.1, "x"]}, ["'particles[1]'", "expected a number"]),
    ({"last_seen": [1, 2]}, ["'last_seen'", "mapping"]),
])
def test_wrong_values_name_the_field(values, words):
    from gaze_interfaces.msg import Belief

    with pytest.raises(ConversionError) as err:
        msgconv.dict_to_message(Belief, values)
    for word in words:
        assert word in str(err.value)


def test_wrong_values_in_nested_lists_and_strings():
    from gaze_interfaces.msg import ArmStatus, Detections
    from gaze_interfaces.srv import ResetTrial

    with pytest.raises(ConversionError, match=r"'detections\[1\]\.position\.q'"):
        msgconv.dict_to_message(Detections, {"detections": [{}, {"position": {"q": 1}}]})
    with pytest.raises(ConversionError, match=r"'arm'.*expected a string.*quote"):
        msgconv.dict_to_message(ArmStatus, {"arm": 5})
    with pytest.raises(ConversionError, match=r"'option_admissible\[0\]'.*true or false"):
        msgconv.dict_to_message(ArmStatus, {"option_admissible": [1]})
    with pytest.raises(ConversionError, match=r"unknown field 'conditions\.sede'.*'seed'"):
        msgconv.dict_to_message(ResetTrial.Request, {"conditions": {"sede": 3}})
    with pytest.raises(ConversionError, match="expected a mapping"):
        msgconv.dict_to_message(ResetTrial.Request, [1, 2])


@pytest.mark.parametrize("text, words", [
    ("{x: [1, 2", ["bad YAML"]),
    ("[1, 2]", ["bad YAML", "mapping"]),
    ("just words", ["bad YAML", "mapping"]),
])
def test_bad_yaml_is_a_conversion_error(text, words):
    with pytest.raises(ConversionError) as err:
        msgconv.load_yaml(text)
    for word in words:
        assert word in str(err.value)
    assert msgconv.load_yaml("") == {} and msgconv.load_yaml("  ") == {}


def test_field_type_parsing():
    ft = msgconv.parse_field_type("sequence<double, 5>")
    assert (ft.base, ft.container, ft.size) == ("double", "sequence", 5)
    ft = msgconv.parse_field_type("string<8>[3]")
    assert (ft.base, ft.container, ft.size, ft.string_bound) == ("string", "array", 3, 8)
    ft = msgconv.parse_field_type("sequence<geometry_msgs/Point>")
    assert (ft.base, ft.container, ft.size) == ("geometry_msgs/Point", "sequence", None)


# -------------------------------------------------- interface definitions

def test_interface_definition_expands_nested_types():
    text = msgconv.interface_definition("gaze_interfaces/msg/Belief")
    lines = text.splitlines()
    at = lines.index(next(line for line in lines if line.startswith("builtin_interfaces/Time")))
    assert lines[at + 1:at + 3] == ["\tint32 sec", "\tuint32 nanosec"]
    assert lines[0].startswith("#")     # the type's own comments stay by default

    srv = msgconv.interface_definition("gaze_interfaces/ResetTrial", comments="none")
    request, response = srv.split("\n---\n")
    assert request.startswith("TrialConditions conditions\n\tuint32 trial_id")
    assert "#" not in srv and "bool success" in response
    header = msgconv.interface_definition("gaze_interfaces/msg/Score", comments="all")
    assert "\tbuiltin_interfaces/Time stamp" in header and "\t\tint32 sec" in header
    with pytest.raises(InterfaceError, match="not found"):
        msgconv.interface_definition("gaze_interfaces/msg/Nope")
