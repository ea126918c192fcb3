"""No test compares a number exactly with a float recorded on one machine.

A float literal of 8 or more significant digits was printed by a run, and another CPU (or
another numpy or MuJoCo) rounds the last bits of that run differently (README,
"Reproducibility"): an exact `==` against it fails there and nowhere else. So every test file
is read with `ast` (nothing is imported) for `==` and `!=` with such a literal on either side,
alone, negated, or an element of a list, tuple, set or dict literal; each is reported as
file:line. Compare it with the goldens' tolerance instead: `x == golden.approx(16.0875593055666)`
(tests/golden.py). Short literals (0.5, 0.065, 1e-12) and integers stay exact.
"""

from __future__ import annotations

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent
MIN_DIGITS = 8


def significant_digits(value: float) -> int:
    """The significant digits of the shortest literal that gives `value` (repr): 16.0875593055666
    has 15, 0.5 one, 100000000.0 one, 1e-12 one."""
    text = repr(abs(value)).lower()
    if text in ("inf", "nan"):
        return 0
    mantissa = text.split("e")[0].replace(".", "")
    return len(mantissa.strip("0"))


def _long_floats(node: ast.AST):
    """The float literals of 8 or more significant digits that `node` is, or directly holds."""
    if isinstance(node, ast.Constant) and type(node.value) is float:
        if significant_digits(node.value) >= MIN_DIGITS:
            yield node
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        yield from _long_floats(node.operand)
    elif isinstance(node, ast.List | ast.Tuple | ast.Set):
        for element in node.elts:
            yield from _long_floats(element)
    elif isinstance(node, ast.Dict):
        for value in node.values:
            yield from _long_floats(value)


def exact_float_comparisons(source: str, name: str) -> list[str]:
    """`name:line: comparison` for each `==`/`!=` of `source` against a long float literal."""
    found = set()
    for node in ast.walk(ast.parse(source, filename=name)):
        if not isinstance(node, ast.Compare):
            continue
        operands = [node.left, *node.comparators]
        for i, op in enumerate(node.ops):
            if isinstance(op, ast.Eq | ast.NotEq):
                for side in operands[i : i + 2]:
                    found.update((lit.lineno, ast.unparse(node)) for lit in _long_floats(side))
    return [f"{name}:{line}: {text}" for line, text in sorted(found)]


def test_the_scan_finds_an_exact_comparison_with_a_recorded_float():
    # the line that failed on an AMD EPYC (it gave 16.08755930556665)
    assert exact_float_comparisons("assert a == 16.0875593055666\n", "t.py") == [
        "t.py:1: a == 16.0875593055666"
    ]
    flagged = [
        "assert 0.8331142675775253 != b",
        "assert a == -16.0875593055666",
        "assert a[0] == b == 0.8331142675775253",
        "assert list(x) == [1.0, 16.0875593055666]",
        "assert t == (3, 1.2345678e-05)",
        "assert d == {'fitness': 16.0875593055666}",
        "if x == 0.12345678:\n    pass",
    ]
    for line in flagged:
        assert len(exact_float_comparisons(line, "t.py")) == 1, line


def test_the_scan_leaves_short_literals_integers_and_tolerances_alone():
    kept = [
        "assert a == 0.5",
        "assert eta == [0.5, 0.25, -0.065]",
        "assert n == 1500 and end == 'time'",
        "assert big == 100000000.0 and tiny == 1e-12",
        "assert f == golden.approx(16.0875593055666)",
        "assert f == pytest.approx(16.0875593055666, rel=1e-7)",
        "assert a < 16.0875593055666",
        "x = 16.0875593055666",
        "assert s == '16.0875593055666'",
    ]
    for line in kept:
        assert exact_float_comparisons(line, "t.py") == [], line


def test_significant_digits():
    assert significant_digits(16.0875593055666) == 15
    assert significant_digits(0.8331142675775253) == 16
    assert significant_digits(0.12345678) == 8
    assert significant_digits(1234567.0) == 7
    assert significant_digits(0.5) == significant_digits(-0.5) == 1
    assert significant_digits(1.5e-300) == 2
    assert significant_digits(float("inf")) == significant_digits(float("nan")) == 0


def test_no_test_compares_exactly_with_a_recorded_float():
    found = []
    for path in sorted(TESTS.rglob("*.py")):
        name = path.relative_to(TESTS.parent).as_posix()
        found += exact_float_comparisons(path.read_text(encoding="utf-8"), name)
    assert not found, (
        "exact comparison with a float recorded on one machine (another CPU rounds the last "
        "bits differently); use tests/golden.py, `x == golden.approx(LITERAL)`:\n"
        + "\n".join(found)
    )
