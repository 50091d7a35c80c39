"""Interim stand-ins for the sessions layer's record-path check and strict CDR decoding."""

import os

from rclpy.serialization import deserialize_message


def check_record_path(path):
    """Return why ``path`` cannot be recorded to, or None."""
    parent = os.path.dirname(os.path.abspath(path))
    if os.path.exists(path):
        return f'{path} exists: choose another record_path'
    if os.path.exists(parent) and not os.path.isdir(parent):
        return f'{parent} is a file, not a directory'
    return None


class CdrError(ValueError):
    """Malformed serialized message."""


def decode_strict(data, msg_type):
    """Deserialize ``data``; CdrError if it is not a message of ``msg_type``."""
    try:
        return deserialize_message(bytes(data), msg_type)
    except Exception as exc:   # noqa: B902 - rclpy raises several kinds
        raise CdrError(str(exc).splitlines()[0]) from None
