"""Read-only values that survive pickling and copying.

The result objects (plans, assessments, risk maps) are immutable, and a user keeps them —
logs them, deep-copies them, returns them from a process pool. ``types.MappingProxyType``
cannot be pickled at all, and numpy gives a read-only array back writeable from both
``pickle`` and ``copy``; the two helpers here keep read-only what was read-only.
"""

from __future__ import annotations

from typing import Iterable, Iterator, Mapping

import numpy as np


class FrozenDict(Mapping):
    """A read-only mapping that pickles and deep-copies as its items and comes back read-only."""

    __slots__ = ("_items",)

    def __init__(self, items: Mapping | Iterable[tuple] | None = None):
        self._items = dict(items or {})

    def __getitem__(self, key):
        return self._items[key]

    def __contains__(self, key) -> bool:
        return key in self._items

    def __iter__(self) -> Iterator:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return repr(self._items)

    def __reduce__(self):
        return type(self), (self._items,)


class ReadOnlyArrays:
    """For frozen dataclasses holding read-only arrays: a pickled or copied instance has the
    same fields read-only (each array's flag is restored, so a caller's writeable array in
    a user-built instance stays writeable in its copy)."""

    def __getstate__(self):
        state = self.__dict__
        frozen = tuple(name for name, value in state.items()
                       if isinstance(value, np.ndarray) and not value.flags.writeable)
        return state, frozen

    def __setstate__(self, state) -> None:
        values, frozen = state
        self.__dict__.update(values)
        for name in frozen:
            values[name].flags.writeable = False
