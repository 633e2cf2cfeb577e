"""HRDF's number syntax: floating point formulas, rotations and translations (a parser, never ``eval``).

The grammar is HEBI's (HRDF 1.1.0 and later)::

    formula  := sum
    sum      := product (('+' | '-') product)*
    product  := unary (('*' | '/') unary)*
    unary    := ('+' | '-') unary | primary
    primary  := NUMBER | 'pi' | '(' sum ')'
    NUMBER   := (DIGITS '.' DIGITS? | '.' DIGITS | DIGITS) (('e' | 'E') ('+' | '-')? DIGITS)?

Whitespace between tokens is ignored. ``pi`` is case sensitive. A rotation is a
product of ``Rx(formula)``, ``Ry(formula)``, ``Rz(formula)`` joined by ``*``
(radians), or 9 numbers (row-major, separated by whitespace); a translation is
3 numbers separated by whitespace. Each of those numbers may itself be a
formula written without spaces (``pi/4``), as HEBI's library reads them.

Catalog ``mass`` formulas use the same syntax, where ``{name}`` stands for a
parameter of the module.

Bounds: a formula has at most :data:`MAX_FORMULA_CHARS` characters and
:data:`MAX_FORMULA_DEPTH` nested parentheses and signs; every literal and
every intermediate value is finite and at most :data:`MAX_FORMULA_ABS` in
magnitude; division by zero is refused. Evaluation is in double precision
(HEBI's library evaluates ``pi`` in single precision: see docs/hebi.md).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from rmms_cli.errors import RmmsInputError
from rmms_cli.spatial import se3
from rmms_cli.spatial.notation import MAX_ABS_VALUE

#: Longest formula (or rotation / translation attribute) read, in characters.
MAX_FORMULA_CHARS = 1000
#: Deepest nesting of parentheses and unary signs.
MAX_FORMULA_DEPTH = 50
#: Largest magnitude of any literal or intermediate value.
MAX_FORMULA_ABS = MAX_ABS_VALUE

_TOKEN = re.compile(
    r"""\s*(?:
      (?P<num>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)
    | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
    | \{\s*(?P<param>[A-Za-z_][A-Za-z0-9_]*)\s*\}
    | (?P<op>[-+*/()])
    )""",
    re.VERBOSE,
)
_WORD = re.compile(r"[A-Za-z0-9_.]")


def _shown(text: str, limit: int = 40) -> str:
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")


def _tokens(text: str, allow_params: bool, what: str) -> list[tuple[str, str | float, int]]:
    """(kind, value, position) tokens; kinds: num, pi, param, op, R (Rx/Ry/Rz), end."""
    if len(text) > MAX_FORMULA_CHARS:
        raise RmmsInputError(f"{what} is {len(text)} characters long, more than the limit of {MAX_FORMULA_CHARS}")
    out: list[tuple[str, str | float, int]] = []
    pos = 0
    n = len(text)
    while True:
        while pos < n and text[pos] in " \t\r\n":
            pos += 1
        if pos >= n:
            out.append(("end", "", pos))
            return out
        m = _TOKEN.match(text, pos)
        if m is None:
            raise RmmsInputError(f"{what} {_shown(text)}: unexpected character {text[pos]!r} at character {pos + 1}")
        group = m.lastgroup
        assert group is not None  # every alternative of _TOKEN is a named group
        start = m.start(group)
        if m.lastgroup == "num":
            if m.end() < n and _WORD.match(text, m.end()):
                raise RmmsInputError(f"{what} {_shown(text)}: {text[start:m.end() + 1]!r} at character {start + 1} is not a number")
            value = float(m.group("num"))
            if not math.isfinite(value) or abs(value) > MAX_FORMULA_ABS:
                raise RmmsInputError(f"{what} {_shown(text)}: the number at character {start + 1} is larger than {MAX_FORMULA_ABS:g} in magnitude")
            out.append(("num", value, start))
        elif m.lastgroup == "name":
            word = m.group("name")
            if word == "pi":
                out.append(("pi", math.pi, start))
            elif word in ("Rx", "Ry", "Rz"):
                out.append(("R", word[1], start))
            else:
                hint = " (pi is written in lower case)" if word.lower() == "pi" else ""
                raise RmmsInputError(f"{what} {_shown(text)}: unknown name {word!r} at character {start + 1}{hint}; only numbers, pi, + - * / and ( ) are allowed")
        elif m.lastgroup == "param":
            if not allow_params:
                raise RmmsInputError(f"{what} {_shown(text)}: a {{placeholder}} at character {start + 1} is not allowed here")
            out.append(("param", m.group("param"), start))
        else:
            out.append(("op", m.group("op"), start))
        pos = m.end()


@dataclass(frozen=True)
class Formula:
    """A parsed formula: its program in postfix order, and the parameter names it uses.

    ``program`` items are ``("num", value)``, ``("param", name)``, ``("neg",)`` or
    ``("op", "+" | "-" | "*" | "/")``.
    """

    text: str
    program: tuple[tuple, ...]
    names: frozenset[str]

    def evaluate(self, values: Mapping[str, float] | None = None) -> float:
        """The value, with ``values`` for the ``{name}`` parameters.

        Raises
        ------
        RmmsInputError
            For a division by zero, a value beyond :data:`MAX_FORMULA_ABS`, or a parameter without a value.
        """
        stack: list[float] = []
        for item in self.program:
            kind = item[0]
            if kind == "num":
                stack.append(item[1])
                continue
            if kind == "param":
                if values is None or item[1] not in values:
                    raise RmmsInputError(f"formula {_shown(self.text)}: placeholder {{{item[1]}}} has no parameter")
                x = float(values[item[1]])
            elif kind == "neg":
                x = -stack.pop()
            else:
                b = stack.pop()
                a = stack.pop()
                op = item[1]
                if op == "+":
                    x = a + b
                elif op == "-":
                    x = a - b
                elif op == "*":
                    x = a * b
                else:
                    if b == 0.0:
                        raise RmmsInputError(f"formula {_shown(self.text)}: division by zero")
                    x = a / b
            if not math.isfinite(x) or abs(x) > MAX_FORMULA_ABS:
                raise RmmsInputError(f"formula {_shown(self.text)}: a value reaches {x:g}, beyond the limit of {MAX_FORMULA_ABS:g} in magnitude")
            stack.append(x)
        return stack[0]


class _Parser:
    """Recursive descent over the tokens; recursion only for parentheses and signs (bounded)."""

    def __init__(self, text: str, tokens: list[tuple[str, str | float, int]], what: str):
        self.text = text
        self.tokens = tokens
        self.i = 0
        self.what = what
        self.depth = 0
        self.out: list[tuple] = []
        self.names: set[str] = set()

    def peek(self) -> tuple[str, str | float, int]:
        return self.tokens[self.i]

    def fail(self, expected: str) -> RmmsInputError:
        kind, value, pos = self.peek()
        found = "the end" if kind == "end" else repr(self.text[pos : pos + 12].split()[0] if kind != "end" else "")
        if kind in ("op", "R"):
            found = repr(("R" + str(value)) if kind == "R" else value)
        where = "at the end" if kind == "end" else f"at character {pos + 1}"
        return RmmsInputError(f"{self.what} {_shown(self.text)}: expected {expected} {where}, found {found}")

    def nest(self) -> None:
        self.depth += 1
        if self.depth > MAX_FORMULA_DEPTH:
            raise RmmsInputError(f"{self.what} {_shown(self.text)}: nested more than {MAX_FORMULA_DEPTH} deep")

    def sum(self) -> None:
        self.product()
        while self.peek()[0] == "op" and self.peek()[1] in ("+", "-"):
            op = self.tokens[self.i][1]
            self.i += 1
            self.product()
            self.out.append(("op", op))

    def product(self) -> None:
        self.unary()
        while self.peek()[0] == "op" and self.peek()[1] in ("*", "/"):
            op = self.tokens[self.i][1]
            self.i += 1
            self.unary()
            self.out.append(("op", op))

    def unary(self) -> None:
        kind, value, _ = self.peek()
        if kind == "op" and value in ("+", "-"):
            self.i += 1
            self.nest()
            self.unary()
            self.depth -= 1
            if value == "-":
                self.out.append(("neg",))
            return
        self.primary()

    def primary(self) -> None:
        kind, value, _ = self.peek()
        if kind in ("num", "pi"):
            self.out.append(("num", value))
            self.i += 1
        elif kind == "param":
            self.out.append(("param", value))
            self.names.add(str(value))
            self.i += 1
        elif kind == "op" and value == "(":
            self.i += 1
            self.nest()
            self.sum()
            self.depth -= 1
            if not (self.peek()[0] == "op" and self.peek()[1] == ")"):
                raise self.fail("')'")
            self.i += 1
        else:
            raise self.fail("a number, pi or '('")

    def formula(self) -> Formula:
        start = len(self.out)
        self.sum()
        prog = tuple(self.out[start:])
        return Formula(text=self.text, program=prog, names=frozenset(self.names))


def parse_formula(text: str, allow_params: bool = False, what: str = "formula") -> Formula:
    """Parse a floating point formula (see the module docstring).

    Raises
    ------
    RmmsInputError
        Saying where the formula stops making sense.
    """
    if not isinstance(text, str):
        raise RmmsInputError(f"{what} must be text, got {type(text).__name__}")
    p = _Parser(text, _tokens(text, allow_params, what), what)
    f = p.formula()
    if p.peek()[0] != "end":
        raise p.fail("an operator (+ - * /)")
    return f


def evaluate_formula(text: str, what: str = "formula") -> float:
    """The value of a formula without parameters (``"pi / 4"`` -> 0.785...)."""
    return parse_formula(text, what=what).evaluate()


def _numbers(text: str, count: int, what: str) -> list[float]:
    if len(text) > MAX_FORMULA_CHARS:
        raise RmmsInputError(f"{what} is {len(text)} characters long, more than the limit of {MAX_FORMULA_CHARS}")
    items = text.split()
    if len(items) != count:
        raise RmmsInputError(f"{what} {_shown(text)}: expected {count} numbers separated by spaces, got {len(items)}")
    return [evaluate_formula(t, what=f"{what} value {k + 1}") for k, t in enumerate(items)]


def parse_translation(text: str, what: str = "translation") -> np.ndarray:
    """``"x y z"`` (metres) -> (3,)."""
    return np.array(_numbers(text, 3, what))


def parse_rotation(text: str, what: str = "rotation") -> np.ndarray:
    """``"Rx(pi/2)*Rz(a)"`` or 9 numbers (row-major) -> (3, 3) rotation.

    Raises
    ------
    RmmsInputError
        For a syntax error, or 9 numbers that are not a rotation (to 1e-6).
    """
    if len(text) > MAX_FORMULA_CHARS:
        raise RmmsInputError(f"{what} is {len(text)} characters long, more than the limit of {MAX_FORMULA_CHARS}")
    if text.lstrip()[:1] != "R":
        if "(" in text and len(text.split()) != 9:
            raise RmmsInputError(f"{what} {_shown(text)}: expected a product of Rx(...), Ry(...), Rz(...) (case sensitive) or 9 numbers")
        R = np.eye(4)
        R[:3, :3] = np.array(_numbers(text, 9, what)).reshape(3, 3)
        defect = se3.rigid_defect(R)
        if defect:
            raise RmmsInputError(f"{what} {_shown(text)} is not a rotation matrix: {defect}")
        return se3.orthonormalize(R)[:3, :3]
    p = _Parser(text, _tokens(text, False, what), what)
    R = np.eye(4)
    while True:
        kind, axis, _ = p.peek()
        if kind != "R":
            raise p.fail("Rx(, Ry( or Rz(")
        p.i += 1
        if not (p.peek()[0] == "op" and p.peek()[1] == "("):
            raise p.fail("'('")
        p.i += 1
        angle = p.formula().evaluate()
        p.out.clear()
        if not (p.peek()[0] == "op" and p.peek()[1] == ")"):
            raise p.fail("')'")
        p.i += 1
        R = R @ se3.rot(str(axis), angle)
        if p.peek()[0] == "end":
            return R[:3, :3]
        if not (p.peek()[0] == "op" and p.peek()[1] == "*"):
            raise p.fail("'*' or the end")
        p.i += 1


__all__ = [
    "Formula",
    "MAX_FORMULA_ABS",
    "MAX_FORMULA_CHARS",
    "MAX_FORMULA_DEPTH",
    "evaluate_formula",
    "parse_formula",
    "parse_rotation",
    "parse_translation",
]
