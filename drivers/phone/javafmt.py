"""Java's number-to-text rules, so the emulator writes the Android apps' bytes exactly.

- :func:`float_to_string` / :func:`double_to_string`: ``Float.toString`` / ``Double.toString`` (what Jackson
  writes for a ``Float`` / ``Double``): the shortest digits that read back as the same value, at least one digit
  after the point, plain for 1e-3 <= |x| < 1e7 and ``d.dddE<exp>`` otherwise (``1.2E-4``, ``-0.0``, ``NaN``).
- :func:`format_fixed`: ``String.format(Locale.ENGLISH, "%W.Pf", x)``: the value's ``Double.toString`` digits
  rounded half-up to P decimals, right-aligned in W characters (a ``float`` argument is widened to ``double``
  first, so pass ``float(np.float32(v))`` for one).
"""

from __future__ import annotations

import math
from decimal import ROUND_HALF_UP, Context, Decimal

import numpy as np


def _java_repr(value: np.floating) -> str:
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "Infinity" if value > 0 else "-Infinity"
    sign = "-" if math.copysign(1.0, float(value)) < 0 else ""
    if value == 0:
        return sign + "0.0"
    mantissa, exp_text = np.format_float_scientific(abs(value), unique=True, trim="-").split("e")
    if len(mantissa) == 1:  # Java always shows two digits, and picks the two closest to the value
        mantissa, exp_text = np.format_float_scientific(abs(value), precision=1, unique=False).split("e")
    digits, exponent = mantissa.replace(".", "").rstrip("0") or "0", int(exp_text)
    if 1e-3 <= abs(float(value)) < 1e7:
        if exponent >= 0:
            whole = digits[: exponent + 1].ljust(exponent + 1, "0")
            return f"{sign}{whole}.{digits[exponent + 1:] or '0'}"
        return f"{sign}0.{'0' * (-exponent - 1)}{digits}"
    return f"{sign}{digits[0]}.{digits[1:] or '0'}E{exponent}"


def float_to_string(value: float) -> str:
    """Java ``Float.toString`` of ``value`` rounded to a 32-bit float."""
    return _java_repr(np.float32(value))


def double_to_string(value: float) -> str:
    """Java ``Double.toString`` of ``value``."""
    return _java_repr(np.float64(value))


def format_fixed(value: float, decimals: int, width: int = 0) -> str:
    """Java ``String.format(Locale.ENGLISH, "%<width>.<decimals>f", value)`` for a double ``value``."""
    if not math.isfinite(value):
        return double_to_string(value).rjust(width)
    digits = Decimal(repr(float(value)))
    rounded = digits.quantize(Decimal(1).scaleb(-decimals), rounding=ROUND_HALF_UP, context=Context(prec=400))
    text = f"{rounded:f}"
    return text.rjust(width)
