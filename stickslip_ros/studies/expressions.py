"""
Numbers of the scenario files and of ``stickslip sweep --values``: expressions of pi and stop.

``'0.15 pi'``, ``'stop - 300 pi'`` (stop: the drive stop tau_s = -v/a of eq. (7)),
``'-(2 + 1)/3'``: numbers, ``pi`` and ``stop`` with + - * / and parentheses, where
juxtaposition multiplies.  A small recursive-descent parser, so that no ``eval`` ever sees a
file's text.
"""

import math
import re
from typing import Optional, Union

_TOKEN = re.compile(r'\s*(?:(\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?)|(pi|stop)|'
                    r'([-+*/()]))')


def evaluate(text: Union[str, float], stop: Optional[float] = None) -> float:
    """
    Value of a number or of an expression like ``'0.15 pi'`` or ``'stop - 300*pi + 60'``.

    Numbers, ``pi`` and ``stop`` (needs ``stop``) with + - * / and parentheses; juxtaposition
    multiplies (``0.15 pi``).  Raises ValueError on anything else.
    """
    if isinstance(text, bool):
        raise ValueError(f'expected a number, got {text!r}')
    if isinstance(text, (int, float)):
        return float(text)
    if not isinstance(text, str):
        raise ValueError(f'expected a number or an expression, got {text!r}')
    tokens = []
    pos = 0
    source = text.strip()
    while pos < len(source):
        m = _TOKEN.match(source, pos)
        if m is None or m.end() == pos:
            raise ValueError(f'cannot read {text!r} at {source[pos:]!r}')
        number, name, op = m.groups()
        if number is not None:
            tokens.append(('num', float(number)))
        elif name is not None:
            if name == 'stop' and stop is None:
                raise ValueError(f"'stop' is not defined in {text!r}")
            tokens.append(('num', math.pi if name == 'pi' else float(stop)))
        else:
            tokens.append(('op', op))
        pos = m.end()
    value, rest = _sum(tokens, text)
    if rest:
        raise ValueError(f'cannot read {text!r}: unexpected {rest[0][1]!r}')
    if not math.isfinite(value):
        raise ValueError(f'{text!r} is not finite')
    return value


def _sum(tokens, text):
    value, tokens = _product(tokens, text)
    while tokens and tokens[0] in (('op', '+'), ('op', '-')):
        sign = tokens[0][1]
        rhs, tokens = _product(tokens[1:], text)
        value = value + rhs if sign == '+' else value - rhs
    return value, tokens


def _product(tokens, text):
    value, tokens = _factor(tokens, text)
    while tokens and (tokens[0][0] == 'num' or tokens[0] in (('op', '*'), ('op', '/'),
                                                             ('op', '('))):
        op = '*'
        if tokens[0] in (('op', '*'), ('op', '/')):
            op, tokens = tokens[0][1], tokens[1:]
        rhs, tokens = _factor(tokens, text)
        if op == '/' and rhs == 0.0:
            raise ValueError(f'cannot read {text!r}: division by zero')
        value = value * rhs if op == '*' else value / rhs
    return value, tokens


def _factor(tokens, text):
    if not tokens:
        raise ValueError(f'cannot read {text!r}: it ends too early')
    kind, value = tokens[0]
    if kind == 'num':
        return value, tokens[1:]
    if value in '+-':
        inner, rest = _factor(tokens[1:], text)
        return (inner if value == '+' else -inner), rest
    if value == '(':
        inner, rest = _sum(tokens[1:], text)
        if not rest or rest[0] != ('op', ')'):
            raise ValueError(f'cannot read {text!r}: missing )')
        return inner, rest[1:]
    raise ValueError(f'cannot read {text!r}: unexpected {value!r}')
