"""Fast numeric calls of CasADi functions from numpy.

``Function.__call__`` converts every numpy argument and result through ``DM`` at about
0.1 µs per element, which on the planner's problem costs more than the evaluation
itself. :class:`NumpyFunction` evaluates through ``Function.buffer()``: CasADi reads the
arguments from and writes the results' nonzeros into preallocated numpy arrays.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


class NumpyFunction:
    """Evaluate ``function`` on numpy arrays; results are the outputs' nonzeros
    (column-major for dense outputs), as fresh arrays."""

    def __init__(self, function: ca.Function):
        self.function = function
        self._args = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self._results = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self._buffer, self._call = function.buffer()

    def __call__(self, *args) -> list[np.ndarray]:
        for target, value in zip(self._args, args):
            target[:] = np.ravel(value, order="F")
        # Bind on every call: for some functions (the HPIPM conic) CasADi reads the
        # arguments once per binding, so a second call on changed arrays would reuse
        # the first ones. Binding costs microseconds.
        for i, array in enumerate(self._args):
            self._buffer.set_arg(i, memoryview(array))
        for i, array in enumerate(self._results):
            self._buffer.set_res(i, memoryview(array))
        self._call()
        return [result.copy() for result in self._results]

    def stats(self) -> dict:
        """The statistics of the last call (solver status, iterations)."""
        return self._buffer.stats()
