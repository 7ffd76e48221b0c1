"""argparse value types that refuse bad values before anything starts.

Each returns a ``type=`` callable whose error names the allowed values; argparse adds the
flag (``argument --duration: must be a number > 0 [s] (got '-1')``).
"""
from __future__ import annotations

import argparse
import math


def _number(text: str, conv, what: str):
    try:
        x = conv(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f'must be {what} (got {text!r})') from None
    if isinstance(x, float) and not math.isfinite(x):
        raise argparse.ArgumentTypeError(f'must be {what} (got {text!r})')
    return x


def positive(unit: str = ''):
    """A finite float > 0."""
    what = 'a number > 0' + (f' [{unit}]' if unit else '')

    def conv(text):
        x = _number(text, float, what)
        if not x > 0:
            raise argparse.ArgumentTypeError(f'must be {what} (got {text!r})')
        return x
    conv.__name__ = 'positive number'
    return conv


def non_negative(unit: str = ''):
    """A finite float >= 0."""
    what = 'a number >= 0' + (f' [{unit}]' if unit else '')

    def conv(text):
        x = _number(text, float, what)
        if x < 0:
            raise argparse.ArgumentTypeError(f'must be {what} (got {text!r})')
        return x
    conv.__name__ = 'non-negative number'
    return conv


def int_range(lo: int, hi: int | None = None, note: str = ''):
    """An int in [lo, hi] (no upper bound when hi is None)."""
    what = (f'an integer {lo}..{hi}' if hi is not None else f'an integer >= {lo}') + (f' ({note})' if note else '')

    def conv(text):
        x = _number(text, int, what)
        if x < lo or (hi is not None and x > hi):
            raise argparse.ArgumentTypeError(f'must be {what} (got {text!r})')
        return x
    conv.__name__ = 'integer'
    return conv
