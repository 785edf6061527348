"""Short summaries for the ``__repr__`` of the result objects.

The package's result objects hold arrays (a risk map, a plan's trajectory, a run's log);
their reprs summarise them in a line or three instead of printing the arrays. These
helpers are shared by those reprs (risk maps and assessments, plans, scenarios, runs).
"""

from __future__ import annotations

import functools
import math

import numpy as np


def summary(method):
    """A ``__repr__`` that never raises: on any error it names the class and the error."""

    @functools.wraps(method)
    def guarded(self) -> str:
        try:
            return method(self)
        except Exception as error:  # a repr must work on any object, however broken
            try:
                reason = str(error)
            except Exception:
                reason = ""
            reason = reason if len(reason) <= 100 else reason[:99] + "…"
            return f"{type(self).__name__}(<no summary: {type(error).__name__}: {reason}>)"

    return guarded


def num(value, spec: str = ".3g") -> str:
    """``value`` formatted with ``spec``; NaN and ±inf unsigned-plain ("nan", "inf", "-inf"),
    None as "none", anything unformattable by repr."""
    if value is None:
        return "none"
    try:
        number = float(value)
    except (TypeError, ValueError):
        return repr(value)
    return format(number, spec) if math.isfinite(number) else str(number)


def energy(joules) -> str:
    """An energy [J] with an SI prefix and 3 significant figures: "702 kJ", "1.92 MJ"."""
    try:
        value = float(joules)
    except (TypeError, ValueError):
        return f"{joules!r} J"
    if not math.isfinite(value):
        return f"{value} J"
    for factor, unit in ((1e9, "GJ"), (1e6, "MJ"), (1e3, "kJ")):
        if abs(value) >= factor:
            return f"{value / factor:.3g} {unit}"
    return f"{value:.3g} J"


def text(value, limit: int = 80) -> str:
    """repr of a string, cut to about ``limit`` characters with an ellipsis."""
    value = str(value)
    return repr(value if len(value) <= limit else value[: limit - 1] + "…")


def plural(count: int, noun: str) -> str:
    return f"{count} {noun}" if count == 1 else f"{count} {noun}s"


def extent(centres: np.ndarray) -> float | None:
    """Length covered by equally spaced cell centres [m] (None for a single cell: unknown)."""
    centres = np.asarray(centres, float).ravel()
    if centres.size < 2:
        return None
    return float(centres[-1] - centres[0]) * centres.size / (centres.size - 1)
