"""
The command line of ``replay``: the documented forms are accepted, nonsense refused in one line.

The parser is checked on its own (no session file, no ROS graph); a refused argument makes
``main`` return 2 with one line on stderr, before any file is opened.
"""

import pytest

from stickslip_ros.ros.replay import main, make_parser


@pytest.mark.parametrize('text, seconds', [
    ('5', 5.0), ('5s', 5.0), ('2.5 s', 2.5), ('500ms', 0.5), ('1min', 60.0), ('0', 0.0),
    ('1e-3s', 1e-3), ('250us', 250e-6),
])
def test_start_accepts_seconds_with_or_without_a_unit(text, seconds):
    assert make_parser().parse_args(['f.mcap', '--start', text]).start == pytest.approx(seconds)


@pytest.mark.parametrize('text, rate', [('2', 2.0), ('0.5', 0.5), ('max', None), ('MAX', None),
                                        ('0', None), ('inf', None)])
def test_rate_accepts_a_factor_or_max(text, rate):
    assert make_parser().parse_args(['f.mcap', '--rate', text]).rate == rate


def test_wait_for_subscribers_takes_the_readme_form():
    assert make_parser().parse_args(['f.mcap', '--wait-for-subscribers', '3']) \
        .wait_for_subscribers == 3.0


@pytest.mark.parametrize('argv, words', [
    (['--rate', 'abc'], "argument -r/--rate: expected a speed factor (2, 0.5) or 'max', got "
                        "'abc'"),
    (['--rate', '-2'], "argument -r/--rate: must be > 0, or 0 / 'max', got -2"),
    (['--rate', 'nan'], 'argument -r/--rate: must be > 0'),
    (['--start', '5x'], 'argument -s/--start: expected seconds such as 5, 5s, 500ms or 1min'),
    (['--start', '-1'], 'argument -s/--start: must be >= 0 seconds, got -1'),
    (['--start', 'soon'], 'argument -s/--start: expected seconds'),
    (['--wait-for-subscribers', 'x'], 'argument --wait-for-subscribers: expected seconds'),
    (['--queue-depth', '0'], 'argument --queue-depth: must be >= 1, got 0'),
    (['--queue-depth', 'deep'], "argument --queue-depth: expected an integer >= 1, got 'deep'"),
    (['--bogus'], 'unrecognized arguments: --bogus'),
])
def test_nonsense_is_refused_in_one_line_with_exit_code_2(argv, words, capsys, tmp_path):
    missing = tmp_path / 'never_opened.mcap'
    assert main(['replay', str(missing), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f'replay: error: {words}') and '\n' not in err, err
    assert 'usage' not in err and 'invalid _' not in err


def test_a_missing_path_argument_is_one_line(capsys):
    assert main(['replay']) == 2
    assert capsys.readouterr().err.strip() == \
        'replay: error: the following arguments are required: path'
