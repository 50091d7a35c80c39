"""
Sessions: MCAP files in rosbag2's form, and what is done with them.

The file format (writing, reading, recovery, numpy access, the text summary) is exported
here; the recorder, batch sessions and re-simulation are modules of their own.
"""

from stickslip_ros.sessions.mcap_io import (DEFAULT_CHUNK_SIZE, info, load_session,
                                            message_class, message_definition,
                                            offered_qos_yaml, parse_offered_qos, serialize,
                                            SessionError, SessionReader, SessionWarning,
                                            SessionWriter, type_hash, type_name)

__all__ = [
    'DEFAULT_CHUNK_SIZE', 'info', 'load_session', 'message_class', 'message_definition',
    'offered_qos_yaml', 'parse_offered_qos', 'serialize', 'SessionError', 'SessionReader',
    'SessionWarning', 'SessionWriter', 'type_hash', 'type_name',
]
