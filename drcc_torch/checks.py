"""The one kit for checking what users give: each check takes the key to name and the value, and returns the
value as the library uses it or raises :class:`~drcc_torch.errors.ConfigError` naming the key.

A component checks its own arguments with these (naming its argument, ``gravity``); the config builder
re-raises the error under the config key (``system.gravity``). Run settings are checked the same way
(:mod:`drcc_torch.workflow.settings`).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from drcc_torch.errors import ConfigError

__all__ = [
    "is_number",
    "finite",
    "positive",
    "non_negative",
    "integer",
    "boolean",
    "one_of",
    "array",
]


def is_number(value: object) -> bool:
    """A finite real number that is not a bool (``inf`` and ``nan`` are no setting's value)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def finite(key: str, value: object) -> float:
    """``value`` as a float: a finite real number (not a bool)."""
    if not is_number(value):
        raise ConfigError(key, f"must be a finite number, got {value!r}")
    return float(value)


def positive(key: str, value: object) -> float:
    """``value`` as a float: a finite number ``> 0``."""
    if not is_number(value) or not value > 0:
        raise ConfigError(key, f"must be a finite positive number, got {value!r}")
    return float(value)


def non_negative(key: str, value: object) -> float:
    """``value`` as a float: a finite number ``≥ 0``."""
    if not is_number(value) or not value >= 0:
        raise ConfigError(key, f"must be a finite non-negative number, got {value!r}")
    return float(value)


def integer(key: str, value: object, minimum: int = 0, maximum: int | None = None) -> int:
    """``value`` as an int: an integer (not a bool) ``≥ minimum`` and, where given, ``≤ maximum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ConfigError(key, f"must be an integer >= {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ConfigError(key, f"must be an integer <= {maximum}, got {value!r}")
    return int(value)


def boolean(key: str, value: object) -> bool:
    """``value``: ``True`` or ``False``."""
    if not isinstance(value, bool):
        raise ConfigError(key, f"must be true or false, got {value!r}")
    return value


def one_of(key: str, value: object, choices: tuple) -> object:
    """``value``: one of ``choices``."""
    if value not in choices:
        raise ConfigError(key, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def array(
    key: str, value: object, what: str = "a number or a (nested) list of numbers"
) -> np.ndarray:
    """``value`` as a float64 array with finite entries (``what``: how the error describes a valid value)."""
    if isinstance(value, (bool, str)):
        raise ConfigError(key, f"expected {what}, got {value!r}")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(key, f"expected {what}, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ConfigError(key, f"entries must be finite numbers, got {value!r}")
    return arr
