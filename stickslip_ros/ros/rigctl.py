# Copyright 2025 stickslip_ros contributors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
``rigctl``: drive and watch the rig from a terminal, without the ros2 command line.

One verb per run.  Inputs (``stop``, ``impulse``, ``displace``, ``setpoint``) are published
on the rig's topics and confirmed by the ``disturbance`` event the rig reports when a tick
applies them (or by its ``rejected`` event, with the reason); parameters go through the standard
rcl_interfaces services; ``reset``, ``pause``, ``resume``, ``step`` and ``record`` call the
rig's services; ``instrument`` and ``fault`` set the instruments' parameters (settings and
sensor faults of each measured quantity); ``events`` and ``watch`` follow the rig until
Ctrl-C.  A failure is one line on stderr and an exit code (``EXIT_*``).
"""

import argparse
import json
import os
import sys
import time

from geometry_msgs.msg import Vector3
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.utilities import remove_ros_args
from rich.console import Console
from rich.live import Live
from std_msgs.msg import Empty, Float64
from std_srvs.srv import SetBool, Trigger

from stickslip_ros.cli_parser import OneLineParser
from stickslip_ros.ros import shutdown
from stickslip_ros.ros.rigctl_client import (EXIT_INTERRUPTED, EXIT_USAGE, Interrupted,
                                             RigControl, RigctlError)
from stickslip_ros.ros.rigctl_view import (faults_text, format_event, INSTRUMENT_OFF,
                                           instruments_text, render, WatchState)

FRAME_S = 0.1          # watch: ten frames a second
QUANTITIES = ('x1', 'x2', 'x1_dot', 'x2_dot', 'contact_force', 'drive_force')
FAULTS = ('none', 'stuck', 'dropout', 'offset', 'drift')
LIMITS = ('drive_velocity_limit', 'drive_acceleration_limit')


def format_value(value, quote: bool = False) -> str:
    """Return a parameter value as printed: floats to full precision, strings quoted if asked."""
    if isinstance(value, float) or (quote and isinstance(value, str)):
        return repr(value)
    return str(value)


# ------------------------------------------------------------------------ verbs

def _applied(what: str, event: dict) -> str:
    return f'{what}: applied  {format_event(event)}'


def verb_stop(ctl: RigControl, options) -> int:
    """Sudden stop of mass m (section 6): xi2' := 0."""
    print(_applied('stop', ctl.send_input('disturbance/stop', Empty(), 'stop')))
    return 0


def _kick(ctl, options, topic, disturbance, unit_index):
    unit = ctl.units().labels[unit_index]
    event = ctl.send_input(topic, Vector3(x=options.x, y=options.y), disturbance)
    print(_applied(f'{disturbance} x={options.x:g} y={options.y:g} [{unit}]', event))
    return 0


def verb_impulse(ctl: RigControl, options) -> int:
    """Velocity kick: x on mass M, y on mass m."""
    return _kick(ctl, options, 'disturbance/impulse', 'impulse', 1)


def verb_displace(ctl: RigControl, options) -> int:
    """Displacement kick: x on mass M, y on mass m."""
    return _kick(ctl, options, 'disturbance/displacement', 'displacement', 0)


def verb_setpoint(ctl: RigControl, options) -> int:
    """Target drive velocity, reached at the rig's deceleration |a|."""
    unit = ctl.units().labels[1]
    event = ctl.send_input('drive_setpoint', Float64(data=options.velocity), 'setpoint')
    print(_applied(f'setpoint {options.velocity:g} [{unit}]', event))
    return 0


def verb_set(ctl: RigControl, options) -> int:
    """Set a parameter; print it and the ones the rig changed with it (law -> rho, D_star)."""
    names = ctl.rig_names()
    before = ctl.rig_values(names)
    ctl.rig_set(options.name, options.value)
    after = ctl.rig_values(names)
    print(f'{options.name} = {format_value(after[options.name])}')
    for name in names:
        if name != options.name and after[name] != before[name]:
            print(f'{name} = {format_value(after[name])}  (with it)')
    return 0


def verb_get(ctl: RigControl, options) -> int:
    """Print a parameter's value."""
    print(format_value(ctl.rig_values([options.name])[options.name]))
    return 0


def verb_params(ctl: RigControl, options) -> int:
    """Print every parameter with its value and description."""
    names = [n for n in ctl.rig_names() if options.all or not n.startswith('qos_overrides.')]
    values, descriptions = ctl.rig_values(names), ctl.rig_descriptions(names)
    width = max(map(len, names), default=0)
    for name in names:
        description = descriptions.get(name)
        print(f'{name:<{width}} = {format_value(values[name], quote=True)}'
              + (f'  # {description}' if description else ''))
    return 0


def _service(ctl, srv_type, service, request, what):
    response = ctl.call(srv_type, service, request)
    if not response.success:
        raise RigctlError(f'{ctl.rig}/{service} failed: {response.message}')
    print(f'{what}: {response.message}')
    return 0


def verb_reset(ctl: RigControl, options) -> int:
    """Back to the trivial solution at tau = 0."""
    return _service(ctl, Trigger, 'reset', Trigger.Request(), 'reset')


def verb_pause(ctl: RigControl, options) -> int:
    """Hold the rig (it keeps publishing its state)."""
    return _service(ctl, SetBool, 'pause', SetBool.Request(data=True), 'paused')


def verb_resume(ctl: RigControl, options) -> int:
    """Run the rig in real time again."""
    return _service(ctl, SetBool, 'pause', SetBool.Request(data=False), 'resumed')


def verb_step(ctl: RigControl, options) -> int:
    """Advance a paused rig N ticks."""
    if options.n < 1:
        raise RigctlError(f'step N needs N >= 1, got {options.n}', EXIT_USAGE)
    for _ in range(options.n):
        response = ctl.call(Trigger, 'step', Trigger.Request())
        if not response.success:
            raise RigctlError(f'{ctl.rig}/step failed: {response.message}')
    print(f'stepped {options.n} tick{"s" if options.n > 1 else ""}: {response.message}')
    return 0


def verb_record(ctl: RigControl, options) -> int:
    """Start (optionally to PATH) or stop the MCAP recording."""
    recording = ctl.rig_values(['record'])['record']
    if options.state == 'off':
        if options.path:
            raise RigctlError('record off takes no PATH', EXIT_USAGE)
        if not recording:
            print('not recording')
            return 0
        return _service(ctl, SetBool, 'record', SetBool.Request(data=False),
                        'recording finished')
    if recording:
        raise RigctlError(f'{ctl.rig} is already recording; rigctl record off first')
    if options.path:
        ctl.rig_set('record_path', os.path.abspath(options.path))
    return _service(ctl, SetBool, 'record', SetBool.Request(data=True), 'recording to')


def verb_events(ctl: RigControl, options) -> int:
    """Print each event as it happens, until Ctrl-C (or --count events)."""
    seen = []

    def show(event):
        seen.append(event)
        print(json.dumps(event) if options.json else format_event(event), flush=True)
    ctl.follow_events(show)
    while not ctl.stopping() and not (options.count and len(seen) >= options.count):
        ctl.spin_for(FRAME_S)
    return 0


def _instrument_names(quantities=QUANTITIES) -> list:
    return [f'instrument.{q}.{s}' for q in quantities for s in INSTRUMENT_OFF]


def _specs(values: dict) -> dict:
    """Return {quantity: {setting: value}} of instrument parameters' values."""
    specs = {}
    for name, value in values.items():
        _, quantity, setting = name.split('.')
        specs.setdefault(quantity, {})[setting] = value
    return specs


def _quantity(options) -> str:
    if options.quantity not in QUANTITIES:
        raise RigctlError(f'no instrument {options.quantity!r}; the quantities are '
                          f'{", ".join(QUANTITIES)}', EXIT_USAGE)
    return options.quantity


def verb_instrument(ctl: RigControl, options) -> int:
    """Show the instruments, or set settings of one (SETTING=VALUE ..., or off)."""
    if options.quantity is None:
        specs = _specs(ctl.rig_values(_instrument_names()))
        for quantity, spec in specs.items():
            on = instruments_text({quantity: spec})
            line = on if on != 'all off (exact)' else f'{quantity} off'
            fault = faults_text({quantity: spec})
            print(line + (f'; fault {fault.split(" ", 1)[1]}' if fault != 'none' else ''))
        return 0
    quantity = _quantity(options)
    if options.settings == ['off']:
        settings = [(k, v) for k, v in INSTRUMENT_OFF.items() if k not in ('fault', 'fault_value')]
    else:
        settings = []
        for item in options.settings:
            name, sep, value = item.partition('=')
            if not sep or name not in INSTRUMENT_OFF or name in ('fault', 'fault_value'):
                raise RigctlError(f'instrument {quantity}: {item!r} is not SETTING=VALUE with a '
                                  f'setting of {", ".join(list(INSTRUMENT_OFF)[:7])} (faults: '
                                  'rigctl fault)', EXIT_USAGE)
            settings.append((name, value))
        if not settings:
            raise RigctlError(f'instrument {quantity}: give SETTING=VALUE ... or off', EXIT_USAGE)
    for name, value in settings:
        ctl.rig_set(f'instrument.{quantity}.{name}', str(value))
    values = ctl.rig_values([f'instrument.{quantity}.{name}' for name, _ in settings])
    print(f'instrument {quantity}: ' + ', '.join(
        f'{n.rsplit(".", 1)[1]} = {format_value(v)}' for n, v in values.items()))
    return 0


def verb_fault(ctl: RigControl, options) -> int:
    """Switch a sensor fault of a quantity: none, stuck, dropout, offset VALUE, drift VALUE."""
    quantity = _quantity(options)
    if options.kind in ('offset', 'drift') and options.value is None:
        raise RigctlError(f'fault {quantity} {options.kind} needs its VALUE (the offset, or the '
                          "drift per second, in the rig's units)", EXIT_USAGE)
    if options.kind not in ('offset', 'drift') and options.value is not None:
        raise RigctlError(f'fault {quantity} {options.kind} takes no VALUE', EXIT_USAGE)
    if options.value is not None:
        ctl.rig_set(f'instrument.{quantity}.fault_value', options.value)
    ctl.rig_set(f'instrument.{quantity}.fault', options.kind)
    spec = _specs(ctl.rig_values(_instrument_names([quantity])))
    print(f'fault {quantity}: {faults_text(spec).split(" ", 1)[-1]}')
    return 0


def verb_watch(ctl: RigControl, options) -> int:
    """Show the rig live, ten frames a second, until Ctrl-C."""
    units = ctl.units()
    labels = units.labels if units.system == 'si' else ('', '', '')
    state = WatchState(ctl.rig, units.system, labels, units.omega0)
    sample = ctl.follow(state)
    state.on_parameters(ctl.rig_values(_instrument_names() + list(LIMITS)))
    with Live(render(state, time.monotonic()), console=Console(), auto_refresh=False) as live:
        while not ctl.stopping():
            ctl.spin_for(FRAME_S)
            sample()
            live.update(render(state, time.monotonic()), refresh=True)
    return 0


VERBS = {
    'stop': verb_stop, 'impulse': verb_impulse, 'displace': verb_displace,
    'setpoint': verb_setpoint, 'set': verb_set, 'get': verb_get, 'params': verb_params,
    'reset': verb_reset, 'pause': verb_pause, 'resume': verb_resume, 'step': verb_step,
    'record': verb_record, 'events': verb_events, 'watch': verb_watch,
    'instrument': verb_instrument, 'fault': verb_fault,
}
FOLLOWING = ('events', 'watch')   # they run until Ctrl-C, which ends them with exit code 0

UNITS_HELP = """\
Values are in the rig's units, its read-only parameter `units`: with units=si positions in m,
velocities in m/s, forces in N; with units=dimensionless the paper's xi, xi' and F (multiples of
X0 = R_S/k, X0 omega0 and R_S). Times: t is simulation time in s, tau = omega0 t. Events report
the rig's state and inputs dimensionless, as the rig does.

exit codes: 0 done; 1 the rig refused a value or an input, or a service failed (its reason is
printed); 2 a bad command line; 3 no rig found; 4 the rig did not answer or confirm within
--timeout; 130 interrupted. Ctrl-C ends events and watch with 0."""


def make_parser() -> argparse.ArgumentParser:
    """Return the command line: global options, then one verb (a usage error is one line)."""
    common = argparse.ArgumentParser(add_help=False)
    top = OneLineParser(
        prog='rigctl', description='Drive and watch the stickslip_ros rig without the ros2 '
        'command line.', epilog=UNITS_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    # The options are accepted before and after the verb.
    for parser, default in ((top, None), (common, argparse.SUPPRESS)):
        parser.add_argument('--rig', default='/rig' if default is None else default,
                            help="the rig node's full name (default /rig)")
        parser.add_argument('--timeout', type=float, default=5.0 if default is None else default,
                            help='seconds to find the rig and for each answer (default 5)')
    verbs = top.add_subparsers(dest='verb', metavar='VERB', required=True)

    def verb(name, help_text):
        return verbs.add_parser(name, help=help_text, description=help_text, parents=[common],
                                epilog=UNITS_HELP,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    verb('stop', "sudden stop of mass m (section 6): xi2' := 0")
    for name, what, unit in (('impulse', 'velocity kick', "m/s or xi'"),
                             ('displace', 'displacement', 'm or xi')):
        p = verb(name, f'{what}: X on mass M, Y on mass m [{unit}]')
        p.add_argument('x', type=float, metavar='X', help=f'{what} of mass M [{unit}]')
        p.add_argument('y', type=float, metavar='Y', help=f'{what} of mass m [{unit}]')
    p = verb('setpoint', "target drive velocity [m/s or xi'], reached at the deceleration |a|")
    p.add_argument('velocity', type=float, metavar='V')
    p = verb('set', "set a parameter (VALUE is parsed to the parameter's type)")
    p.add_argument('name', metavar='NAME')
    p.add_argument('value', metavar='VALUE')
    p = verb('get', "print a parameter's value")
    p.add_argument('name', metavar='NAME')
    p = verb('params', 'print every parameter, its value and description')
    p.add_argument('--all', action='store_true', help='with the qos_overrides.* parameters')
    verb('reset', 'back to the trivial solution at tau = 0')
    verb('pause', 'hold the rig (it keeps publishing its state)')
    verb('resume', 'run the rig in real time again')
    p = verb('step', 'advance a paused rig N ticks (default 1)')
    p.add_argument('n', type=int, nargs='?', default=1, metavar='N')
    p = verb('record', "start recording to MCAP (to PATH: the rig's record_path; relative to "
                       'this directory) or stop')
    p.add_argument('state', choices=('on', 'off'))
    p.add_argument('path', nargs='?', metavar='PATH')
    p = verb('events', 'print each event as it happens, until Ctrl-C')
    p.add_argument('--json', action='store_true', help="the rig's JSON, one object a line")
    p.add_argument('--count', type=int, default=0, metavar='N', help='end after N events')
    verb('watch', 'show the rig live (ten frames a second), until Ctrl-C')
    p = verb('instrument', 'show the instruments, or set settings of one: QUANTITY '
                           "SETTING=VALUE ... (noise, bias, drift, resolution in the rig's "
                           'units; sample_rate, bandwidth in Hz; latency in ticks), or '
                           'QUANTITY off')
    p.add_argument('quantity', nargs='?', metavar='QUANTITY',
                   help=', '.join(QUANTITIES))
    p.add_argument('settings', nargs='*', metavar='SETTING=VALUE')
    p = verb('fault', 'switch a sensor fault: QUANTITY none|stuck|dropout|offset V|drift V '
                      "(V in the rig's units; drift per second)")
    p.add_argument('quantity', metavar='QUANTITY', help=', '.join(QUANTITIES))
    p.add_argument('kind', choices=FAULTS)
    p.add_argument('value', nargs='?', metavar='V')
    return top


def main(args=None) -> int:
    """Run one verb against the rig; return the exit code."""
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    try:
        options = make_parser().parse_args(argv)
    except SystemExit as exc:        # --help (0) or a usage error (2, already printed)
        return exc.code
    if options.timeout <= 0:
        print(f'rigctl: error: --timeout must be > 0, got {options.timeout:g}', file=sys.stderr)
        return EXIT_USAGE
    rig = '/' + options.rig.strip('/')
    # A signal only sets `stop`: the verb's loop ends, and this thread tears down in order.
    with shutdown.requested_by_signals() as stop:
        context = Context()
        shutdown.init(args, context=context)
        node = executor = None
        try:
            node = RigControl(rig, options.timeout, stop, context=context)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            node.find_rig()
            return VERBS[options.verb](node, options)
        except RigctlError as exc:
            print(f'rigctl: error: {exc}', file=sys.stderr)
            return exc.code
        except BrokenPipeError:        # `rigctl events | head`: the reader has gone
            sys.stdout = open(os.devnull, 'w')
            return 0
        except (Interrupted, KeyboardInterrupt, ExternalShutdownException):
            if options.verb in FOLLOWING:
                return 0
            print('rigctl: interrupted', file=sys.stderr)
            return EXIT_INTERRUPTED
        finally:
            if executor is not None:
                executor.shutdown()
            if node is not None:
                node.destroy_node()
            context.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
