"""
The ``offered_qos_profiles`` channel metadata, in the YAML form rosbag2 (Jazzy) writes.

rosbag2 stores, per channel, the QoS each publisher offered, so that ``ros2 bag play`` can
recreate it; replay reads it back with parse_offered_qos().
"""

from typing import Any, Optional

from stickslip_ros.sessions.format import NS

# rmw's RMW_DURATION_INFINITE as rosbag2 stores it (sec, nsec).
_INFINITE = (9223372036, 854775807)


def _policy_name(value, default):
    key = getattr(value, 'short_key', value)
    if key in (None, 'system_default'):
        return default       # what the middleware (Fast DDS) reports for the default
    return str(key)


def _duration(value):
    if value is None:
        return _INFINITE
    ns = value.nanoseconds if hasattr(value, 'nanoseconds') else int(value)
    if ns <= 0:              # unspecified: the graph reports infinite
        return _INFINITE
    return divmod(ns, NS)


def offered_qos_yaml(qos: Any = None) -> str:
    """
    Return the ``offered_qos_profiles`` text rosbag2 (Jazzy) stores for one publisher.

    rosbag2 records the offer as the ROS graph reports it: history 'unknown' and depth 0
    (DDS discovery does not carry them), unspecified durations as infinite; policy names are
    strings since metadata version 9 (Jazzy).  ``qos`` is an rclpy QoSProfile (or any object
    with its attribute names), None for the default publisher profile (reliable, volatile),
    or a ready YAML string that is passed through.
    """
    if isinstance(qos, str):
        return qos
    lines = ['- history: unknown', '  depth: 0',
             f"  reliability: {_policy_name(getattr(qos, 'reliability', None), 'reliable')}",
             f"  durability: {_policy_name(getattr(qos, 'durability', None), 'volatile')}"]
    for key in ('deadline', 'lifespan'):
        sec, nsec = _duration(getattr(qos, key, None))
        lines += [f'  {key}:', f'    sec: {sec}', f'    nsec: {nsec}']
    lines.append(f"  liveliness: {_policy_name(getattr(qos, 'liveliness', None), 'automatic')}")
    sec, nsec = _duration(getattr(qos, 'liveliness_lease_duration', None))
    lines += ['  liveliness_lease_duration:', f'    sec: {sec}', f'    nsec: {nsec}']
    avoid = bool(getattr(qos, 'avoid_ros_namespace_conventions', False))
    lines.append(f'  avoid_ros_namespace_conventions: {str(avoid).lower()}')
    return '\n'.join(lines)      # yaml-cpp's Dump: no newline at the end


def parse_offered_qos(text: Optional[str]) -> Optional[dict]:
    """
    Return the first offered profile of an ``offered_qos_profiles`` text as a dict.

    Keys as rosbag2 writes them (history, depth, reliability, durability, deadline, ...);
    policy values as strings (older bags' integers are passed through); None when empty.
    For replay: recreate a publisher with the recorded reliability and durability.
    """
    import yaml
    profiles = yaml.safe_load(text) if text else None
    if not profiles:
        return None
    return dict(profiles[0])


__all__ = ['offered_qos_yaml', 'parse_offered_qos']
