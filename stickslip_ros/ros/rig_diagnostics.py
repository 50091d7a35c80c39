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

import collections
import math
import time
from types import SimpleNamespace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from stickslip_ros.core import MODE_NAMES
from stickslip_ros.rig import messages
from stickslip_ros.rig.device import DeviceError
from stickslip_ros.rig.messages import stamp
from stickslip_ros.sessions import serialize

DEVICE_WAIT_S = 0.5        # longest the period's array waits for the device's figures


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

    Each period it asks the device (``device``, a DeviceProcess) for its figures, assesses them
    (``health``), publishes the array to every sink (``sinks``, the node's TickSinks) and
    stops a failed recorder (``recording``).  ``counts`` are the node's own; ``death()`` says
    why the device has died, or None; ``log(level, text)`` is the node's.
    """

    def __init__(self, node, setup, device, health, counts, sinks, recording, death, log):
        self._node, self._setup, self._device, self._log = node, setup, device, log
        self._health, self._counts = health, counts
        self._sinks, self._recording, self._death = sinks, recording, death
        self.sequence = 0       # arrays built so far: the next one's number
        self._named = 1         # nodes of this name on the graph, last seen

    def update(self) -> None:
        """Build and publish the period's array, stop a failed recorder, warn of a twin."""
        self._recording.check()     # a recorder that failed (disk full) stops, saying why
        reason = self._death()
        figures = None
        if reason is None:
            try:
                figures = self._device.call('diagnostics').result(DEVICE_WAIT_S)
            except (TimeoutError, DeviceError) as exc:
                reason = f'the rig device did not answer: {exc!r}'
        array = self._of(figures) if figures is not None else self._dead(reason)
        self._sinks.between_ticks(messages.DIAGNOSTICS_TOPIC, array, serialize(array))
        self.sequence += 1
        if self.sequence >= 2:   # discovery has had a second
            self._warn_if_named_twice()

    def _dead(self, reason: str) -> DiagnosticArray:
        status = DiagnosticStatus(name=f'{self._node.get_name()}: real-time loop',
                                  hardware_id='stickslip_ros virtual friction rig',
                                  level=DiagnosticStatus.ERROR, message=reason)
        return DiagnosticArray(status=[status])

    def _of(self, d: dict) -> DiagnosticArray:
        """Return the array of the device's figures ``d`` (its firmware's diagnostics())."""
        node, setup = self._node, self._setup
        assessment = self._health.assess(d['window'], time.monotonic_ns(), d['last_tick_ns'],
                                         d['tau_advanced'], setup.scales.omega0, d['paused'],
                                         d['tick_rate'])
        if assessment.message:
            self._log(*assessment.message)
        controller = SimpleNamespace(**{k: d[k] for k in (
            'paused', 'tau', 'stick_count', 'queued', 'fault')})
        snapshot = SimpleNamespace(mode=d['mode']) if d['mode'] is not None else None
        foxglove = self._sinks.foxglove
        counts = {**collections.Counter(d['counts']) + collections.Counter(self._counts),
                  'ticks_unpublished': (self._device.items.lost + d['items_dropped']
                                        + self._sinks.stale),
                  'foxglove_ticks_unpublished': foxglove.dropped if foxglove else 0,
                  'driver_errors': self._device.item_errors}
        value = node.get_parameter
        return diagnostics(node.get_name(), self.sequence, setup.units.stamp_ns(d['tau']),
                           d['window'], d['total'], assessment, controller, snapshot, counts,
                           self._recording.diagnostics(), value('tick_rate').value,
                           value('real_time_factor').value)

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
