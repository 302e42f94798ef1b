"""pdrl.validation: each checker accepts what it allows, rejects the rest, in one wording."""

from __future__ import annotations

import ast
import math
import pickle
from pathlib import Path

import pytest

from pdrl.validation import (
    InvalidValue,
    check_bool,
    check_choice,
    check_int,
    check_number,
    check_order,
    check_shape,
)


def message(call) -> str:
    with pytest.raises(InvalidValue) as info:
        call()
    return str(info.value)


def test_invalid_value_is_a_value_error_with_its_parts_and_pickles():
    err = InvalidValue("nx", 0, "must be an integer >= 1")
    assert isinstance(err, ValueError)
    assert str(err) == "nx=0 is invalid: must be an integer >= 1"
    assert (err.name, err.value, err.allowed) == ("nx", 0, "must be an integer >= 1")
    again = pickle.loads(pickle.dumps(err))
    assert str(again) == str(err) and again.value == 0


def test_check_int():
    assert check_int("nx", 3, low=1) == 3
    assert check_int("seed", -5) == -5
    assert check_int("k", 4, low=4, high=4) == 4
    assert message(lambda: check_int("nx", 0, low=1)) == "nx=0 is invalid: must be an integer >= 1"
    assert (
        message(lambda: check_int("period", 7, low=1, high=6))
        == "period=7 is invalid: must be an integer >= 1 and <= 6"
    )
    assert message(lambda: check_int("k", 9, high=8)) == "k=9 is invalid: must be an integer <= 8"
    for bad, kind in ((2.5, "float"), (True, "bool"), ("3", "str"), (None, "NoneType")):
        assert message(lambda bad=bad: check_int("nx", bad, low=1)) == (
            f"nx={bad!r} is invalid: must be an integer >= 1 (got {kind}, not an integer)"
        )


def test_check_number():
    assert check_number("lx", 2, gt=0) == 2.0 and isinstance(check_number("lx", 2), float)
    assert check_number("gamma", 0, ge=0, lt=1) == 0.0
    assert check_number("tau", 1.0, gt=0, le=1) == 1.0
    assert check_number("x", -1e300) == -1e300
    assert message(lambda: check_number("lx", -1, gt=0)) == (
        "lx=-1 is invalid: must be a finite number > 0"
    )
    assert message(lambda: check_number("gamma", 1.0, ge=0, lt=1)) == (
        "gamma=1.0 is invalid: must be a finite number >= 0 and < 1"
    )
    assert message(lambda: check_number("tau", 0, gt=0, le=1)) == (
        "tau=0 is invalid: must be a finite number > 0 and <= 1"
    )
    for bad in (math.nan, math.inf, -math.inf, 10**400):
        assert message(lambda bad=bad: check_number("x", bad)) == (
            f"x={bad!r} is invalid: must be a finite number"
        )
    for bad, kind in ((True, "bool"), ("abc", "str"), (None, "NoneType"), ([1.0], "list")):
        assert message(lambda bad=bad: check_number("dt", bad, gt=0)) == (
            f"dt={bad!r} is invalid: must be a finite number > 0 (got {kind}, not a number)"
        )


def test_check_choice():
    allowed = ("partition", "gaussian")
    assert check_choice("adapter", "gaussian", allowed) == "gaussian"
    assert check_choice("dtype", 2, [1, 2]) == 2
    for bad in ("spline", None, 0, ["partition"]):
        assert message(lambda bad=bad: check_choice("adapter", bad, allowed)) == (
            f"adapter={bad!r} is invalid: allowed values are ['partition', 'gaussian']"
        )
    # equal but of another type is not a choice: True == 1, 1.0 == 1
    assert message(lambda: check_choice("n", True, (1, 2))) == (
        "n=True is invalid: allowed values are [1, 2]"
    )
    assert message(lambda: check_choice("n", 1.0, (1, 2))).startswith("n=1.0 is invalid")


def test_check_bool():
    assert check_bool("plot", True) is True and check_bool("plot", False) is False
    for bad in (1, 0, "true", None):
        assert message(lambda bad=bad: check_bool("plot", bad)) == (
            f"plot={bad!r} is invalid: must be true or false"
        )


def test_check_shape():
    assert check_shape("grid_shape", (4, 5), 2) == (4, 5)
    assert check_shape("grid_shape", [4, 5], 2) == (4, 5)
    for bad in ((4,), (0, 5), (4, 5.0), (True, 5), "ab", 5, (4, 5, 6)):
        assert message(lambda bad=bad: check_shape("grid_shape", bad, 2)) == (
            f"grid_shape={bad!r} is invalid: must be 2 integers >= 1"
        )


def test_check_order():
    assert check_order("min_invaders", 1, "max_invaders", 2) is None
    assert check_order("lo", 0.2, "hi", 0.2) is None
    assert message(lambda: check_order("min_invaders", 3, "max_invaders", 2)) == (
        "min_invaders=3 is invalid: max_invaders=2 must be >= min_invaders"
    )


def test_the_module_imports_only_the_standard_library():
    source = Path(__file__).parents[1] / "pdrl" / "validation.py"
    tree = ast.parse(source.read_text())
    modules = [alias.name for n in ast.walk(tree) if isinstance(n, ast.Import) for alias in n.names]
    modules += [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module]
    for module in modules:
        top = module.split(".")[0]
        assert top == "__future__" or top in __import__("sys").stdlib_module_names, module
