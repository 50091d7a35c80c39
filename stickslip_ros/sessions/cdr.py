"""
CDR, the byte form of ROS 2 messages: serialize, deserialize, and decode input strictly.

Serialization and deserialization are rclpy's (rmw typesupport, C; no rclpy.init needed),
with std_msgs/Float64, most of the node's topics, packed by struct.  decode_strict() is for
bytes that arrive from outside (the node's input topics, subscribed raw): it refuses what
rclpy would accept silently, an unknown encapsulation, data too short for the type, and
bytes beyond the message and its padding, with a one-line CdrError.  Types without strings
or sequences have one layout, computed once per type; those of plain numbers (Vector3, Empty)
are then decoded by struct, faster than rclpy.

The padding rules are those of classic CDR (XCDR1) as Fast DDS writes it for ROS 2: every
primitive aligned to its size (at most 8) from the start of the body (after the 4-byte
encapsulation header); padding bytes carry no value (Fast DDS leaves them uninitialized); at
the end, rclpy's own output may carry up to the alignment its size estimate counted (empty
sequences of 8-byte values), other writers pad the payload to 4 bytes.
"""

import functools
import struct
from typing import Any, Callable, List, Optional, Tuple

import numpy as np
from stickslip_ros.sessions.format import MESSAGE_ENCODING, SessionError
from stickslip_ros.sessions.ros_types import message_class, type_name

CDR_LE = b'\x00\x01\x00\x00'        # encapsulation header: plain CDR, little endian
CDR_BE = b'\x00\x00\x00\x00'        # plain CDR, big endian (options bytes 0, as Fast DDS)
_FLOAT64 = struct.Struct('<4sd')
_FLOAT64_BE = struct.Struct('>d')
_PRIMITIVE_SIZES = {'boolean': 1, 'octet': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2,
                    'uint16': 2, 'int32': 4, 'uint32': 4, 'float': 4, 'int64': 8,
                    'uint64': 8, 'double': 8}


class CdrError(ValueError):
    """Bytes that are not a valid CDR form of the expected type: the reason, on one line."""


def serialize(msg: Any) -> bytes:
    """Serialize a message to CDR; std_msgs/Float64 (7 of the node's 10 topics) by struct."""
    if type(msg).__name__ == 'Float64' and type(msg).__module__.startswith('std_msgs.'):
        return _FLOAT64.pack(CDR_LE, msg.data)
    return _rclpy_serialize(msg)


def _rclpy_serialize(msg: Any) -> bytes:
    from rclpy.serialization import serialize_message  # C (rmw typesupport); no rclpy.init
    return serialize_message(msg)


def _deserialize(data: bytes, cls: type, deserialize: Callable) -> Any:
    return deserialize(data, cls)


def decoder_for(schema: Any) -> Callable[[bytes], Any]:
    """Return a bytes -> message function for a schema: the installed class, else dynamic."""
    cls = message_class(schema.name) if schema.name.count('/') in (1, 2) else None
    if cls is not None:
        from rclpy.serialization import deserialize_message
        if schema.name == 'std_msgs/msg/Float64':
            def decode_float64(data):
                if len(data) == 12 and data[:4] == CDR_LE:
                    return cls(data=_FLOAT64.unpack(data)[1])
                return deserialize_message(data, cls)
            return decode_float64
        return functools.partial(_deserialize, cls=cls, deserialize=deserialize_message)
    from mcap_ros2.decoder import DecoderFactory
    decoder = DecoderFactory().decoder_for(MESSAGE_ENCODING, schema)
    if decoder is None:
        raise SessionError(f'cannot decode schema {schema.name!r} ({schema.encoding})')
    return decoder


def float64_values(datas: List[bytes]) -> Optional[np.ndarray]:
    """Decode std_msgs/Float64 payloads at once with numpy; None unless all are plain 12 B."""
    if not all(len(d) == 12 and d[:4] == CDR_LE for d in datas):
        return None
    values = np.frombuffer(b''.join(datas), dtype=np.dtype([('h', 'V4'), ('data', '<f8')]))
    return values['data'].copy()


# --------------------------------------------------------------------------------------------
# Strict decoding of input

class _Layout:
    """Walk a message as CDR lays it out: its size and the padding spans (body offsets)."""

    def __init__(self) -> None:
        self.offset = 0
        self.padding: List[Tuple[int, int]] = []

    def _align(self, size: int) -> None:
        pad = -self.offset % size
        if pad:
            self.padding.append((self.offset, self.offset + pad))
            self.offset += pad

    def _primitives(self, typename: str, count: int = 1) -> None:
        size = _PRIMITIVE_SIZES[typename]
        if count:        # an empty array is not aligned (as Fast CDR and mcap_ros2 read it)
            self._align(size)
        self.offset += size * count

    def _value(self, slot_type: Any, value: Any) -> None:
        d = _definition()
        if isinstance(slot_type, d.BasicType):
            self._primitives(slot_type.typename)
        elif isinstance(slot_type, d.AbstractString):
            self._primitives('uint32')
            self.offset += len(value.encode('utf-8')) + 1
        elif isinstance(slot_type, d.AbstractWString):
            raise CdrError('wstring fields are not supported by strict decoding')
        elif isinstance(slot_type, d.NamespacedType):
            self.message(value)
        elif isinstance(slot_type, d.AbstractNestedType):
            if isinstance(slot_type, d.AbstractSequence):
                self._primitives('uint32')
            item_type = slot_type.value_type
            if isinstance(item_type, d.BasicType):
                self._primitives(item_type.typename, len(value))
            else:
                for item in value:
                    self._value(item_type, item)
        else:
            raise CdrError(f'unsupported field type {type(slot_type).__name__}')

    def message(self, msg: Any) -> '_Layout':
        slot_types = type(msg).SLOT_TYPES
        if not slot_types:     # rosidl gives an empty struct one uint8 member on the wire
            self._primitives('uint8')
        for name, slot_type in zip(msg.get_fields_and_field_types(), slot_types):
            self._value(slot_type, getattr(msg, name))
        return self

    def fixed(self, cls: type) -> bool:
        """Walk a type whose every message has one layout; False if it has none such."""
        d = _definition()
        if not cls.SLOT_TYPES:
            self._primitives('uint8')
        for slot_type in cls.SLOT_TYPES:
            count, item = 1, slot_type
            if isinstance(slot_type, d.Array):
                count, item = slot_type.size, slot_type.value_type
            if isinstance(item, d.BasicType):
                self._primitives(item.typename, count)
            elif isinstance(item, d.NamespacedType) and not isinstance(slot_type,
                                                                       d.AbstractSequence):
                nested = message_class('/'.join(item.namespaces + [item.name]))
                if nested is None or not all(self.fixed(nested) for _ in range(count)):
                    return False
            else:
                return False   # strings and sequences: the layout depends on the values
        return True


@functools.lru_cache(maxsize=None)
def _definition():
    import rosidl_parser.definition     # with rclpy; imported once, on first strict decode
    return rosidl_parser.definition


def cdr_layout(msg: Any) -> Tuple[int, List[Tuple[int, int]]]:
    """Return (size of the body, padding spans) of a message's CDR form, header excluded."""
    fixed = _fixed_layout(type(msg))
    if fixed is not None:
        return fixed[0], list(fixed[1])
    layout = _Layout().message(msg)
    return layout.offset, layout.padding


_STRUCT_CODES = {'int8': 'b', 'uint8': 'B', 'int16': 'h', 'uint16': 'H', 'int32': 'i',
                 'uint32': 'I', 'float': 'f', 'int64': 'q', 'uint64': 'Q', 'double': 'd'}


@functools.lru_cache(maxsize=None)
def _flat_struct(cls: type) -> Optional[Tuple[struct.Struct, struct.Struct, Tuple[str, ...]]]:
    """
    Return (little, big endian Struct, field names) of a type of plain numbers, else None.

    Such a message (Vector3, Empty) is decoded by struct alone: every bit pattern of its
    fields is a valid value, so the round trip through rclpy would prove nothing.  An empty
    struct's one uint8 must be 0, as rosidl writes it.
    """
    d = _definition()
    if not cls.SLOT_TYPES:
        return struct.Struct('<B'), struct.Struct('>B'), ()
    codes, offset = '', 0
    for slot_type in cls.SLOT_TYPES:
        code = (_STRUCT_CODES.get(slot_type.typename)
                if isinstance(slot_type, d.BasicType) else None)
        if code is None:
            return None
        size = _PRIMITIVE_SIZES[slot_type.typename]
        codes += 'x' * (-offset % size) + code
        offset += -offset % size + size
    return (struct.Struct('<' + codes), struct.Struct('>' + codes),
            tuple(cls.get_fields_and_field_types()))


@functools.lru_cache(maxsize=None)
def _fixed_layout(cls: type) -> Optional[Tuple[int, Tuple[Tuple[int, int], ...]]]:
    """Size and padding of a type without strings or sequences (one layout), else None."""
    layout = _Layout()
    return (layout.offset, tuple(layout.padding)) if layout.fixed(cls) else None


def _masked(data: bytes, end: int, padding: List[Tuple[int, int]]) -> bytearray:
    out = bytearray(data[:end])
    for start, stop in padding:
        out[4 + start:4 + stop] = bytes(stop - start)
    return out


def decode_strict(data: bytes, msg_type: Any) -> Any:
    """
    Decode CDR bytes of ``msg_type`` (a class or 'pkg/msg/Type'), refusing malformed input.

    Accepted: plain CDR, little or big endian, options bytes 0 (what rclpy and Fast DDS
    write), exactly the message and its padding.  Refused with a one-line CdrError: another
    encapsulation (parameter lists, XCDR2), data too short for the type, trailing bytes beyond
    the padding, and (little endian) bytes that do not come back from a round trip through
    rclpy (a bool that is neither 0 nor 1, a string without its terminating NUL).
    """
    cls = msg_type if isinstance(msg_type, type) else message_class(msg_type)
    if cls is None:
        raise CdrError(f'message type {msg_type!r} is not installed')
    name = type_name(cls)
    data = bytes(data)
    if len(data) < 4:
        raise CdrError(f'short data: {len(data)} byte(s), not even a CDR encapsulation header')
    header = data[:4]
    if header not in (CDR_LE, CDR_BE):
        raise CdrError(f'unknown CDR encapsulation header {header.hex(" ")} for {name}: only '
                       'plain CDR (00 01 00 00 little endian, 00 00 00 00 big endian)')
    if name == 'std_msgs/msg/Float64':
        if len(data) != 12:
            raise CdrError(f'{len(data)} bytes for {name}: its CDR form is 12 bytes '
                           f'({"short data" if len(data) < 12 else "trailing garbage"})')
        value = _FLOAT64.unpack(data)[1] if header == CDR_LE else _FLOAT64_BE.unpack_from(
            data, 4)[0]
        return cls(data=value)
    fixed = _fixed_layout(cls)
    if fixed is not None:      # refuse wrong lengths before decoding
        end = 4 + fixed[0]
        if not end <= len(data) <= end + -end % 4:
            raise CdrError(f'{len(data)} bytes for {name}: its CDR form is {end} bytes and at '
                           f'most {-end % 4} of padding ('
                           f'{"short data" if len(data) < end else "trailing garbage"})')
        flat = _flat_struct(cls)
        if flat is not None:
            little, big, names = flat
            values = (little if header == CDR_LE else big).unpack_from(data, 4)
            if not names:
                if values != (0,):
                    raise CdrError(f'not a canonical {name}: its one byte is {values[0]}, not 0')
                return cls()
            return cls(**dict(zip(names, values)))
    from rclpy.serialization import deserialize_message
    try:
        msg = deserialize_message(data, cls)
    except Exception as exc:  # noqa: B902 - rmw reports short data as RMWError, text as Unicode
        reason = ' '.join(str(exc).split(',')[0].split())
        raise CdrError(f'short or malformed data: {len(data)} bytes are not a {name} '
                       f'({reason})') from None
    size, padding = cdr_layout(msg)
    end = 4 + size
    canonical = _rclpy_serialize(msg)
    limit = max(len(canonical), end + -end % 4)
    if len(data) < end:
        raise CdrError(f'malformed data: the {name} decoded from {len(data)} bytes takes {end} '
                       '(a string or sequence length that does not fit)')
    if len(data) > limit:
        raise CdrError(f'trailing garbage: {len(data) - end} byte(s) after the {end}-byte '
                       f'{name} (at most {limit - end} of padding)')
    if header == CDR_LE and _masked(data, end, padding) != _masked(canonical, end, padding):
        differs = next(i for i, (a, b) in enumerate(zip(_masked(data, end, padding),
                                                        _masked(canonical, end, padding)))
                       if a != b)
        raise CdrError(f'not a canonical {name}: byte {differs} does not survive a round trip '
                       '(a bool not 0/1, or a string not NUL-terminated)')
    return msg


__all__ = ['CDR_BE', 'CDR_LE', 'CdrError', 'cdr_layout', 'decode_strict', 'decoder_for',
           'float64_values', 'serialize']
