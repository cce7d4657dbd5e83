"""The cell description (robots/cell.toml): arm mounts, control cycle, physics step, sensors."""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from skilllang.cell.api import SafetyLimits


class CellConfigError(ValueError):
    """A cell description or scenario file that cannot be used (message says why and where)."""


# tomllib (Python 3.11) gives a mistake's position only inside its message
_TOML_POSITION = re.compile(r"(?P<message>.*) \(at line (?P<line>\d+), column (?P<column>\d+)\)",
                            re.DOTALL)


def toml_error(path: Path, text: str, exc: tomllib.TOMLDecodeError) -> CellConfigError:
    """`path:line:col: not valid TOML: message`, then the line and a caret under the column, as
    a skill file's mistakes read (with no position, as at the end of the document: `path: ...`)."""
    found = _TOML_POSITION.fullmatch(str(exc))
    if found is None:
        return CellConfigError(f"{path}: not valid TOML: {exc}")
    line, column = int(found["line"]), int(found["column"])
    out = f"{path}:{line}:{column}: not valid TOML: {found['message']}"
    lines = text.split("\n")
    if 1 <= line <= len(lines):
        shown = "".join(c if c.isprintable() else " " for c in lines[line - 1])
        out += f"\n    {shown}\n    {' ' * (column - 1)}^"
    return CellConfigError(out)


def data_dir() -> Path:
    """The robots/ directory: the installed package's copy first, then the repository's."""
    installed = Path(__file__).resolve().parent.parent / "_data" / "robots"
    if (installed / "cell.toml").is_file():
        return installed
    repo = Path(__file__).resolve().parent.parent.parent / "robots"
    if (repo / "cell.toml").is_file():
        return repo
    raise CellConfigError(f"no robots/cell.toml found in {installed} or {repo}")


@dataclass(frozen=True)
class ArmMount:
    name: str
    base_position: tuple[float, float, float]
    base_rpy: tuple[float, float, float]


@dataclass(frozen=True)
class ControlSpec:
    position_gains: tuple[float, ...]  # N*m/rad per joint
    velocity_gains: tuple[float, ...]  # N*m*s/rad per joint
    max_torques: tuple[float, ...]  # N*m per joint
    ik_iterations: int
    finger_force: float


@dataclass(frozen=True)
class CellDescription:
    urdf: Path
    control_period: float
    physics_steps_per_cycle: int
    gravity: float
    solver_iterations: int
    filter_time_constant: float
    delay_cycles: int
    safety: SafetyLimits
    control: ControlSpec
    arms: tuple[ArmMount, ...]

    @property
    def physics_dt(self) -> float:
        return self.control_period / self.physics_steps_per_cycle


def _get(table: dict, key: str, where: str) -> object:
    if key not in table:
        raise CellConfigError(f"{where}: missing key '{key}'")
    return table[key]


def _floats(value: object, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise CellConfigError(f"{where}: expected a list of {n} numbers, got {value!r}")
    try:
        return tuple(float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise CellConfigError(f"{where}: expected numbers, got {value!r}") from exc


def load_description(path: Path | None = None) -> CellDescription:
    """Read a cell description TOML (default: robots/cell.toml) into a CellDescription."""
    path = Path(path) if path is not None else data_dir() / "cell.toml"
    try:
        text = path.read_text()
    except FileNotFoundError as exc:
        raise CellConfigError(f"cell description not found: {path}") from exc
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise toml_error(path, text, exc) from exc
    w = str(path)
    cell, sensor = _get(raw, "cell", w), _get(raw, "sensor", w)
    safety, control, arms = _get(raw, "safety", w), _get(raw, "control", w), _get(raw, "arms", w)
    try:
        urdf = path.parent / str(_get(cell, "urdf", f"{w} [cell]"))
        mounts = tuple(
            ArmMount(
                name,
                _floats(_get(t, "base_position", f"{w} [arms.{name}]"), 3, f"{w} [arms.{name}]"),
                _floats(_get(t, "base_rpy", f"{w} [arms.{name}]"), 3, f"{w} [arms.{name}]"),
            )
            for name, t in arms.items()
        )
        desc = CellDescription(
            urdf=urdf,
            control_period=float(_get(cell, "control_period", w)),
            physics_steps_per_cycle=int(_get(cell, "physics_steps_per_cycle", w)),
            gravity=float(_get(cell, "gravity", w)),
            solver_iterations=int(cell.get("solver_iterations", 50)),
            filter_time_constant=float(_get(sensor, "filter_time_constant", w)),
            delay_cycles=int(_get(sensor, "delay_cycles", w)),
            safety=SafetyLimits(float(_get(safety, "max_force", w)),
                                float(_get(safety, "max_torque", w)),
                                float(_get(safety, "max_tool_speed", w)),
                                float(_get(safety, "max_tool_turn_speed", w))),
            control=ControlSpec(
                _floats(_get(control, "position_gains", w), 6, f"{w} position_gains"),
                _floats(_get(control, "velocity_gains", w), 6, f"{w} velocity_gains"),
                _floats(_get(control, "max_torques", w), 6, f"{w} max_torques"),
                int(_get(control, "ik_iterations", w)),
                float(_get(control, "finger_force", w)),
            ),
            arms=mounts,
        )
    except (TypeError, ValueError, AttributeError) as exc:
        if isinstance(exc, CellConfigError):
            raise
        raise CellConfigError(f"{w}: bad value: {exc}") from exc
    if not urdf.is_file():
        raise CellConfigError(f"{w}: URDF not found: {urdf}")
    if desc.physics_steps_per_cycle < 1 or desc.control_period <= 0:
        raise CellConfigError(f"{w}: control_period and physics_steps_per_cycle must be positive")
    if desc.delay_cycles < 0:
        raise CellConfigError(f"{w}: delay_cycles must be >= 0")
    if tuple(m.name for m in mounts) != ("bolt_hand", "nut_hand"):
        raise CellConfigError(f"{w}: expected arms bolt_hand and nut_hand, got "
                              f"{[m.name for m in mounts]}")
    return desc
