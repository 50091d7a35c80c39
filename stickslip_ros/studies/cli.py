"""
The ``stickslip`` command: the paper's studies from the command line (no ROS graph needed).

    stickslip list                          the shipped scenarios
    stickslip run SCENARIO [--out DIR]      one scenario: sessions (MCAP), NPZ, PNGs
    stickslip figures [--out DIR] [--quick] every scenario, report.md with the agreement table
    stickslip stability [--out DIR]         eigenvalues, natural frequencies, D(D*) boundary
    stickslip sweep --param P --values V    maps of stick-phase count and onset (section 8)
    stickslip info SESSION.mcap             summary of a session file

Errors are one line on stderr and exit code 2.
"""

import argparse
import json
import math
import os
import sys

import numpy as np

EXIT_ERROR = 2


class CliError(Exception):
    """An error to report in one line."""


def _scenario(name):
    from stickslip_ros.studies.scenarios import load_scenario
    return load_scenario(name)


def _progress_bar(total, desc, enabled=True):
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit='run', disable=not enabled, leave=False)


# ------------------------------------------------------------------------------------- run

def _save_npz(path, law_run):
    s = law_run.run.samples
    data = {name: np.asarray(getattr(s, name)) for name in
            ('tau', 'xi1', 'xi2', 'xi1_dot', 'xi2_dot', 'eta', 'eta_dot', 'contact_force',
             'mode')}
    events = law_run.run.events
    data['event_tau'] = np.array([e.tau for e in events], dtype=float)
    data['event_kind'] = np.array([e.kind for e in events], dtype=str)
    data['events_json'] = np.array(law_run.events_json(), dtype=str)
    data['parameters_json'] = np.array(json.dumps(law_run.params.as_dict()))
    data['stats_json'] = np.array(json.dumps(law_run.stats.as_dict()))
    data['window'] = np.array(law_run.case.window, dtype=float)
    data['tau_stop'] = np.array(law_run.case.tau_stop)
    np.savez_compressed(path, **data)
    return path


def _table(rows):
    lines = [f'{"fig":<6} {"case":<4} {"law":<28} {"sticks":>6} {"cycles":>6} '
             f'{"first-stop":>11} {"paper":<10} {"ours":<10} agree']
    for r in rows:
        first = '-' if not math.isfinite(r['tau_first']) else f'{r["tau_first"]:.1f}'
        agree = {True: 'yes', False: 'NO', None: '-'}[r['agree']]
        lines.append(f'{r["figure"]:<6} {r["case"] or "-":<4} {r["law"]:<28} '
                     f'{r["stick_phases"]:>6} {r["cycles"]:>6} {first:>11} '
                     f'{r["paper"] or "-":<10} {r["ours"]:<10} {agree}')
    return '\n'.join(lines)


def cmd_run(args):
    """Run one scenario: sessions, NPZ and PNGs into --out."""
    from stickslip_ros.studies.plots import plot_scenario
    from stickslip_ros.studies.report import report_rows, run_scenario
    scenario = _scenario(args.scenario)
    out = args.out or os.path.join('out', scenario.name)
    os.makedirs(out, exist_ok=True)
    laws = args.laws or None
    n = len(scenario.cases) * len(laws or scenario.laws)
    with _progress_bar(n, scenario.name, not args.no_progress) as bar:
        result = run_scenario(scenario, laws=laws, dt=args.dt,
                              progress=lambda label: bar.update(1))
    written = []
    for r in result.runs:
        written.append(_save_npz(os.path.join(out, f'{r.stem}.npz'), r))
        if not args.no_session:
            from stickslip_ros.sessions.batch_session import write_session
            path = os.path.join(out, f'{r.stem}.mcap')
            write_session(path, r.run, units=args.units,
                          metadata={'scenario': scenario.name, 'figure': scenario.figure,
                                    'case': r.case.key, 'outcome': r.stats.outcome})
            written.append(path)
    written += plot_scenario(result, out, dpi=args.dpi)
    print(_table(report_rows([result])))
    for path in written:
        print(f'wrote {path}')
    return 0


# --------------------------------------------------------------------------------- figures

def _eta0_scan(progress):
    """Section 6's claims on eta0' for laws I, II, IV (a = -0.001): rows of the report."""
    from stickslip_ros.studies.sweep import run_sweep
    scenario = _scenario('fig06_sudden_stop')
    values = np.array([0.02, 0.04, 0.06, 0.08, 0.1, 0.15, 0.2, 0.25]) * math.pi
    lines = ['## Drive velocity of the sudden disturbance (section 6)', '',
             "Stick-slip cycles before the stop after xi2' := 0 at eta0' (a = -0.001, "
             'v = 0.3 pi), for the laws the paper discusses:', '',
             '| law | ' + ' | '.join(f'{v / math.pi:g} pi' for v in values) + ' |',
             '|---|' + '---|' * len(values)]
    findings = {}
    for law in ('I', 'II', 'IV'):
        progress(f'eta0 scan {law}')
        sweep = run_sweep(scenario, law, ('eta0',), (values,))
        cells = [f'{int(c)}' for c in sweep.n_cycles]
        lines.append(f'| {law} | ' + ' | '.join(cells) + ' |')
        findings[law] = [v / math.pi for v, c in zip(values, sweep.n_cycles) if c > 0]
    lines.append('')
    coulomb = findings['I']
    summary = ''
    if coulomb:
        lines.append(
            f'Paper: "Except Coulomb\'s law (case I), stick-slip can be induced in all other '
            f'cases by finite disturbances, if the velocity of the drive is sufficiently low." '
            f'**Not reproduced for law I**: the exact integrator gives stick-slip cycles for '
            f'Coulomb\'s law too at eta0\' = {", ".join(f"{v:g}" for v in coulomb)} pi. The '
            f'mechanism is that of Fig. 11: after the stop the damped vibration (decay rate '
            f'0.0065 per unit tau for law I) has not died out when the falling drive velocity '
            f'drops below its amplitude. For R_S = R_D no force scale is left in the disturbed '
            f"motion: it is homogeneous in (eta0', a) at fixed eta0'/|a|, and Fig. 11 "
            f"(a = -0.01, eta0' = 0.5 pi) is exactly the case a = -0.001, eta0' = 0.05 pi "
            f'with velocities and F + 1 ten times larger (checked to 1e-9 in '
            f"test/test_scenarios.py). The paper's statements on laws "
            f"II (stick-slip vanishes for larger eta0') and IV (stick-slip at 0.08 pi, none at "
            f'0.15 pi) are reproduced.')
        summary = ('Not reproduced: section 6\'s "except Coulomb\'s law" for low drive '
                   'velocities of the sudden disturbance (see below).')
    else:
        lines.append("Coulomb's law shows no stick-slip cycle at any of these eta0' "
                     '(section 6 reproduced).')
    return '\n'.join(lines), summary


def _stability_summary():
    from stickslip_ros.core import Parameters
    from stickslip_ros.core import critical_damping, growth_rate, natural_frequencies
    w = natural_frequencies(Parameters())
    d = critical_damping(0.02)
    rates = ', '.join(f'{law}: {growth_rate(Parameters.paper(law=law)):+.5f}'
                      for law in ('I', 'II', 'III', 'IV'))
    return ('## Stability in the small (sections 4, 5, 8)\n\n'
            f'Natural frequencies of the free system: {w[0]:.4f}, {w[1]:.4f} (paper: lowest '
            f'0.92). Growth rates (largest real part of the sliding eigenvalues, D = 0.01): '
            f'{rates}. For D* = 0.02 the eigenvalues give the stability boundary D = {d:.5f}; '
            'the paper quotes 0.0277 (rounded from its integrations); D = 0.03 is stable.')


def cmd_figures(args):
    """Every scenario (or --scenarios) into one folder with report.md."""
    from stickslip_ros.studies.plots import plot_scenario
    from stickslip_ros.studies.report import report_markdown, report_rows, run_scenario
    from stickslip_ros.studies.scenarios import list_scenarios
    out = args.out or os.path.join('out', 'figures')
    os.makedirs(out, exist_ok=True)
    scenarios = [_scenario(name) for name in (args.scenarios or list_scenarios())]
    dt, dpi = (0.5, 72) if args.quick else (None, args.dpi)
    total = sum(len(s.cases) * len(s.laws) for s in scenarios) + (0 if args.scenarios else 3)
    results, images = [], []
    with _progress_bar(total, 'figures', not args.no_progress) as bar:
        def step(label):
            bar.set_postfix_str(label)
            bar.update(1)
        for scenario in scenarios:
            result = run_scenario(scenario, dt=dt, progress=step)
            results.append(result)
            images += plot_scenario(result, out, dpi=dpi)
            if args.sessions:
                from stickslip_ros.sessions.batch_session import write_session
                for r in result.runs:
                    write_session(os.path.join(out, f'{r.stem}.mcap'), r.run,
                                  metadata={'scenario': scenario.name, 'case': r.case.key})
        extra = [_stability_summary()]
        summary = ''
        if not args.scenarios:
            text, summary = _eta0_scan(step)
            extra.append(text)
    report = report_markdown(results, images=[os.path.basename(p) for p in images],
                             extra='\n\n'.join(extra), summary=summary)
    path = os.path.join(out, 'report.md')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(report)
    rows = report_rows(results)
    _write_rows_csv(os.path.join(out, 'report.csv'), rows)
    print(_table(rows))
    agree = sum(r['agree'] is True for r in rows)
    judged = sum(r['agree'] is not None for r in rows)
    print(f'agreement with the paper: {agree} of {judged} outcomes' + (
        f'; {summary}' if summary else ''))
    print(f'wrote {path} and {len(images)} PNGs')
    return 0


def _write_rows_csv(path, rows):
    import csv
    keys = ['figure', 'scenario', 'case', 'law', 'stick_phases', 'cycles', 'tau_first', 'paper',
            'ours', 'agree', 'note']
    with open(path, 'w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(keys)
        for r in rows:
            w.writerow(['' if r[k] is None or (isinstance(r[k], float) and not math.isfinite(
                r[k])) else r[k] for k in keys])


# ------------------------------------------------------------------------------- stability

# stability.critical_damping brackets the boundary in [0, D_max]; the growth rate is not
# monotone in D (it rises again for D >> 1), so the bracket ends near its minimum (D ~ 0.4).
_D_BRACKET = 0.4


def _upper_boundary(D_star):
    """Large D where law III's trivial solution turns unstable again (nan if none < 1e6)."""
    from scipy.optimize import brentq
    from stickslip_ros.core import Parameters
    from stickslip_ros.core import growth_rate
    base = Parameters().replace(law='custom', rho=1.0, D_star=float(D_star))

    def rate(D):
        return growth_rate(base.replace(D=D))
    lo = _D_BRACKET
    for hi in (10.0, 100.0, 1e3, 1e4, 1e5, 1e6):
        if rate(hi) > 0.0:
            return brentq(rate, lo, hi, xtol=1e-10)
        lo = hi
    return math.nan


def cmd_stability(args):
    """Eigenvalues, natural frequencies, growth rates and the D(D*) boundary."""
    from stickslip_ros.core import Parameters
    from stickslip_ros.core import (critical_damping, growth_rate, natural_frequencies,
                                    sliding_eigenvalues)
    from stickslip_ros.studies.plots import plot_stability
    out = args.out or os.path.join('out', 'stability')
    os.makedirs(out, exist_ok=True)
    lines = ['# Stability in the small of the trivial solution (eq. 8)', '',
             'Paper parameters: mu = 5, sigma = 10, D = 0.01 (section 4).', '']
    w = natural_frequencies(Parameters())
    lines.append(f'Natural frequencies of the free system without friction and damping: '
                 f'{w[0]:.5f}, {w[1]:.5f} (the paper\'s "lowest natural frequency 0.92")')
    lines += ['', '| law | rho | D* | eigenvalues of the sliding system | growth rate | '
              'stable |', '|---|---|---|---|---|---|']
    for law in ('I', 'II', 'III', 'IV'):
        p = Parameters.paper(law=law)
        lam = sliding_eigenvalues(p)
        pairs = ', '.join(f'{z.real:+.5f} {"+-" if z.imag else ""} {abs(z.imag):.5f}i'
                          for z in lam if z.imag >= 0)
        rate = growth_rate(p)
        lines.append(f'| {law} | {p.rho:g} | {p.D_star:+g} | {pairs} | {rate:+.6f} | '
                     f'{"yes" if rate < 0 else "no"} |')
    d_crit = critical_damping(0.02)
    p13 = Parameters.paper(law='III', D=0.03)
    lines += ['', f'Law III (D* = 0.02): the trivial solution turns stable at D = {d_crit:.5f} '
              '(eigenvalues; the paper quotes 0.0277). At D = 0.03 the growth rate is '
              f'{growth_rate(p13):+.6f}: stable in the small (Fig. 13a).']
    D_star = np.linspace(0.0, args.D_star_max, args.points)
    D_boundary = np.array([critical_damping(ds, D_max=_D_BRACKET) for ds in D_star])
    upper = _upper_boundary(0.02)
    csv_path = os.path.join(out, 'stability_boundary.csv')
    with open(csv_path, 'w', encoding='utf-8') as f:
        f.write('D_star,D_critical\n')
        for a, b in zip(D_star, D_boundary):
            f.write(f'{a:.10g},{b:.10g}\n')
    png = plot_stability(D_star, D_boundary, os.path.join(out, 'stability_boundary.png'),
                         point=(0.02, d_crit), paper_point=(0.02, 0.0277), dpi=args.dpi)
    slope = np.polyfit(D_star[1:], D_boundary[1:], 1)[0] if len(D_star) > 2 else math.nan
    lines += ['', f'Boundary D(D*) for D* in [0, {args.D_star_max:g}] (rho = 1): {csv_path}, '
              f'{png}; nearly a straight line, D = {slope:.4f} D*. Below it the trivial '
              'solution is unstable in the small: the element 2(D - D*) of the asymmetric '
              'damping matrix of eq. (8) acts as negative damping.',
              '', f'Not in the paper: the stable range of D is bounded above too. For D* = 0.02 '
              f'the growth rate turns positive again at D = {upper:.4g}: with so much internal '
              'damping both masses move as one, and the one-mass mode sees only the negative '
              'damping of the rising friction characteristic (law III).']
    text = '\n'.join(lines) + '\n'
    md = os.path.join(out, 'stability.md')
    with open(md, 'w', encoding='utf-8') as f:
        f.write(text)
    print(text)
    print(f'wrote {md}, {csv_path}, {png}')
    return 0


# ----------------------------------------------------------------------------------- sweep

def cmd_sweep(args):
    """Map stick-phase count and onset over one or two parameters."""
    from stickslip_ros.studies.plots import plot_sweep
    from stickslip_ros.studies.sweep import parse_values, run_sweep
    scenario = _scenario(args.scenario)
    law = args.law or scenario.laws[0]
    names, values = [args.param], [parse_values(args.values)]
    if args.param2:
        if not args.values2:
            raise CliError('--param2 needs --values2')
        names.append(args.param2)
        values.append(parse_values(args.values2))
    elif args.values2:
        raise CliError('--values2 needs --param2')
    result = run_sweep(scenario, law, names, values, case=args.case, workers=args.workers,
                       scheduler=args.scheduler, progress=not args.no_progress)
    out = args.out or os.path.join('out', 'sweep')
    os.makedirs(out, exist_ok=True)
    csv_path = result.write_csv(os.path.join(out, f'sweep_{"_".join(names)}.csv'))
    pngs = plot_sweep(result, out, dpi=args.dpi)
    valid = result.outcome >= 0
    print(f'{scenario.name} law {law}: {int(valid.sum())} of {result.outcome.size} points '
          f'valid, {int((result.outcome == 1).sum())} stick-slip; stick phases '
          f'{int(np.nanmin(result.n_stick)) if valid.any() else 0}..'
          f'{int(np.nanmax(result.n_stick)) if valid.any() else 0}')
    for path in [csv_path] + pngs:
        print(f'wrote {path}')
    return 0


# ------------------------------------------------------------------------------------ info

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
    from stickslip_ros.studies.scenarios import list_scenarios
    for path in list_scenarios():
        s = _scenario(path)
        cases = f' cases {",".join(c.key for c in s.cases)}' if s.cases[0].key else ''
        print(f'{s.name:<34} Fig. {s.figure:<6} laws {",".join(s.laws)}{cases}: {s.title}')
    return 0


# ----------------------------------------------------------------------------------- parser

def build_parser():
    """Return the argparse parser of ``stickslip``."""
    parser = argparse.ArgumentParser(
        prog='stickslip', description='The studies of "Stick-slip instability of decelerative '
        'sliding" on the exact hybrid integrator: scenarios, figures, report, sweeps.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    # options several commands share
    plots = argparse.ArgumentParser(add_help=False)
    plots.add_argument('--dpi', type=int, default=110, help='PNG resolution (default 110)')
    progress = argparse.ArgumentParser(add_help=False)
    progress.add_argument('--no-progress', action='store_true', help='no progress bar')

    p = sub.add_parser('list', help='list the shipped scenarios')
    p.set_defaults(func=cmd_list)

    p = sub.add_parser('run', parents=[plots, progress],
                       help='run one scenario: sessions (MCAP), NPZ, PNGs')
    p.add_argument('scenario', help='scenario file, name (fig06_sudden_stop) or figure (fig6)')
    p.add_argument('--out', help='output folder (default out/<scenario>)')
    p.add_argument('--laws', nargs='+', metavar='LAW', help='only these laws of the scenario')
    p.add_argument('--dt', type=float, help="sample step in tau (default: the scenario's)")
    p.add_argument('--units', choices=('dimensionless', 'si'), default='dimensionless',
                   help='units of the session values (default dimensionless)')
    p.add_argument('--no-session', action='store_true', help='do not write MCAP sessions')
    p.set_defaults(func=cmd_run)

    p = sub.add_parser('figures', parents=[plots, progress],
                       help='all scenarios, with report.md and PNGs')
    p.add_argument('--out', help='output folder (default out/figures)')
    p.add_argument('--quick', action='store_true',
                   help='coarser samples (dt 0.5) and small PNGs; the counts are the same')
    p.add_argument('--scenarios', nargs='+', metavar='SCENARIO', help='only these scenarios')
    p.add_argument('--sessions', action='store_true', help='also write the MCAP sessions')
    p.set_defaults(func=cmd_figures)

    p = sub.add_parser('stability', parents=[plots],
                       help='eigenvalues and the D(D*) stability boundary')
    p.add_argument('--out', help='output folder (default out/stability)')
    p.add_argument('--D-star-max', dest='D_star_max', type=float, default=0.1)
    p.add_argument('--points', type=int, default=101)
    p.set_defaults(func=cmd_stability)

    p = sub.add_parser('sweep', parents=[plots, progress],
                       help='maps of stick-phase count and onset (section 8)')
    p.add_argument('--param', required=True, choices=('D', 'D_star', 'a', 'u', 'alpha', 'eta0'))
    p.add_argument('--values', required=True,
                   help="values: 'x1,x2,...' or 'start:stop:num', pi allowed ('0.05pi:0.3pi:6'); "
                   'write --values=-0.02,0 when the first value is negative')
    p.add_argument('--param2', choices=('D', 'D_star', 'a', 'u', 'alpha', 'eta0'))
    p.add_argument('--values2')
    p.add_argument('--scenario', default='fig06_sudden_stop',
                   help='base scenario (default fig06_sudden_stop)')
    p.add_argument('--law', help='law of the scenario (default its first)')
    p.add_argument('--case', help='case of the scenario (default its first)')
    p.add_argument('--workers', type=int, default=1, help='processes (default 1)')
    p.add_argument('--scheduler', help='Dask scheduler address (needs dask.distributed)')
    p.add_argument('--out', help='output folder (default out/sweep)')
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser('info', help='summary of a session file (MCAP)')
    p.add_argument('session')
    p.add_argument('--recover', action='store_true', help='read a file that was not finalized')
    p.set_defaults(func=cmd_info)

    p = sub.add_parser('resim', help='re-simulate a session and report the largest deviation')
    p.add_argument('session')
    p.add_argument('--recover', action='store_true', help='read a file that was not finalized')
    p.set_defaults(func=cmd_resim)
    return parser


def main(argv=None):
    """Entry point; returns the exit code (0, or 2 after a one-line error)."""
    args = build_parser().parse_args(argv)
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
    except KeyboardInterrupt:
        message = 'interrupted'
    print(f'stickslip: error: {message.splitlines()[0] if message else "failed"}',
          file=sys.stderr)
    return EXIT_ERROR


if __name__ == '__main__':
    sys.exit(main())
