"""
Write a batch simulation to a session file in the live node's form (MCAP, rosbag2 layout).

A session of ``stickslip run`` opens with the same tools as a recording of the rig node
(``stickslip info``, ``stickslip_ros.load_session``, replay, re-simulation): its messages are
built by the same :class:`stickslip_ros.rig.messages.MessageBuilder`, one tick's message set
per sample, and every event one ``/rig/events`` message at its own tau.

Time stamps.  A live session stamps messages with the simulation time t = tau/omega0
(``publish_time`` and header stamps) and records them at the wall time of publication
(``log_time``).  A batch run has no wall clock of its own: ``log_time`` is the wall time at the
start of the write plus the simulated seconds, so that log_time - first log_time equals the
simulation time, and ``publish_time`` is the simulation time, as in a live session.
Values are dimensionless (the paper's xi, xi', F) unless ``units='si'``; the scales are the
node's defaults (``stickslip_ros.rig.messages.DEFAULT_SCALES``) unless given.
"""

import json
import time
from typing import Optional

import numpy as np

from stickslip_ros.core import Run, Scales, Snapshot
from stickslip_ros.rig import messages
from stickslip_ros.rig.controller import stick_counts
from stickslip_ros.rig.events import MotionEvent
from stickslip_ros.rig.units import Units
from stickslip_ros.sessions import SessionWriter

BATCH_TIME = ('log time = wall time at the start of the batch write + simulation time; '
              'publish time = simulation time')
# /diagnostics is the live node's report on its real-time loop: a batch run has none.
BATCH_TOPICS = tuple(t for t in messages.OUTPUT_TOPICS if t is not messages.DIAGNOSTICS_TOPIC)


def batch_metadata(run: Run, scales: Scales, units: Units, extra: Optional[dict] = None) -> dict:
    """Return the session metadata of a batch run, in the node's layout."""
    p = run.params
    perturbation = run.perturbation
    parameters = {**p.as_dict(), 'm': scales.m, 'k': scales.k, 'R_S': scales.R_S,
                  'units': units.system,
                  'perturbation_size': perturbation.size if perturbation else 0.0,
                  'perturbation_seed': perturbation.seed if perturbation else 0}
    metadata = messages.session_metadata(parameters, p, scales, units, messages.NAMESPACE,
                                         0.0, BATCH_TIME)
    metadata['source'] = 'batch (stickslip run)'
    if run.sample_grid is not None:    # re-simulation samples at exactly these taus
        t0, dt = run.sample_grid
        metadata['sample_grid'] = json.dumps({'t0': t0, 'dt': dt})
    metadata.update(extra or {})
    return metadata


def write_session(path, run: Run, scales: Optional[Scales] = None, units: str = 'dimensionless',
                  start_wall_ns: Optional[int] = None, metadata: Optional[dict] = None,
                  compression: str = 'zstd') -> int:
    """
    Write a :class:`stickslip_ros.core.Run` to ``path``; return the number of messages.

    Every sample of ``run.samples`` becomes one tick's message set; every event one
    /rig/events message at its own tau.
    """
    scales = scales or messages.DEFAULT_SCALES
    u = Units(scales, units)
    builder = messages.MessageBuilder(u)
    start = time.time_ns() if start_wall_ns is None else int(start_wall_ns)
    s = run.samples
    events = [MotionEvent.from_core(e, count)
              for e, count in zip(run.events, stick_counts(run.events, 0))]
    events.sort(key=lambda e: e.tau)        # stable: simultaneous events keep their order
    columns = [np.asarray(getattr(s, name), float).tolist() for name in
               ('tau', 'xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'eta', 'eta_dot', 'contact_force')]
    modes = np.asarray(s.mode).tolist()
    n = 0
    with SessionWriter(path, batch_metadata(run, scales, u, metadata),
                       compression=compression) as writer:
        for topic in BATCH_TOPICS:
            writer.add_channel(topic.resolve(), topic.type, messages.QOS[topic.qos])
        k = 0
        for i, values in enumerate(zip(*columns)):
            tau = values[0]
            while k < len(events) and events[k].tau <= tau:
                n += _write_event(writer, builder, events[k], u, start)
                k += 1
            sim_ns = u.stamp_ns(tau)
            snapshot = Snapshot(*values, mode=modes[i])
            for topic, msg in builder.tick(snapshot, run.params):
                writer.write(topic.resolve(), msg, start + sim_ns, sim_ns)
                n += 1
        for event in events[k:]:
            n += _write_event(writer, builder, event, u, start)
    return n


def _write_event(writer, builder, event, units, start):
    sim_ns = units.stamp_ns(event.tau)
    writer.write(messages.EVENTS_TOPIC.resolve(), builder.events([event]), start + sim_ns, sim_ns)
    return 1
