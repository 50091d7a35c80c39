"""The Outbox: a tick's messages sent on a thread of their own (stickslip_ros.rig.outbox)."""

import threading

import pytest

from stickslip_ros.rig import outbox as outbox_module
from stickslip_ros.rig.outbox import Outbox


@pytest.mark.parametrize('period_s', [0.0, 0.02])
def test_every_batch_is_sent_in_order_and_flush_waits_for_them(period_s):
    sent = []
    outbox = Outbox(sent.append, period_s=period_s)
    try:
        for k in range(50):
            outbox.put([k], keep=True)
        assert outbox.flush(60.0)
        assert sent == [[k] for k in range(50)]
        outbox.put(['last'])
        assert outbox.flush(60.0) and sent[-1] == ['last']
    finally:
        assert outbox.close(60.0)


class _HeldClock:
    """The outbox's clock: its sleep (a period waited out) lasts until the test ends it."""

    def __init__(self):
        self.now = 0.0
        self.sleeping, self.wake = threading.Event(), threading.Event()

    def monotonic(self):
        return self.now

    def sleep(self, seconds):
        self.sleeping.set()
        assert self.wake.wait(60.0), 'timed out waiting for the test to end the period'
        self.now += seconds


def test_a_period_gathers_what_was_put_while_the_sender_waited(monkeypatch):
    # The sender wakes on the first batch, then waits out the period: everything put meanwhile
    # goes out in the same wake, back to back.  The period ends when the test says.
    clock = _HeldClock()
    monkeypatch.setattr(outbox_module, 'time', clock)
    gate, sent = threading.Event(), []
    outbox = Outbox(lambda items: sent.append(items) or gate.set(), period_s=0.5)
    try:
        outbox.put(['first'])
        assert gate.wait(60.0)       # the first wake sends the first batch at once
        assert not clock.sleeping.is_set()
        outbox.put(['a'])            # wakes the sender, which waits out the period
        assert clock.sleeping.wait(60.0), 'timed out waiting for the sender to wait'
        for item in ('b', 'c'):
            outbox.put([item])
        assert outbox.backlog == 3 and sent == [['first']]
        clock.wake.set()
        assert outbox.flush(60.0)
        assert sent == [['first'], ['a'], ['b'], ['c']]
        assert clock.now == 0.5      # one period waited out for the three
    finally:
        clock.wake.set()
        outbox.close(60.0)


def test_stale_droppable_batches_are_dropped_kept_ones_never():
    release, sent = threading.Event(), []

    def send(items):
        release.wait(60.0)
        sent.append(items)
    outbox = Outbox(send, max_batches=3)
    try:
        outbox.put(['busy'])
        for k in range(6):
            outbox.put([k], keep=(k == 1))
        assert outbox.dropped >= 2
        release.set()
        assert outbox.flush(60.0)
        assert [1] in sent and sent[-1] == [5]
    finally:
        outbox.close(60.0)
