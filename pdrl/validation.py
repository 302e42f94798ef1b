"""Checks of scalar arguments and constants, with one wording for every layer of pdrl.

Every failure raises :class:`InvalidValue` (a ``ValueError``) whose message is
``f"{name}={value!r} is invalid: {allowed}"``, e.g.::

    nx=0 is invalid: must be an integer >= 1
    lx=-1 is invalid: must be a finite number > 0
    gamma=1.0 is invalid: must be a finite number >= 0 and < 1
    adapter='spline' is invalid: allowed values are ['partition', 'gaussian']

A value of the wrong type gets the same ``allowed`` text plus what it was, e.g.
``dt='abc' is invalid: must be a finite number > 0 (got str, not a number)``.

A leaf module: it imports only the standard library, so every layer (``pdrl.pde`` included)
may use it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TypeVar

T = TypeVar("T")


class InvalidValue(ValueError):
    """``name=value`` is not allowed; ``str(err)`` is ``f"{name}={value!r} is invalid: {allowed}"``.

    Attributes:
        name: what the value is called (an argument, a constant, a dotted config key).
        value: the rejected value, as given.
        allowed: what would be accepted, in words (e.g. ``"must be an integer >= 1"``).
    """

    def __init__(self, name: str, value: object, allowed: str) -> None:
        super().__init__(f"{name}={value!r} is invalid: {allowed}")
        self.name = name
        self.value = value
        self.allowed = allowed

    def __reduce__(self) -> tuple[type[InvalidValue], tuple[str, object, str]]:
        return type(self), (self.name, self.value, self.allowed)


def _bounds(pairs: Iterable[tuple[str, object]]) -> str:
    """``" >= 0 and < 1"`` for the given ``(operator, bound)`` pairs (``None`` bounds skipped)."""
    text = " and ".join(f"{op} {bound}" for op, bound in pairs if bound is not None)
    return f" {text}" if text else ""


def _wrong_type(value: object, kind: str) -> str:
    return f" (got {type(value).__name__}, not {kind})"


def check_int(name: str, value: object, *, low: int | None = None, high: int | None = None) -> int:
    """``value`` if it is an ``int`` (not a ``bool``) with ``low <= value <= high``.

    Raises:
        InvalidValue: ``"{name}={value!r} is invalid: must be an integer >= {low} and <=
            {high}"`` (the bounds that were given).
    """
    allowed = "must be an integer" + _bounds(((">=", low), ("<=", high)))
    if isinstance(value, bool) or not isinstance(value, int):
        raise InvalidValue(name, value, allowed + _wrong_type(value, "an integer"))
    if (low is not None and value < low) or (high is not None and value > high):
        raise InvalidValue(name, value, allowed)
    return value


def check_number(
    name: str,
    value: object,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> float:
    """``float(value)`` if ``value`` is a finite real number (an ``int`` or a ``float``, not a
    ``bool``) inside the given bounds (``gt``: ``>``, ``ge``: ``>=``, ``lt``: ``<``, ``le``:
    ``<=``).

    Raises:
        InvalidValue: ``"{name}={value!r} is invalid: must be a finite number > {gt} and <
            {lt}"`` (the bounds that were given, lower ones first); NaN and +-inf are rejected.
    """
    bounds = ((">", gt), (">=", ge), ("<", lt), ("<=", le))
    allowed = "must be a finite number" + _bounds(bounds)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidValue(name, value, allowed + _wrong_type(value, "a number"))
    try:
        number = float(value)
    except OverflowError:  # an int beyond the float range
        number = math.inf
    inside = (
        math.isfinite(number)
        and (gt is None or number > gt)
        and (ge is None or number >= ge)
        and (lt is None or number < lt)
        and (le is None or number <= le)
    )
    if not inside:
        raise InvalidValue(name, value, allowed)
    return number


def check_choice(name: str, value: object, allowed: Iterable[T]) -> T:
    """``value`` if it equals one of ``allowed`` and has its type (so ``True`` is not ``1``).

    Raises:
        InvalidValue: ``"{name}={value!r} is invalid: allowed values are {list(allowed)}"``.
    """
    allowed = list(allowed)
    for option in allowed:
        if value is option or (type(value) is type(option) and value == option):
            return option
    raise InvalidValue(name, value, f"allowed values are {allowed}")


def check_bool(name: str, value: object) -> bool:
    """``value`` if it is a ``bool``.

    Raises:
        InvalidValue: ``"{name}={value!r} is invalid: must be true or false"``.
    """
    if not isinstance(value, bool):
        raise InvalidValue(name, value, "must be true or false")
    return value


def check_shape(name: str, value: object, ndim: int) -> tuple[int, ...]:
    """``value`` as a tuple if it is a tuple or list of ``ndim`` integers >= 1 (an array shape
    such as a grid's ``(H, W)``; a ``torch.Size`` is a tuple).

    Raises:
        InvalidValue: ``"{name}={value!r} is invalid: must be {ndim} integers >= 1"``.
    """
    if (
        not isinstance(value, tuple | list)
        or len(value) != ndim
        or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in value)
    ):
        raise InvalidValue(name, value, f"must be {ndim} integers >= 1")
    return tuple(value)


def check_order(low_name: str, low: float, high_name: str, high: float) -> None:
    """Pass if ``low <= high`` (two values that were checked already).

    Raises:
        InvalidValue: ``"{low_name}={low!r} is invalid: {high_name}={high!r} must be >=
            {low_name}"``.
    """
    if high < low:
        raise InvalidValue(low_name, low, f"{high_name}={high!r} must be >= {low_name}")
