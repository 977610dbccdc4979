"""The validator kit (:mod:`drcc_torch.checks`): what each check accepts, what it refuses (naming the key), and
that the package has no second kit of its own."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from drcc_torch import checks
from drcc_torch.errors import ConfigError

PACKAGE = Path(checks.__file__).resolve().parent


@pytest.mark.parametrize(
    "check, good, bad",
    [
        (checks.finite, [0, -2.5, 3], [math.inf, math.nan, True, "1", None]),
        (checks.positive, [1e-300, 2], [0, -1, math.inf, math.nan, False, "2"]),
        (checks.non_negative, [0, 0.0, 4], [-1e-12, math.inf, math.nan, True]),
    ],
)
def test_number_checks_return_floats_and_refuse_naming_the_key(check, good, bad):
    for value in good:
        got = check("k.x", value)
        assert isinstance(got, float) and got == value
    for value in bad:
        with pytest.raises(ConfigError, match=r"^k\.x: ") as err:
            check("k.x", value)
        assert err.value.key == "k.x"


def test_integer_boolean_and_choice():
    assert checks.integer("n", 3, 1) == 3 and checks.integer("n", 0) == 0
    for value in (0, True, 2.0, "3", -1):
        with pytest.raises(ConfigError, match=">= 1"):
            checks.integer("n", value, 1)
    assert checks.boolean("b", False) is False
    with pytest.raises(ConfigError, match="true or false"):
        checks.boolean("b", "yes")
    assert checks.one_of("c", "a", ("a", "b")) == "a"
    with pytest.raises(ConfigError, match="one of 'a', 'b'"):
        checks.one_of("c", "z", ("a", "b"))


def test_array_reads_nested_lists_and_refuses_non_finite_entries():
    np.testing.assert_array_equal(checks.array("m", [[1, 2], [3, 4]]), [[1.0, 2.0], [3.0, 4.0]])
    for value in ([1, math.inf], [[1, 2], [3]], "12", True, {"a": 1}):
        with pytest.raises(ConfigError, match=r"^m: "):
            checks.array("m", value)


#: the helper names a second kit would have
KIT = {
    "is_number",
    "_positive",
    "_non_negative",
    "_finite",
    "_positive_int",
    "_positive_finite",
    "_flag",
}


def test_the_package_has_one_validator_kit():
    defined = [
        f"{path.relative_to(PACKAGE)}: {node.name}"
        for path in PACKAGE.rglob("*.py")
        if path.name != "checks.py"
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.FunctionDef) and node.name in KIT
    ]
    assert not defined
