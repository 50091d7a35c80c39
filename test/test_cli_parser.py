"""
The one argument parser of the commands (stickslip_ros.cli_parser): a usage error is one line.

``stickslip`` (test_cli.py) and ``replay`` (test_replay_arguments.py) pin their own texts; here
the parser on its own, a subcommand's error named by the command, and ``rigctl``'s usage errors,
which are parsed before any rig is looked for (no ROS graph needed).
"""

import pytest

from stickslip_ros.cli_parser import OneLineParser
from stickslip_ros.ros.rigctl import main as rigctl_main


def test_an_error_is_one_line_named_by_the_command_with_exit_code_2(capsys):
    parser = OneLineParser(prog='tool')
    verbs = parser.add_subparsers(dest='verb', required=True)
    verbs.add_parser('go').add_argument('--speed', type=int)
    for argv, line in (
            (['go', '--speed', 'fast'], 'tool: error: argument --speed: invalid int value: '
                                        "'fast'"),
            (['fly'], "tool: error: argument verb: invalid choice: 'fly'"),
            ([], 'tool: error: the following arguments are required: verb')):
        with pytest.raises(SystemExit) as exit_:
            parser.parse_args(argv)
        assert exit_.value.code == 2
        err = capsys.readouterr().err
        assert err.startswith(line) and err.count('\n') == 1, err


def test_help_is_argparses(capsys):
    with pytest.raises(SystemExit) as exit_:
        OneLineParser(prog='tool', description='Does things.').parse_args(['--help'])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.startswith('usage: tool [-h]')


@pytest.mark.parametrize('argv, line', [
    (['frobnicate'], "rigctl: error: argument VERB: invalid choice: 'frobnicate'"),
    (['set', 'rho'], 'rigctl: error: the following arguments are required: VALUE'),
    (['step', 'two'], "rigctl: error: argument N: invalid int value: 'two'"),
    (['--timeout', 'soon', 'reset'], 'rigctl: error: argument --timeout: invalid float value: '
                                     "'soon'"),
])
def test_a_rigctl_usage_error_is_one_line_with_exit_code_2(argv, line, capsys):
    assert rigctl_main(['rigctl', *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(line) and err.count('\n') == 1, err
