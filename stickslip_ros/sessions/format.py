"""
What a session file is: the names and constants of rosbag2's MCAP form, and its errors.

A session file is what ``ros2 bag record -s mcap`` would have written for the same topics:
profile ``ros2``; one Schema per message type with encoding ``ros2msg`` and the full message
definition text (the type's .msg file, then each dependency after a line of 80 '=' and
``MSG: pkg/Type``); Channels with message encoding ``cdr`` and the metadata keys
``offered_qos_profiles`` (YAML, Jazzy form) and ``topic_type_hash`` (RIHS01); chunked and
compressed with zstd or lz4, chunk CRCs on.  Two fields carry this package's meaning:

* ``log_time``: wall time (ns since the Unix epoch) of publication or receipt, as rosbag2;
* ``publish_time``: simulation time (ns) of the rig when the message was made.

Session metadata goes into MCAP Metadata records written right after the header, so that a
file cut off by SIGKILL still carries it: ``stickslip_ros/session`` (package version, UTC start
time, friction law, free-form text), ``stickslip_ros/parameters`` (every parameter, values as
JSON) and ``rosbag2`` (ROS_DISTRO, as rosbag2 writes it).
"""

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
SESSION_RECORD = 'stickslip_ros/session'
PARAMETERS_RECORD = 'stickslip_ros/parameters'
ROSBAG2_RECORD = 'rosbag2'
FORMAT_VERSION = '1'
DEFAULT_CHUNK_SIZE = 256 * 1024     # ~0.4 s of the node's 1 kHz topic set, uncompressed
NS = 1_000_000_000

MAGIC = b'\x89MCAP0\r\n'
FOOTER_SIZE = 1 + 8 + 8 + 8 + 4     # opcode, length, summary start, summary offsets, crc
RECOVER_HINT = 'the intact chunks can be read with recover=True (CLI: --recover)'


class SessionError(Exception):
    """A session file that cannot be read: the message is one line naming the problem."""


class SessionWarning(UserWarning):
    """A session file that was read only in part (not finalized, or chunks damaged)."""


class RecordPathError(SessionError):
    """A path a session cannot be recorded to (exists, locked, unwritable): one line."""


def one_line(exc: BaseException) -> str:
    """Return an exception's text on one line, at most 300 characters."""
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return text if len(text) < 300 else text[:297] + '...'


__all__ = [
    'DEFAULT_CHUNK_SIZE', 'FORMAT_VERSION', 'MESSAGE_ENCODING', 'NS', 'PARAMETERS_RECORD',
    'PROFILE', 'RecordPathError', 'ROSBAG2_RECORD', 'SCHEMA_ENCODING', 'SESSION_RECORD',
    'SessionError', 'SessionWarning', 'one_line',
]
