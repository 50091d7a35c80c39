"""
The rig's input queue (stickslip_ros.rig.input_queue): order, impulse groups, a tick's share.

The controller's behaviour over it is test_controller.py's; here the queue on its own, against
sequences written out by hand.
"""

from stickslip_ros.core import Impulse, Stop
from stickslip_ros.rig.input_queue import InputQueue, KICK_GROUP
from stickslip_ros.rig.inputs import Disturb, Pause, Reset


def kick(n):
    return Disturb(Impulse(d_xi2_dot=float(n)))


def shape(taken):
    """Return what was taken, an impulse group as the list of its kicks' sizes."""
    return [[k.disturbance.d_xi2_dot for k in t] if isinstance(t, list) else t for t in taken]


def test_inputs_come_in_arrival_order_with_neighbouring_impulses_grouped():
    queue = InputQueue()
    stop, pause = Disturb(Stop()), Pause(True)
    for item in (kick(1), kick(2), stop, kick(3), pause, kick(4), kick(5), kick(6)):
        queue.submit(item)
    assert len(queue) == 8
    assert shape(queue.take()) == [[1.0, 2.0], stop, [3.0], pause, [4.0, 5.0, 6.0]]
    assert len(queue) == 0 and list(queue.take()) == []


def test_a_group_holds_at_most_kick_group_impulses():
    queue = InputQueue()
    for n in range(KICK_GROUP + 3):
        queue.submit(kick(n))
    groups = shape(queue.take())
    assert [len(g) for g in groups] == [KICK_GROUP, 3]
    assert groups[0] == [float(n) for n in range(KICK_GROUP)]
    assert groups[1] == [KICK_GROUP + 0.0, KICK_GROUP + 1.0, KICK_GROUP + 2.0]


def test_what_arrives_while_a_tick_takes_waits_for_the_next():
    queue = InputQueue()
    first, late = Reset(), Reset(setpoint=1.0)
    queue.submit(first)
    taken = []
    for item in queue.take():
        taken.append(item)
        queue.submit(late)          # arrives during the tick
    assert taken == [first] and len(queue) == 1
    assert list(queue.take()) == [late]


def test_with_no_budget_left_the_first_input_is_taken_and_the_rest_wait_in_order():
    queue = InputQueue()
    items = [Reset(), Pause(True), Pause(False)]
    for item in items:
        queue.submit(item)
    assert list(queue.take(budget_s=-1.0)) == items[:1]
    assert list(queue.take(budget_s=-1.0)) == items[1:2]
    assert list(queue.take()) == items[2:]
