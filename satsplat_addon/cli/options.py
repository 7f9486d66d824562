"""Numeric option types: each value is checked where it enters (argparse), with a message in the
user's own units, so nothing downstream sees a NaN, a negative count or an absurd size.

``integer(lo, hi, unit)`` and ``number(lo, hi, unit, open_lo=..., open_hi=...)`` build argparse
``type=`` callables; a bad value is an argparse error: one line, exit 2.
"""

from __future__ import annotations

import argparse
import math

# Seeds: numpy's generators take non-negative integers; 2**32 keeps them portable.
SEED_MAX = 2**32 - 1


def _g(v) -> str:
    return str(v) if isinstance(v, int) else f"{v:g}"


def _range_text(lo, hi, open_lo: bool = False, open_hi: bool = False) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if open_lo else '['}{_g(lo)}, {_g(hi)}{')' if open_hi else ']'}"
    if lo is not None:
        return f"{'above' if open_lo else 'at least'} {_g(lo)}"
    if hi is not None:
        return f"{'below' if open_hi else 'at most'} {_g(hi)}"
    return "a finite number"


def integer(lo: int | None = None, hi: int | None = None, unit: str = ""):
    """A whole number in [lo, hi]; ``unit`` names what it counts (``"cameras"``)."""
    what = f"a whole number of {unit}" if unit else "a whole number"

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"must be {what} {_range_text(lo, hi)}, got {v}")
        return v

    parse.__name__ = "integer"
    parse.lo, parse.hi, parse.open_lo, parse.open_hi = lo, hi, False, False
    return parse


def number(lo: float | None = None, hi: float | None = None, unit: str = "", open_lo: bool = False,
           open_hi: bool = False):
    """A finite number in the range (``open_lo``/``open_hi``: the bound itself excluded)."""
    what = f"a number ({unit})" if unit else "a number"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
        bad = ((lo is not None and (v < lo or (open_lo and v == lo)))
               or (hi is not None and (v > hi or (open_hi and v == hi))))
        if bad:
            raise argparse.ArgumentTypeError(f"must be {what} {_range_text(lo, hi, open_lo, open_hi)}, got {v:g}")
        return v

    parse.__name__ = "number"
    parse.lo, parse.hi, parse.open_lo, parse.open_hi = lo, hi, open_lo, open_hi
    return parse


seed = integer(0, SEED_MAX)
count = integer(1)  # at least one
fraction = number(0.0, 1.0)  # thresholds, confidences, IoU
positive = number(0.0, None, open_lo=True)
