"""
Sessions: MCAP files in rosbag2's form, and what is done with them.

The file format is exported here, one module per role:

* ``format``: the names and constants of the form, and its errors;
* ``ros_types`` and ``qos``: what rosbag2 stores per topic (type names and classes, full
  message definitions, RIHS01 type hashes; offered QoS profiles as YAML);
* ``cdr``: message bytes (serialize, the readers' decoders, strict decoding of input);
* ``record_path`` and ``writer``: where a session may be written, and SessionWriter;
* ``chunks``, ``sections``, ``heads``, ``recovery`` and ``reader``: SessionReader, with
  recovery chunk by chunk (records read by mcap; ``heads`` reads record heads by hand for the
  scan of damaged bytes alone);
* ``order``: a session's messages in log-time order (both players read so);
* ``arrays``: load_session() into numpy arrays per topic; ``summary``: info().

The recorder, batch sessions and re-simulation are modules of their own.
"""

from stickslip_ros.sessions.arrays import load_session, Session, TopicData
from stickslip_ros.sessions.cdr import CdrError, decode_strict, serialize
from stickslip_ros.sessions.format import (DEFAULT_CHUNK_SIZE, RecordPathError, SessionError,
                                           SessionWarning)
from stickslip_ros.sessions.order import log_time_order, REORDER_WINDOW_NS
from stickslip_ros.sessions.qos import offered_qos_yaml, parse_offered_qos
from stickslip_ros.sessions.reader import ChannelInfo, SessionMessage, SessionReader
from stickslip_ros.sessions.record_path import check_record_path
from stickslip_ros.sessions.recovery import SkippedChunk
from stickslip_ros.sessions.ros_types import (message_class, message_definition,
                                              service_definitions, type_hash, type_name)
from stickslip_ros.sessions.summary import info
from stickslip_ros.sessions.writer import SessionWriter

__all__ = [
    'CdrError', 'ChannelInfo', 'check_record_path', 'decode_strict', 'DEFAULT_CHUNK_SIZE',
    'info', 'load_session', 'log_time_order', 'message_class', 'message_definition',
    'offered_qos_yaml', 'parse_offered_qos', 'RecordPathError', 'REORDER_WINDOW_NS',
    'serialize', 'service_definitions', 'Session', 'SessionError', 'SessionMessage',
    'SessionReader', 'SessionWarning', 'SessionWriter', 'SkippedChunk', 'TopicData',
    'type_hash', 'type_name',
]
