"""Where the node hands a tick's bytes (stickslip_ros.ros.rig_sinks), with stand-in publishers."""

from types import SimpleNamespace

from stickslip_ros.rig import messages
from stickslip_ros.ros.rig_sinks import STALE_TICKS, TickSinks


class Publisher:
    """Keeps what is published."""

    def __init__(self):
        self.sent = []

    def publish(self, data):
        self.sent.append(data)


class Node:
    """The one call TickSinks makes of its node."""

    def create_publisher(self, msg_type, name, qos, **options):
        return Publisher()


def sinks_and_tick():
    sinks = TickSinks(Node(), lambda: None)
    sinks.recording = SimpleNamespace(active=False)
    tick = [(t.name, t.name.encode()) for t in messages.OUTPUT_TOPICS
            if t is not messages.DIAGNOSTICS_TOPIC]
    return sinks, tick


def sent(sinks):
    return {t.name for t, pub in sinks.publishers.items() if pub.sent}


def test_a_tick_with_later_ticks_waiting_publishes_its_events_alone_and_is_counted():
    # A node behind its device: subscribers get the newest state, and every event.
    sinks, tick = sinks_and_tick()
    sinks.tick(1.0, tick, [], ['disturbance'], behind=STALE_TICKS)
    assert sent(sinks) == {'~/events'}
    assert sinks.stale == 1 and sinks.tau == 1.0
    sinks.tick(2.0, tick, [], [], behind=STALE_TICKS - 1)
    assert sent(sinks) == {name for name, _ in tick}
    assert sinks.stale == 1
    events = sinks.publishers[messages.EVENTS_TOPIC]
    assert events.sent == [b'~/events', b'~/events']
