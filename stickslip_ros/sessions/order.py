"""
A session's messages in log-time order, from a file that is nearly in it.

The rig records its inputs at the tick that applied them but stamps them with their receipt
time, so a file's messages are in log-time order only to within a tick; a reorder window of
``REORDER_WINDOW_NS`` puts them back in order.  Both players (DDS and Foxglove) read in
this order.
"""

import heapq

from stickslip_ros.sessions.format import NS

REORDER_WINDOW_NS = NS      # how far out of log_time order a recorded message may come


def log_time_order(messages, window_ns=REORDER_WINDOW_NS):
    """
    Yield messages sorted by log_time, file order among equal times, from a nearly sorted file.

    A message is held until a message ``window_ns`` later in log time has been read, so any
    message at most that far out of order comes out in place; later ones come out at once.
    """
    heap = []
    newest = None
    for seq, m in enumerate(messages):
        heapq.heappush(heap, (m.log_time, seq, m))
        newest = m.log_time if newest is None else max(newest, m.log_time)
        while heap and heap[0][0] <= newest - window_ns:
            yield heapq.heappop(heap)[2]
    while heap:
        yield heapq.heappop(heap)[2]


__all__ = ['log_time_order', 'REORDER_WINDOW_NS']
