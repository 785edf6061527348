"""Boundary checks shared by every public data object.

Each check raises ``ValueError`` naming the field and the offending value, so that bad
input is reported where it enters and nothing downstream ever sees NaN.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np


def finite(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number.

    Only numbers are numbers: a numeric string such as ``"1.5"`` is refused rather than
    converted (a value read from a file as text is a mistake to report, not to guess at),
    and so is a bool. Python and numpy reals and 0-d numeric arrays are taken."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a finite number, got {value!r} ({type(value).__name__})")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def bounded(name: str, value: Any, bound: float) -> float:
    """A finite number with |value| <= ``bound``: the limit beyond which a value has no
    physical meaning (documented where ``bound`` is defined)."""
    number = finite(name, value)
    if abs(number) > bound:
        raise ValueError(f"{name} must lie in [-{bound:g}, {bound:g}], got {value!r}")
    return number


def non_negative(name: str, value: Any) -> float:
    number = finite(name, value)
    if number < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return number


def positive(name: str, value: Any) -> float:
    number = finite(name, value)
    if number <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return number


def in_range(name: str, value: Any, low: float, high: float) -> float:
    number = finite(name, value)
    if not low <= number <= high:
        raise ValueError(f"{name} must lie in [{low}, {high}], got {value!r}")
    return number


def boolean(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be true or false, got {value!r}")
    return value


def positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return value


def non_negative_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return value


def one_of(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
    return value
