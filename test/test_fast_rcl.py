"""rcl calls without the interpreter costs of rclpy's Python paths (stickslip_ros.ros.fast_rcl)."""

import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from stickslip_ros.ros.fast_rcl import releases_gil, serialized_sender

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def test_bytes_sent_without_the_gil_arrive_whole_and_in_order(rclpy_context):
    node = rclpy.create_node('gil_free_sender', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    try:
        publisher = node.create_publisher(String, 'gil_free_topic', RELIABLE)
        received = []
        node.create_subscription(String, 'gil_free_topic', lambda m: received.append(m.data),
                                 RELIABLE)
        executor.add_node(node)
        # the wheels' librcl is loaded by rclpy: the ctypes path, not rclpy's publish
        assert releases_gil()
        send = serialized_sender(publisher)
        assert send != publisher.publish
        _spin_until(executor, lambda: publisher.get_subscription_count() > 0, 'discovery')
        # CDR holds NUL bytes (lengths, padding): the buffer goes by its length, not to a NUL
        texts = ['x' * n for n in range(0, 2000, 97)]
        assert all(b'\x00' in serialize_message(String(data=t)) for t in texts)
        for text in texts:
            send(serialize_message(String(data=text)))
        _spin_until(executor, lambda: len(received) >= len(texts), 'every message')
        assert received == texts
        node.destroy_publisher(publisher)
        # a destroyed publisher refuses the call (its handle), never writes through a
        # dangling pointer
        with pytest.raises(Exception, match='destr|invalid|Invalid'):
            send(serialize_message(String(data='after')))
    finally:
        executor.shutdown()
        node.destroy_node()


def _spin_until(executor, predicate, what, timeout=60.0):
    """Spin until ``predicate()``; the timeout is a hang guard."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        executor.spin_once(timeout_sec=0.05)


def test_a_log_line_reaches_rosout_with_its_severity_and_the_logger_level_holds(rclpy_context):
    from rcl_interfaces.msg import Log
    from rclpy.logging import LoggingSeverity
    from stickslip_ros.ros import fast_rcl
    node = rclpy.create_node('fast_rcl_logger', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    try:
        lines = []
        node.create_subscription(Log, '/rosout', lambda m: lines.append(m), RELIABLE)
        executor.add_node(node)
        logger = node.get_logger()
        logger.set_level(LoggingSeverity.WARN)
        _spin_until(executor, lambda: node.count_publishers('/rosout') > 0, 'discovery')
        fast_rcl.log(logger, 'info', 'below the level')
        fast_rcl.log(logger, 'warning', 'a warning')
        fast_rcl.log(logger, 'error', 'an error')
        # /rosout is reliable and in order: a line below the level would arrive before the last
        _spin_until(executor, lambda: any(m.name == 'fast_rcl_logger' and m.msg == 'an error'
                                          for m in lines), 'the error line')
        ours = [(m.level, m.msg) for m in lines if m.name == 'fast_rcl_logger']
        assert ours == [(int(LoggingSeverity.WARN), 'a warning'),
                        (int(LoggingSeverity.ERROR), 'an error')]
    finally:
        executor.shutdown()
        node.destroy_node()


def test_a_taker_returns_every_message_whole_with_its_reception_time(rclpy_context):
    from stickslip_ros.ros.fast_rcl import SerializedTaker
    node = rclpy.create_node('fast_rcl_taker', context=rclpy_context)
    try:
        publisher = node.create_publisher(String, 'fast_rcl_take', RELIABLE)
        subscription = node.create_subscription(String, 'fast_rcl_take', lambda m: None,
                                                RELIABLE, raw=True)
        taker = SerializedTaker(subscription)
        assert taker.take() is None
        deadline = time.monotonic() + 60.0        # a hang guard for both waits below
        while publisher.get_subscription_count() == 0:
            assert time.monotonic() < deadline, 'timed out waiting for discovery'
            time.sleep(0.01)
        # larger than the taker's first buffer too: rmw grows it
        texts = ['y' * n for n in (0, 5, SerializedTaker.CAPACITY * 4, 3)]
        sent_ns = time.time_ns()
        for text in texts:
            publisher.publish(String(data=text))
        taken = []
        while len(taken) < len(texts):
            message = taker.take()
            if message is None:
                assert time.monotonic() < deadline, f'timed out waiting for message {len(taken)}'
                time.sleep(0.01)        # polling: the taker does not block
            else:
                taken.append(message)
        assert [data for data, _ in taken] == [serialize_message(String(data=t)) for t in texts]
        stamps = [ns for _, ns in taken]
        assert stamps == sorted(stamps) and sent_ns - 1e9 < stamps[0] < time.time_ns()
        assert taker.take() is None
        taker.close()
        node.destroy_subscription(subscription)
    finally:
        node.destroy_node()


class _Recorder:
    """An rclpy-logger stand-in: what fast_rcl.log writes through its fallback."""

    name = 'recorder'

    def __init__(self):
        self.lines = []

    def is_enabled_for(self, severity):
        return True

    def log(self, text, severity):
        self.lines.append((int(severity), text))


def test_the_log_writer_writes_every_line_in_order_also_after_close(monkeypatch):
    from rclpy.logging import LoggingSeverity
    from stickslip_ros.ros import fast_rcl
    monkeypatch.setattr(fast_rcl, '_rcutils_log', None)    # through the stand-in's log
    recorder = _Recorder()
    writer = fast_rcl.LogWriter(lambda: recorder)
    lines = [('info', f'line {k}') for k in range(200)] + [('error', 'bad'), ('warning', 'hm')]
    for k in range(0, len(lines), 7):
        writer.put(lines[k:k + 7])
    writer.close()
    assert recorder.lines == [(int(LoggingSeverity.INFO), f'line {k}') for k in range(200)] + [
        (int(LoggingSeverity.ERROR), 'bad'), (int(LoggingSeverity.WARN), 'hm')]
    writer.put([('info', 'after the end')])      # no thread any more: written at once
    assert recorder.lines[-1] == (int(LoggingSeverity.INFO), 'after the end')
