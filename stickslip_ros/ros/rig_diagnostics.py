"""
The rig node's /diagnostics: tick health, counts, recorder state, in one status a period.

Built by diagnostic_updater's conventions (ros/diagnostics): one status per task, named
``<node>: <task>`` (``rig: real-time loop``), with the device's ``hardware_id``, the worst
level of its checks as its level and message, and every figure a key-value.  Not through
its ``Updater``: the package is not among the rig's dependencies (nor in the pinned
environment), and the rig's array must be stamped in simulation time and go to the
recording and to Foxglove as the same bytes as to DDS, where an Updater publishes on a
timer and a publisher of its own.  :class:`RigDiagnostics` is the node's periodic task.
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from stickslip_ros.core import MODE_NAMES
from stickslip_ros.rig import messages
from stickslip_ros.rig.messages import stamp


NOT_MEASURED = 'not yet measured'


def _format(value):
    if isinstance(value, float) and math.isnan(value):
        return NOT_MEASURED     # a figure of no ticks yet (the first period, a stall)
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def diagnostics(name: str, sequence: int, sim_ns: int, window, total, assessment, controller,
                snapshot, counts: dict, recorder: tuple, tick_rate: float,
                real_time_factor: float) -> DiagnosticArray:
    """
    Return the DiagnosticArray of one period (``sequence``: its number, 0, 1, 2, ...).

    ``window``/``total``: TickSummary of the period and of the run; ``assessment``: the
    :class:`stickslip_ros.rig.health.Assessment`; ``counts``: the controller's and the node's
    counters; ``recorder``: (state, values) of the recorder.
    """
    rec_state, rec_values = recorder
    paused = controller.paused
    values = {
        'sequence': sequence,
        'tick_rate_target': tick_rate,
        'tick_rate_achieved': assessment.achieved_tick_rate,
        'ticks_on_time_fraction': window.on_time_fraction,
        'ticks_on_time_fraction_5s': assessment.on_time_fraction,
        'overruns': window.overruns,
        'overruns_total': total.overruns,
        'ticks_total': total.ticks,
        'tick_period_p50_ms': window.p50_period_ns / 1e6,
        'tick_period_p99_ms': window.p99_period_ns / 1e6,
        'lateness_max_ms': window.max_lateness_ns / 1e6,
        'total_on_time_fraction': total.on_time_fraction,
        'total_tick_period_p50_ms': total.p50_period_ns / 1e6,
        'total_tick_period_p99_ms': total.p99_period_ns / 1e6,
        'total_lateness_max_ms': total.max_lateness_ns / 1e6,
        'tick_stalled_s': assessment.stalled_s,
        'real_time_factor_target': real_time_factor,
        'real_time_factor_achieved': assessment.achieved_real_time_factor,
        'paused': paused,
        'tau': controller.tau,
        'sim_time_s': sim_ns / 1e9,
        'phase': MODE_NAMES[snapshot.mode] if snapshot is not None else '',
        'stick_count': controller.stick_count,
        'inputs_queued': controller.queued,
        'inputs_applied': counts.get('inputs_applied', 0),
        'inputs_rejected': counts.get('inputs_rejected', 0),
        'inputs_lost': counts.get('inputs_lost', 0),
        'inputs_malformed': counts.get('inputs_malformed', 0),
        'parameter_changes': counts.get('parameter_changes', 0),
        'parameters_rejected': counts.get('parameters_rejected', 0),
        'integrator_errors': counts.get('integrator_errors', 0),
        'publish_backlog': counts.get('publish_backlog', 0),
        'ticks_unpublished': counts.get('ticks_unpublished', 0),
        'foxglove_ticks_unpublished': counts.get('foxglove_ticks_unpublished', 0),
        'recorder_state': rec_state,
        **rec_values,
    }
    status = DiagnosticStatus(name=f'{name}: real-time loop',
                              hardware_id='stickslip_ros virtual friction rig')
    status.level, status.message = DiagnosticStatus.OK, 'paused' if paused else 'running'
    if assessment.behind or (window.ticks and window.on_time_fraction < 0.99):
        status.level, status.message = DiagnosticStatus.WARN, 'ticks late'
    if assessment.stalled_s:
        status.level = DiagnosticStatus.ERROR
        status.message = f'tick thread stalled for {assessment.stalled_s:.1f} s'
    elif controller.fault:
        status.level, status.message = DiagnosticStatus.ERROR, controller.fault
    elif rec_state == 'error':
        status.level = DiagnosticStatus.ERROR
        status.message = 'recorder error: ' + str(rec_values.get('recorder_last_error', ''))
    elif rec_values.get('recorder_last_error'):
        late = status.level == DiagnosticStatus.WARN
        status.level = DiagnosticStatus.WARN
        status.message = (('ticks late; ' if late else '') + 'recording stopped: '
                          + str(rec_values['recorder_last_error']))
    status.values = [KeyValue(key=k, value=_format(v)) for k, v in values.items()]
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp(sim_ns)
    return array


class RigDiagnostics:
    """
    The node's diagnostics task, run by its timer once a period.

    ``setup``: the node's RigSetup; ``loop``: its TickLoop; ``counts``: the node's own counts;
    ``fanout``: its TickFanout (the array goes to every sink); ``dds``, ``foxglove``: the
    sinks whose backlog and drops are reported (``foxglove`` None when off); ``recording``:
    the RecordingSink; ``log(level, text)`` and ``flush()``: the node's log writer.
    """

    def __init__(self, node, setup, health, loop, counts, fanout, dds, foxglove, recording,
                 log, flush):
        self._node = node
        self._controller, self._units = setup.controller, setup.units
        self._omega0 = setup.scales.omega0
        self._health, self._loop, self._counts = health, loop, counts
        self._fanout, self._dds, self._foxglove = fanout, dds, foxglove
        self._recording = recording
        self._log, self._flush = log, flush
        self.sequence = 0       # arrays built so far: the next one's number
        self._named = 1         # nodes of this name on the graph, last seen

    def update(self) -> None:
        """Assess the period, publish its array to every sink, stop a failed recorder."""
        loop, controller = self._loop, self._controller
        window, total = loop.stats.window(), loop.stats.total()
        assessment = self._health.assess(window, time.monotonic_ns(), loop.last_tick_ns,
                                         controller.tau_advanced, self._omega0,
                                         controller.paused, controller.tick_rate)
        if assessment.message:
            self._log(*assessment.message)
        self._recording.check()
        value = self._value
        array = diagnostics(self._node.get_name(), self.sequence,
                            self._units.stamp_ns(controller.tau), window, total, assessment,
                            controller, self._fanout.last_snapshot, self.counts(),
                            self._recording.diagnostics(), value('tick_rate'),
                            value('real_time_factor'))
        self._fanout.publish(messages.DIAGNOSTICS_TOPIC, array, controller.tau)
        self.sequence += 1
        if self.sequence >= 2:   # discovery has had a second
            self._warn_if_named_twice()
        self._flush()

    def _value(self, name):
        return self._node.get_parameter(name).value

    def counts(self) -> dict:
        """Return the controller's counts, the node's and the sinks'."""
        foxglove = self._foxglove
        return {**self._controller.counts, **self._counts,
                'ticks_unpublished': self._dds.outbox.dropped,
                'foxglove_ticks_unpublished': foxglove.bridge.dropped if foxglove else 0,
                'publish_backlog': self._dds.outbox.backlog}

    def _warn_if_named_twice(self) -> None:
        """Warn when more nodes share this rig's name than at the last look (a later twin)."""
        node = self._node
        me = (node.get_name(), node.get_namespace())
        count = sum(1 for n in node.get_node_names_and_namespaces() if n == me)
        warned, self._named = self._named, count
        if count > max(1, warned):
            node.get_logger().warning(
                f'{count} nodes named {node.get_fully_qualified_name()} on this graph: their '
                'topics, services and parameters mix; give this rig another name '
                '(--ros-args -r __node:=NAME) or namespace')
