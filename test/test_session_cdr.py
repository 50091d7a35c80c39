"""CDR: the struct fast paths, and strict decoding of input bytes (one-line CdrError)."""

import math
import struct

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3, Wrench, WrenchStamped
from hypothesis import given, settings, strategies as st
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, RegionOfInterest
from std_msgs.msg import Bool, Empty, Float64, Header, String
from stickslip_ros.sessions import CdrError, decode_strict, serialize, type_name
from stickslip_ros.sessions.cdr import _masked, cdr_layout


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True))
def test_float64_fast_path_is_the_rclpy_serialization(value):
    msg = Float64(data=value)
    assert serialize(msg) == serialize_message(msg)
    back = deserialize_message(serialize(msg), Float64).data
    assert back == value or (math.isnan(back) and math.isnan(value))


# No NUL: it ends a C string (rclpy cuts the text there, and so does any reader). No lone
# surrogate: it has no UTF-8 form (the test below shows both serializers refuse it alike).
TEXT = st.text(st.characters(blacklist_characters='\0', blacklist_categories=('Cs',)),
               max_size=12)
DOUBLES = st.lists(st.floats(allow_nan=False), max_size=4)
STAMPS = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))


def header(stamp, frame_id):
    h = Header(frame_id=frame_id)
    h.stamp.sec, h.stamp.nanosec = stamp
    return h


@st.composite
def per_tick_messages(draw):
    """Draw a message of a type serialize() packs by struct: values and lengths drawn."""
    kind = draw(st.sampled_from(['String', 'Clock', 'JointState', 'WrenchStamped']))
    if kind == 'String':
        return String(data=draw(TEXT))
    if kind == 'Clock':
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = draw(STAMPS)
        return msg
    h = header(draw(STAMPS), draw(TEXT))
    if kind == 'JointState':
        return JointState(header=h, name=draw(st.lists(TEXT, max_size=3)),
                          position=draw(DOUBLES), velocity=draw(DOUBLES), effort=draw(DOUBLES))
    msg = WrenchStamped(header=h)
    values = draw(st.lists(st.floats(allow_nan=False), min_size=6, max_size=6))
    for vector, part in ((msg.wrench.force, values[:3]), (msg.wrench.torque, values[3:])):
        vector.x, vector.y, vector.z = part
    return msg


def test_text_without_utf8_form_is_refused_as_rclpy_refuses_it():
    for msg in (String(data='\ud800'), JointState(name=['x1', '\udfff'])):
        with pytest.raises(UnicodeEncodeError):
            serialize_message(msg)
        with pytest.raises(UnicodeEncodeError):
            serialize(msg)


@settings(max_examples=300, deadline=None)
@given(per_tick_messages())
def test_struct_packed_types_are_rclpys_bytes_in_canonical_form(msg):
    data, theirs = serialize(msg), serialize_message(msg)
    size, padding = cdr_layout(msg)
    # The same bytes as rclpy's up to its padding (zero here, uninitialized there) and the
    # bytes its size estimate leaves after the last field; rclpy reads them back as sent.
    assert len(data) == 4 + size
    assert _masked(data, 4 + size, padding) == _masked(theirs, 4 + size, padding)
    assert all(data[4 + a:4 + b] == bytes(b - a) for a, b in padding)
    assert deserialize_message(data, type(msg)) == msg
    assert decode_strict(data, type(msg)) == msg


# -- strict decoding of the node's inputs -----------------------------------------------------

# The node's input topics take these three types (drive setpoint, stop, impulse/displacement).
INPUTS = [Float64(data=0.25), Float64(data=-1e300), Empty(), Vector3(x=1.5, y=-2.0, z=1e-9)]


@pytest.mark.parametrize('msg', INPUTS, ids=lambda m: type(m).__name__)
def test_rclpy_serialized_inputs_are_accepted(msg):
    assert decode_strict(serialize_message(msg), type(msg)) == msg
    assert decode_strict(serialize_message(msg), type_name(msg)) == msg


@settings(max_examples=100, deadline=None)
@given(st.floats(allow_nan=False), st.floats(allow_nan=False), st.floats(allow_nan=False))
def test_any_vector3_and_float64_round_trip(x, y, z):
    assert decode_strict(serialize_message(Vector3(x=x, y=y, z=z)), Vector3) == \
        Vector3(x=x, y=y, z=z)
    assert decode_strict(serialize_message(Float64(data=x)), Float64).data == x


def test_nan_payload_is_kept():
    data = serialize_message(Float64(data=math.nan))
    assert math.isnan(decode_strict(data, Float64).data)


def test_big_endian_plain_cdr_is_accepted():
    be = b'\x00\x00\x00\x00'
    assert decode_strict(be + struct.pack('>d', 2.5), Float64).data == 2.5
    assert decode_strict(be + struct.pack('>ddd', 1.0, -2.0, 3.0), Vector3) == \
        Vector3(x=1.0, y=-2.0, z=3.0)
    assert decode_strict(be + b'\x00\x00\x00\x00', Empty) == Empty()


def test_empty_with_or_without_payload_padding():
    # rclpy pads Empty's one byte to 8 with whatever is in its buffer; other writers may not.
    assert decode_strict(b'\x00\x01\x00\x00\x00', Empty) == Empty()
    assert decode_strict(b'\x00\x01\x00\x00\x00\xaa\xbb\xcc', Empty) == Empty()


def refused(data, msg_type, *words):
    with pytest.raises(CdrError) as error:
        decode_strict(data, msg_type)
    text = str(error.value)
    assert '\n' not in text and len(text) < 300
    for word in words:
        assert word in text, text
    return text


@pytest.mark.parametrize('header', ['00020000', '00030000', '00060000', '00070000', '00010001',
                                    '00010003', '01010000', 'ffffffff'])
@pytest.mark.parametrize('msg', INPUTS[1:], ids=lambda m: type(m).__name__)
def test_unknown_encapsulation_header_is_refused(header, msg):
    data = bytes.fromhex(header) + serialize_message(msg)[4:]
    refused(data, type(msg), 'encapsulation header', ' '.join(header[k:k + 2]
                                                              for k in range(0, 8, 2)))


@pytest.mark.parametrize('msg', INPUTS[1:], ids=lambda m: type(m).__name__)
def test_short_data_is_refused(msg):
    data = serialize_message(msg)
    needed = {'Float64': 12, 'Empty': 5, 'Vector3': 28}[type(msg).__name__]
    for n in range(needed):
        refused(data[:n], type(msg), 'short')


@pytest.mark.parametrize('msg', INPUTS[1:], ids=lambda m: type(m).__name__)
def test_trailing_garbage_is_refused(msg):
    name = type(msg).__name__
    message = serialize_message(msg)[:{'Float64': 12, 'Empty': 5, 'Vector3': 28}[name]]
    padding = {'Float64': 0, 'Empty': 3, 'Vector3': 0}[name]     # to a multiple of 4 bytes
    for extra in range(1, 17):
        data = message + bytes(range(1, extra + 1))
        if extra <= padding:
            assert decode_strict(data, type(msg)) == msg
        else:
            refused(data, type(msg), 'trailing garbage')


def test_cdr_error_is_a_value_error_naming_the_type():
    assert issubclass(CdrError, ValueError)
    refused(b'\x00\x01\x00\x00', 'geometry_msgs/msg/Vector3', 'Vector3')
    refused(serialize_message(Float64()), 'no_such_pkg/msg/Thing', 'not installed')


def test_values_that_do_not_round_trip_are_refused():
    refused(b'\x00\x01\x00\x00\x02', Bool, 'round trip')             # a bool must be 0 or 1
    refused(b'\x00\x01\x00\x00\x03\x00\x00\x00ab\x01', String)        # no terminating NUL
    refused(b'\x00\x01\x00\x00\x01', Empty, 'not a canonical')         # rosidl writes 0


@pytest.mark.parametrize('msg, size', [
    (Wrench(force=Vector3(x=1.0), torque=Vector3(z=-2.0)), 48),     # nested, fixed layout
    (RegionOfInterest(x_offset=3, height=7, do_rectify=True), 17),   # a bool: via rclpy
    (Time(sec=-5, nanosec=999), 8),                                  # plain numbers: struct
])
def test_other_fixed_layouts(msg, size):
    data = serialize_message(msg)[:4 + size]
    assert decode_strict(data, type(msg)) == msg
    refused(data[:-1], type(msg), 'short')
    refused(data + bytes(4 - size % 4 if size % 4 else 1) + b'\x01', type(msg), 'trailing')


def joint_states():
    names = st.lists(st.text(alphabet='abcxyz', max_size=5), max_size=3)
    values = st.lists(st.floats(allow_nan=False), max_size=3)
    return st.builds(lambda n, p, v, e, f: JointState(
        header=Header(frame_id=f), name=n, position=p, velocity=v, effort=e),
        names, values, values, values, st.text(alphabet='rig', max_size=6))


@settings(max_examples=150, deadline=None)
@given(joint_states())
def test_layout_padding_holds_no_value_and_rclpy_output_is_accepted(msg):
    """The walk that finds padding agrees with Fast CDR: zeroed padding decodes the same."""
    data = serialize_message(msg)
    size, padding = cdr_layout(msg)
    blank = bytearray(data[:4 + size])
    for start, stop in padding:
        blank[4 + start:4 + stop] = bytes(stop - start)
    assert deserialize_message(bytes(blank), JointState) == msg
    assert decode_strict(data, JointState) == msg
    assert decode_strict(bytes(blank), JointState) == msg
