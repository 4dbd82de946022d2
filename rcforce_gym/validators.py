"""The argument types: validators that check one value and name the argument in their error.

Each validator (:class:`Spec` for numbers and sequences of numbers, :class:`Choice`, :class:`Flag`,
:class:`Text`, :class:`Mapping`) has a ``unit``, ``check(name, value)``, which returns the validated
value or raises ValueError naming ``name`` and the valid values, and ``describe()``, the valid values
in words (the docs' tables print it).  The arguments' definitions (:mod:`.arguments`) and the
per-episode parameters (:mod:`.episode`) are built from them.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, replace
from typing import Any

import numpy as np


def shown(value: Any) -> str:
    """``value`` as an error message shows it: its repr, numpy scalars (alone or in a tuple or list) as the plain
    Python numbers they hold (``-1.0``, not ``np.float64(-1.0)``)."""
    plain = lambda v: v.item() if isinstance(v, np.generic) else v
    if isinstance(value, (tuple, list)):
        return repr(type(value)(plain(v) for v in value))
    return repr(plain(value))


def real_number(name: str, value: Any) -> float:
    """``value`` as a float if it is a real number (not a bool, a string or an array), else ValueError."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    return float(value)


@dataclass(frozen=True)
class Spec:
    """Valid values of one numeric parameter.

    Attributes:
        unit: SI unit, for messages and docs.
        low, high: bounds; ``low_open``/``high_open`` say whether they are excluded.
        integer: the value must be an integer.
        size: 0 for a number; n for a sequence of n numbers, each within the bounds.
        optional: None is a valid value (meaning "off").
    """

    unit: str
    low: float
    high: float
    low_open: bool = False
    high_open: bool = False
    integer: bool = False
    size: int = 0
    optional: bool = False

    def describe(self) -> str:
        lb, rb = "(" if self.low_open else "[", ")" if self.high_open else "]"
        kind = "an integer" if self.integer else "a number"
        if self.size == 2:
            kind = "an (x, y) pair with components"
        elif self.size:
            kind = f"{self.size} numbers"
        none = " or None" if self.optional else ""
        return f"{kind} in {lb}{self.low:g}, {self.high:g}{rb} {self.unit}{none}".replace("  ", " ").rstrip()

    def check(self, name: str, value: Any):
        """The validated value (float, int, tuple of floats or None), or ValueError naming ``name``."""
        if value is None and self.optional:
            return None
        if self.size:
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != self.size:
                raise ValueError(f"{name} must be {self.describe()}, got {shown(value)}")
            return tuple(self._check_scalar(f"{name}[{i}]", v) for i, v in enumerate(value))
        return self._check_scalar(name, value)

    def scalar(self) -> Spec:
        """The same bounds for one component (a ``randomize`` range's ends)."""
        return replace(self, size=0, optional=False)

    def _check_scalar(self, name: str, value: Any):
        if self.size:  # one component: say what a component must be
            return self.scalar()._check_scalar(name, value)
        if self.integer:
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
                raise ValueError(f"{name} must be {self.describe()}, got {shown(value)}")
            v = int(value)
        else:
            try:
                v = real_number(name, value)
            except ValueError:
                raise ValueError(f"{name} must be {self.describe()}, got {shown(value)}") from None
        ok = (v > self.low if self.low_open else v >= self.low) and (
            v < self.high if self.high_open else v <= self.high
        )
        if not ok or (np.isnan(v)) or (np.isinf(v) and not (v == self.high and not self.high_open)):
            raise ValueError(f"{name} must be {self.describe()}, got {shown(value)}")
        return v


@dataclass(frozen=True)
class Choice:
    """Valid values of a named parameter: one of ``options`` (or None, if ``optional``)."""

    options: tuple[str, ...]
    unit: str = ""
    optional: bool = False

    def describe(self) -> str:
        return "one of " + ", ".join(repr(o) for o in self.options) + (" or None" if self.optional else "")

    def check(self, name: str, value: Any) -> str | None:
        if value is None and self.optional:
            return None
        if not isinstance(value, str) or value not in self.options:
            raise ValueError(f"{name} must be {self.describe()}, got {shown(value)}")
        return value


@dataclass(frozen=True)
class Flag:
    """A switch: True or False (numpy's bools too)."""

    unit: str = ""

    def describe(self) -> str:
        return "True or False"

    def check(self, name: str, value: Any) -> bool:
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{name} must be True or False, got {value!r}")
        return bool(value)


@dataclass(frozen=True)
class Text:
    """A string, or None (``optional``)."""

    what: str
    unit: str = ""
    optional: bool = True

    def describe(self) -> str:
        return self.what + (" or None" if self.optional else "")

    def check(self, name: str, value: Any) -> str | None:
        if value is None and self.optional:
            return None
        if not isinstance(value, str):
            raise ValueError(f"{name} must be {self.describe()}, got {value!r}")
        return value


@dataclass(frozen=True)
class Mapping:
    """A dict, or None (``optional``)."""

    what: str
    unit: str = ""
    optional: bool = True

    def describe(self) -> str:
        return self.what + (" or None" if self.optional else "")

    def check(self, name: str, value: Any) -> dict | None:
        if value is None and self.optional:
            return None
        if not isinstance(value, dict):
            raise ValueError(f"{name} must be {self.describe()}, got {value!r}")
        return dict(value)
