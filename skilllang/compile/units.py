"""Units of physical numbers: parse a unit expression to an SI scale and a dimension vector."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

# Dimension exponents over (force N, length m, angle rad, time s). Force is a base dimension
# here because the skills never need mass; angle is one because deg vs mm must not mix.
Dim = tuple[int, int, int, int]

FORCE: Dim = (1, 0, 0, 0)
TORQUE: Dim = (1, 1, 0, 0)
LENGTH: Dim = (0, 1, 0, 0)
ANGLE: Dim = (0, 0, 1, 0)
TIME: Dim = (0, 0, 0, 1)
SPEED: Dim = (0, 1, 0, -1)
ANGULAR_SPEED: Dim = (0, 0, 1, -1)
NONE: Dim = (0, 0, 0, 0)

ATOMS: dict[str, tuple[float, Dim]] = {
    "N": (1.0, FORCE),
    "mN": (1e-3, FORCE),
    "kN": (1e3, FORCE),
    "Nm": (1.0, TORQUE),
    "m": (1.0, LENGTH),
    "cm": (1e-2, LENGTH),
    "mm": (1e-3, LENGTH),
    "um": (1e-6, LENGTH),
    "rad": (1.0, ANGLE),
    "deg": (math.pi / 180.0, ANGLE),
    "s": (1.0, TIME),
    "ms": (1e-3, TIME),
}

# What people call a dimension in an error message.
DIM_NAMES: dict[Dim, str] = {
    FORCE: "a force (N)",
    TORQUE: "a torque (N*m)",
    LENGTH: "a length (mm)",
    ANGLE: "an angle (deg)",
    TIME: "a time (s)",
    SPEED: "a speed (mm/s)",
    ANGULAR_SPEED: "an angular speed (deg/s)",
    (-1, 1, 0, 0): "a translation's learning rate (mm/N)",
    (-1, -1, 1, 0): "a rotation's learning rate (deg/(N*m))",
    (-1, 0, 1, 0): "a rate in deg/N",
    (0, -1, 1, 0): "a rate in deg/mm",
    (1, -3, 0, 0): "a gain in N/mm^3",
    (1, -2, 0, 0): "a gain in N*m/mm^3",
    (1, -1, 0, 0): "a stiffness (N/mm)",
}


def describe(dim: Dim) -> str:
    return DIM_NAMES.get(dim, f"a quantity in {unit_text_of(dim)} (SI)")


def unit_text_of(dim: Dim) -> str:
    parts = [(sym, e) for sym, e in zip(("N", "m", "rad", "s"), dim, strict=True) if e]
    num = "*".join(s + (f"^{e}" if e != 1 else "") for s, e in parts if e > 0) or "1"
    den = "*".join(s + (f"^{-e}" if e != -1 else "") for s, e in parts if e < 0)
    return num + ("/" + den if den else "")


@dataclass(frozen=True)
class Unit:
    text: str
    scale: float  # multiply a source number by this to get SI
    dim: Dim


MAX_POWER = 6  # of a unit atom: N/mm^3 needs 3; nothing physical here needs more


class UnitError(ValueError):
    """A unit expression that cannot be read."""


_TOKEN = re.compile(r"\s*([A-Za-z]+|\^-?\d+|[*/()])")


def _tokens(text: str) -> list[str]:
    pos, out = 0, []
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if not m:
            raise UnitError(f"cannot read unit {text!r}")
        out.append(m.group(1))
        pos = m.end()
    return out


def _mul(a: tuple[float, Dim], b: tuple[float, Dim], power: int) -> tuple[float, Dim]:
    try:
        scale = a[0] * b[0] ** power
    except (ZeroDivisionError, OverflowError):
        scale = 0.0
    if not (math.isfinite(scale) and scale > 0.0):  # nested powers beyond any float
        raise UnitError("the unit's scale is out of range")
    dim = tuple(x + power * y for x, y in zip(a[1], b[1], strict=True))
    return scale, dim  # type: ignore[return-value]


def parse_unit(text: str) -> Unit:
    """`deg/(N*m)` -> Unit(scale=pi/180, dim=(-1, -1, 1, 0)); raises UnitError."""
    toks = _tokens(text)
    pos = 0

    def factor() -> tuple[float, Dim]:
        nonlocal pos
        if pos >= len(toks):
            raise UnitError(f"unit {text!r} ends too early")
        tok = toks[pos]
        pos += 1
        if tok == "(":
            value = product()
            if pos >= len(toks) or toks[pos] != ")":
                raise UnitError(f"unit {text!r}: missing ')'")
            pos += 1
        elif tok in ATOMS:
            value = ATOMS[tok]
        else:
            known = ", ".join(ATOMS)
            raise UnitError(f"unknown unit {tok!r} (known units: {known})")
        if pos < len(toks) and toks[pos].startswith("^"):
            power = int(toks[pos][1:])
            if abs(power) > MAX_POWER:  # mm^99 would under- or overflow the scale to 0 or inf
                raise UnitError(f"unit {text!r}: the power {power} is out of range "
                                f"(at most {MAX_POWER})")
            value = _mul((1.0, NONE), value, power)
            pos += 1
        return value

    def product() -> tuple[float, Dim]:
        nonlocal pos
        value = factor()
        while pos < len(toks) and toks[pos] in "*/":
            op = toks[pos]
            pos += 1
            value = _mul(value, factor(), 1 if op == "*" else -1)
        return value

    scale, dim = product()
    if pos != len(toks):
        raise UnitError(f"cannot read unit {text!r}")
    return Unit(text, scale, dim)
