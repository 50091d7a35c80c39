"""
An input topic's CDR bytes made into the rig's input item, the same for the node and the driver.

Decoding is strict (``sessions.decode_strict``), so that a malformed message is refused with
its reason and counted instead of dropped; a message that decodes but asks for what the rig
cannot do is refused with the converter's reason.
"""

from typing import Tuple, Union

from stickslip_ros.rig.inputs import Disturb, Reject, Source
from stickslip_ros.sessions import CdrError, decode_strict


def input_item(spec, data: bytes, units, receipt_ns: int) -> Tuple[Union[Disturb, Reject], bool]:
    """Return (the item for the rig's queue, whether the bytes were malformed)."""
    try:
        msg = decode_strict(data, spec.topic.type)
    except CdrError as exc:
        return Reject(spec.kind, f'malformed message: {exc}'), True
    source = Source(spec.topic.name, data, receipt_ns)
    disturbance = spec.convert(msg, units)
    if isinstance(disturbance, str):
        return Reject(spec.kind, disturbance, source), False
    return Disturb(disturbance, source), False


__all__ = ['input_item']
