"""
The ``stickslip`` command: the paper's studies from the command line (no ROS graph needed).

    stickslip list                          the shipped scenarios
    stickslip run SCENARIO [--out DIR]      one scenario: sessions (MCAP), NPZ, figures
    stickslip figures [--out DIR] [--quick] every scenario, report.md with the agreement table
    stickslip stability [--out DIR]         eigenvalues, natural frequencies, D(D*) boundary
    stickslip sweep --param P --values V    maps of stick-slip cycles and onset (section 8)
    stickslip info SESSION.mcap             summary of a session file
    stickslip resim SESSION.mcap            re-simulate a session, report the deviation

This module parses and prints; the studies are computed by the other modules of
``stickslip_ros.studies``.  Errors are one line on stderr and exit code 2; Ctrl-C is exit
code 130 (a sweep writes what finished first).
"""

import argparse
import math
import os
import sys

from stickslip_ros.cli_parser import EXIT_USAGE, OneLineParser

EXIT_ERROR = EXIT_USAGE      # every error's code, a usage error's too
EXIT_INTERRUPTED = 130


class CliError(Exception):
    """An error to report in one line."""


# ------------------------------------------------------------------------ argument types

def _number(kind, low, inclusive, what):
    """Return an argparse type: a ``kind`` number above ``low``, else a one-line reason."""
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected {"an integer" if kind is int else "a number"} ({what}), got '
                f'{text!r}') from None
        if not math.isfinite(value) or (value < low if inclusive else value <= low):
            raise argparse.ArgumentTypeError(
                f'must be {">=" if inclusive else ">"} {low:g} ({what}), got {text}')
        return value
    return parse


def _formats(text):
    from stickslip_ros.studies.plot_style import parse_formats
    try:
        return parse_formats(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _progress_bar(total, desc, enabled=True):
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit='task', disable=not enabled, leave=False)


def _scenario(name):
    from stickslip_ros.studies.scenarios import load_scenario
    return load_scenario(name)


# ------------------------------------------------------------------------------ commands

def cmd_run(args):
    """Run one scenario: sessions, NPZ and figures into --out."""
    from stickslip_ros.studies.plots import plot_scenario
    from stickslip_ros.studies.report import outcome_rows, outcome_table
    from stickslip_ros.studies.runs import run_scenario, save_npz, session_metadata
    scenario = _scenario(args.scenario)
    out = args.out or os.path.join('out', scenario.name)
    os.makedirs(out, exist_ok=True)
    n = len(scenario.cases) * len(args.laws or scenario.laws)
    with _progress_bar(n, scenario.name, not args.no_progress) as bar:
        result = run_scenario(scenario, laws=args.laws, dt=args.dt,
                              progress=lambda label: bar.update(1))
    written = []
    for r in result.runs:
        written.append(save_npz(os.path.join(out, f'{r.stem}.npz'), r))
        if not args.no_session:
            from stickslip_ros.sessions.batch_session import write_session
            path = os.path.join(out, f'{r.stem}.mcap')
            write_session(path, r.run, units=args.units, metadata=session_metadata(r))
            written.append(path)
    written += plot_scenario(result, out, formats=args.format, dpi=args.dpi)
    print(outcome_table(outcome_rows(result)))
    for path in written:
        print(f'wrote {path}')
    return 0


def cmd_figures(args):
    """Every scenario (or --scenarios) into one folder with report.md."""
    from stickslip_ros.studies.evidence import EVIDENCE
    from stickslip_ros.studies.figures import make_figures
    from stickslip_ros.studies.report import outcome_table
    if args.scenarios:
        for name in args.scenarios:
            _scenario(name)          # an unknown name is an error before any work starts
    dt, dpi, formats = (0.5, 72, ('png',)) if args.quick else (None, args.dpi, args.format)
    total = (len(args.scenarios) if args.scenarios else
             len(_scenarios()) + len(EVIDENCE))
    with _progress_bar(total, 'figures', not args.no_progress) as bar:
        def step(label):
            bar.set_postfix_str(label)
            bar.update(1)
        result = make_figures(args.out or os.path.join('out', 'figures'), args.scenarios,
                              formats=formats, dpi=dpi, dt=dt, sessions=args.sessions,
                              workers=args.workers, progress=step)
    print(outcome_table(result.rows))
    if result.claims:
        width = max(len(c.key) for c in result.claims)
        print('\nstatements of sections 4-8:')
        for n, c in enumerate(result.claims, 1):
            print(f'{n:>3} {c.section:<2} {c.key:<{width}} {c.verdict}')
    print(f'agreement with the paper: {result.agreement}')
    figures = [f for f in result.files if f.endswith(tuple(f'.{x}' for x in formats))]
    from stickslip_ros.studies.outcome import plural
    print(f'wrote {result.report}, its CSV tables and {plural(len(figures), "figure file")} '
          f'({", ".join(formats)})')
    return 0


def _scenarios():
    from stickslip_ros.studies.scenarios import list_scenarios
    return list_scenarios()


def cmd_stability(args):
    """Eigenvalues, natural frequencies, growth rates and the D(D*) boundary."""
    from stickslip_ros.studies.plots import plot_stability
    from stickslip_ros.studies.stability_study import (PAPER_CRITICAL_DAMPING,
                                                       stability_markdown, stability_study)
    out = args.out or os.path.join('out', 'stability')
    os.makedirs(out, exist_ok=True)
    study = stability_study(args.D_star_max, args.points)
    csv_path = os.path.join(out, 'stability_boundary.csv')
    with open(csv_path, 'w', encoding='utf-8') as f:
        f.write('D_star,D_critical\n')
        f.writelines(f'{a:.10g},{b:.10g}\n' for a, b in zip(study.D_star, study.D_boundary))
    images = plot_stability(study.D_star, study.D_boundary,
                            os.path.join(out, 'stability_boundary'),
                            point=(0.02, study.critical_damping),
                            paper_point=(0.02, PAPER_CRITICAL_DAMPING), formats=args.format,
                            dpi=args.dpi)
    text = stability_markdown(study, csv_path, ', '.join(images))
    md = os.path.join(out, 'stability.md')
    with open(md, 'w', encoding='utf-8') as f:
        f.write(text)
    print(text)
    print(f'wrote {md}, {csv_path}, {", ".join(images)}')
    return 0


def cmd_sweep(args):
    """Map stick-slip cycles and onset over one or two parameters."""
    from stickslip_ros.studies.sweep import caveats, parse_values
    from stickslip_ros.studies.sweep_exec import run_sweep
    scenario = _scenario(args.scenario)
    names, values = [args.param], [parse_values(args.values)]
    if args.param2:
        if not args.values2:
            raise CliError('--param2 needs --values2')
        names.append(args.param2)
        values.append(parse_values(args.values2, '--values2'))
    elif args.values2:
        raise CliError('--values2 needs --param2')
    law = args.law or scenario.laws[0]
    result = run_sweep(scenario, law, names, values, case=args.case, workers=args.workers,
                       scheduler=args.scheduler, progress=not args.no_progress)
    out = args.out or os.path.join('out', 'sweep')
    os.makedirs(out, exist_ok=True)
    csv_path = result.write_csv(os.path.join(out, f'sweep_{"_".join(names)}.csv'))
    counts = result.counts()
    done = counts['sliding'] + counts['stick_slip'] + counts['invalid']
    if result.interrupted:
        print(f'stickslip: interrupted: {done} of {sum(counts.values())} points done; wrote '
              f'them to {csv_path} (the others are not_run)', file=sys.stderr)
        return EXIT_INTERRUPTED
    from stickslip_ros.studies.sweep_plots import plot_sweep     # matplotlib: only now
    images = plot_sweep(result, out, formats=args.format, dpi=args.dpi)
    cycles = result.n_cycles[result.outcome == 'stick_slip']
    span = f'; stick-slip cycles {int(cycles.min())}..{int(cycles.max())}' if cycles.size else ''
    print(f'{scenario.name}, law {law}: {sum(counts.values())} points: '
          f'{counts["stick_slip"]} stick-slip, {counts["sliding"]} sliding, '
          f'{counts["invalid"]} invalid{span}')
    for reason, n in result.reasons().most_common():
        print(f'  invalid ({n}): {reason}')
    for note in caveats(result):
        print(f'  note: {note}')
    for path in [csv_path] + images:
        print(f'wrote {path}')
    return 0


def cmd_info(args):
    """Print the summary of a session file."""
    from stickslip_ros.sessions import info
    print(info(args.session, recover=args.recover))
    return 0


def cmd_resim(args):
    """Re-simulate a session from its recorded parameters and inputs; exit 1 if it deviates."""
    from stickslip_ros.sessions.resim import resimulate
    report = resimulate(args.session, recover=args.recover)
    print(report)
    return 0 if report.ok else 1


def cmd_list(args):
    """List the shipped scenarios."""
    for path in _scenarios():
        s = _scenario(path)
        cases = f' cases {",".join(c.key for c in s.cases)}' if s.cases[0].key else ''
        print(f'{s.name:<34} Fig. {s.figure:<6} laws {",".join(s.laws)}{cases}: {s.title}')
    return 0


def cmd_identify(args):
    """Identify the model's parameters from a measured session (MCAP or CSV)."""
    from stickslip_ros.studies import identify_io
    from stickslip_ros.studies.identify import identify, IdentifyError, SIGNALS
    scales = {'m': args.m, 'k': args.k, 'R_S': args.R_S}
    use = tuple(s.strip() for s in args.signals.split(',')) if args.signals else SIGNALS
    unknown = [s for s in use if s not in SIGNALS]
    if unknown:
        raise IdentifyError(f'--signals: unknown {", ".join(unknown)} (of {", ".join(SIGNALS)})')
    if args.session.lower().endswith('.csv'):
        if not args.units:
            raise IdentifyError('a CSV needs its units: --units time=s,x2=m,x2_dot=m/s,'
                                'contact_force=N,drive_velocity=m/s (or tau, X0, X0w0, R_S)')
        measurement = identify_io.read_csv(args.session, identify_io.parse_units(args.units),
                                           scales, use)
    else:
        measurement = identify_io.read_session(args.session, scales, use)
    result = identify(measurement, seed=args.seed, workers=args.workers,
                      scheduler=args.scheduler, search=args.search)
    out = args.out or os.path.join('out', 'identify')
    os.makedirs(out, exist_ok=True)
    text = identify_io.report(result)
    written = []
    if result.params is not None:
        written.append(identify_io.write_yaml(result, os.path.join(out, 'fitted.yaml'),
                                              result.scales or measurement.scales))
        written += identify_io.plot(result, os.path.join(out, 'identify'), args.format,
                                    args.dpi)
    path = os.path.join(out, 'identify.md')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text + '\n')
    print(text)
    for name in [path] + written:
        print(f'wrote {name}')
    return 0


def add_identify(sub, plots, workers):
    """Register ``stickslip identify``."""
    p = sub.add_parser('identify', parents=[plots, workers],
                       help="fit the paper's model to a measured session (MCAP or CSV)")
    p.add_argument('session', help='session MCAP the rig recorded, or a CSV with a header')
    p.add_argument('--units', help='CSV column units: time=s,x2=mm,x2_dot=mm/s,'
                   'contact_force=N,drive_velocity=mm/s (tau, X0, X0w0, R_S: dimensionless)')
    p.add_argument('--m', type=_number(float, 0.0, False, 'm'), help='mass m [kg]')
    p.add_argument('--k', type=_number(float, 0.0, False, 'k'), help='spring k [N/m]')
    p.add_argument('--R-S', dest='R_S', type=_number(float, 0.0, False, 'R_S'),
                   help='static friction threshold R_S [N]')
    p.add_argument('--signals', help='use only these: x2,x2_dot,contact_force,drive_velocity')
    p.add_argument('--search', choices=('always', 'auto', 'never'), default='always',
                   help='global search: always (default), auto (only after a misfit), never')
    p.add_argument('--scheduler', help='Dask scheduler address for the search, '
                   'e.g. tcp://host:8786')
    p.add_argument('--seed', type=int, default=0, help='seed of the search and the bootstrap')
    p.add_argument('--out', help='output folder (default out/identify)')
    # the figure formats are the shared parent's (its action: a default set here would be
    # every subcommand's)
    p.set_defaults(func=cmd_identify)


# -------------------------------------------------------------------------------- parser

def build_parser():
    """Return the argparse parser of ``stickslip``."""
    from stickslip_ros.studies.sweep import PARAMETERS     # the sweep's axes: the one table's
    parser = OneLineParser(
        prog='stickslip', description='The studies of "Stick-slip instability of decelerative '
        'sliding" on the exact hybrid integrator: scenarios, figures, report, sweeps.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    plots = OneLineParser(add_help=False)
    plots.add_argument('--dpi', type=_number(int, 1, True, 'PNG resolution'), default=200,
                       help='PNG resolution in dots per inch (default 200)')
    plots.add_argument('--format', type=_formats, default=('png', 'pdf'),
                       help='figure formats, comma-separated: png, pdf, svg (default png,pdf)')
    progress = OneLineParser(add_help=False)
    progress.add_argument('--no-progress', action='store_true', help='no progress bar')
    workers = OneLineParser(add_help=False)
    workers.add_argument('--workers', type=_number(int, 1, True, 'worker processes'),
                         default=2, help='worker processes (default 2)')

    p = sub.add_parser('list', help='list the shipped scenarios')
    p.set_defaults(func=cmd_list)

    p = sub.add_parser('run', parents=[plots, progress],
                       help='run one scenario: sessions (MCAP), NPZ, figures')
    p.add_argument('scenario', help='scenario file, name (fig06_sudden_stop) or figure (fig6)')
    p.add_argument('--out', help='output folder (default out/<scenario>)')
    p.add_argument('--laws', nargs='+', metavar='LAW', help='only these laws of the scenario')
    p.add_argument('--dt', type=_number(float, 0.0, False, 'the sample step in tau'),
                   help="sample step in tau (default: the scenario's)")
    p.add_argument('--units', choices=('dimensionless', 'si'), default='dimensionless',
                   help='units of the session values (default dimensionless)')
    p.add_argument('--no-session', action='store_true', help='do not write MCAP sessions')
    p.set_defaults(func=cmd_run)

    p = sub.add_parser('figures', parents=[plots, progress, workers],
                       help='all scenarios, with report.md and the figures')
    p.add_argument('--out', help='output folder (default out/figures)')
    p.add_argument('--quick', action='store_true',
                   help='coarser samples (dt 0.5), small PNGs only; the counts are the same')
    p.add_argument('--scenarios', nargs='+', metavar='SCENARIO', help='only these scenarios')
    p.add_argument('--sessions', action='store_true', help='also write the MCAP sessions')
    p.set_defaults(func=cmd_figures)

    p = sub.add_parser('stability', parents=[plots],
                       help='eigenvalues and the D(D*) stability boundary')
    p.add_argument('--out', help='output folder (default out/stability)')
    p.add_argument('--D-star-max', dest='D_star_max', default=0.1,
                   type=_number(float, 0.0, False, 'the largest D* of the boundary'))
    p.add_argument('--points', type=_number(int, 2, True, 'points of the boundary'),
                   default=101)
    p.set_defaults(func=cmd_stability)

    p = sub.add_parser('sweep', parents=[plots, progress, workers],
                       help='maps of stick-slip cycles and onset (section 8)')
    p.add_argument('--param', required=True, choices=PARAMETERS)
    p.add_argument('--values', required=True,
                   help="values: 'x1,x2,...' or 'start:stop:num', pi allowed ('0.05pi:0.3pi:6'); "
                   'write --values=-0.02,0 when the first value is negative')
    p.add_argument('--param2', choices=PARAMETERS)
    p.add_argument('--values2')
    p.add_argument('--scenario', default='fig06_sudden_stop',
                   help='base scenario (default fig06_sudden_stop)')
    p.add_argument('--law', help='law of the scenario (default its first)')
    p.add_argument('--case', help='case of the scenario (default its first)')
    p.add_argument('--scheduler', help='Dask scheduler address, e.g. tcp://host:8786')
    p.add_argument('--out', help='output folder (default out/sweep)')
    p.set_defaults(func=cmd_sweep)

    for name, help_text, func in (
            ('info', 'summary of a session file (MCAP)', cmd_info),
            ('resim', 're-simulate a session and report the largest deviation', cmd_resim)):
        p = sub.add_parser(name, help=help_text)
        p.add_argument('session')
        p.add_argument('--recover', action='store_true',
                       help='read a file that was not finalized')
        p.set_defaults(func=func)
    add_identify(sub, plots, workers)
    return parser


def _terminate(signum, frame):
    raise KeyboardInterrupt      # SIGTERM stops as Ctrl-C does: what finished is kept


def main(argv=None):
    """Entry point; returns the exit code (0, 2 after a one-line error, 130 on Ctrl-C)."""
    try:
        return _main(argv)
    except KeyboardInterrupt:     # also inside the imports a command starts with
        print('stickslip: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv):
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:       # --help (0) or a usage error (2, already printed)
        return exc.code
    if argv is None and args.command == 'sweep':
        import signal
        signal.signal(signal.SIGTERM, _terminate)
    from stickslip_ros.sessions import SessionError
    from stickslip_ros.studies.scenarios import ScenarioError
    from stickslip_ros.studies.sweep import SweepError
    try:
        return args.func(args)
    except (CliError, ScenarioError, SweepError, SessionError) as exc:
        message = str(exc)
    except BrokenPipeError:      # output piped into `head`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:
        message = f'{exc.filename + ": " if exc.filename else ""}{exc.strerror or exc}'
    except ValueError as exc:
        message = str(exc)
    print(f'stickslip: error: {message.splitlines()[0] if message else "failed"}',
          file=sys.stderr)
    return EXIT_ERROR


if __name__ == '__main__':
    sys.exit(main())
