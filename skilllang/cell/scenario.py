"""Scenarios (scene + uncertainties) from TOML files, and the seeded draw of the uncertainties."""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skilllang.cell.api import Scenario
from skilllang.cell.description import CellConfigError, data_dir, toml_error

TASKS: tuple[str, ...] = ("screw", "screw_both", "transport", "grind", "hole_search", "slot")

_LEDGE = ("Both hands hold a wooden ledge (260 mm along world y, 0.3 kg) 100 mm either side of "
          "its centre, a closed chain, at reset. Both tools face down (A = world -z), N along "
          "world -y (along the ledge: a squeeze between the hands reads with opposite signs on "
          "the two sensors' x), O along world -x.")
# task -> what a skill's author needs to know of the scene (docs/cell.md has the details)
SCENES: dict[str, str] = {
    "screw": "The bolt-hand holds a bolt (3 mm pitch) tip down, bolt_start_height_mm above the "
             "threaded hole of a block that the nut-hand holds on a fixture bar. Both tools "
             "face down (A = world -z); the bolt-hand's N is world +x, O world -y.",
    "screw_both": "The thread axis lies along world y between the hands, which face each other "
                  "(the bolt-hand's A along world +y with its N up, the nut-hand's A along "
                  "-y, the nut-hand turned 90 deg about it at reset: its O up). The bolt-hand "
                  "holds the bolt, the nut-hand a nut, the bolt's tip bolt_start_height_mm "
                  "from the nut's face.",
    "transport": _LEDGE,
    "grind": _LEDGE + " A fixed metal bar along world x lies ledge_start_height_mm below the "
                      "ledge (friction bar_friction).",
    "hole_search": _LEDGE + " The ledge has a 12 mm square hole in its middle, "
                            "ledge_start_height_mm above a peg (4.5 mm radius) standing on the "
                            "table.",
    "slot": _LEDGE + " The ledge carries a 20 x 20 x 30 mm block under its middle, above a slot "
                     "along world x between two fixed walls (slot_clearance_mm wider than the "
                     "block).",
}

# name -> (default, meaning). Every uncertainty is drawn from the seed in `draw_uncertainties`.
PARAMS: dict[str, tuple[float, str]] = {
    "grasp_offset_mm": (0.0, "bolt axis off the gripper's rotation axis by this distance, mm; "
                             "direction drawn from the seed"),
    "grasp_tilt_deg": (0.0, "bolt grasped obliquely by this angle, deg; tilt axis drawn"),
    "grip_force_n": (40.0, "jaw normal force on the bolt / ledge, N; the grasp holds up to "
                           "2 * friction * grip force"),
    "grip_friction": (0.5, "friction coefficient between jaws and part"),
    "tracking_error_deg": (0.0, "std of a constant offset on each joint target, deg (drawn)"),
    "vibration_deg": (0.0, "amplitude of a sinusoidal joint-target vibration, deg"),
    "vibration_hz": (8.0, "frequency of the vibration, Hz (phases drawn per joint)"),
    "sensor_noise_n": (0.0, "std of white force noise per sensor sample, N (torque: x 0.02 m)"),
    "sensor_offset_n": (0.0, "std of the zero offset left after tare per force axis, N (drawn)"),
    "calibration_diff": (0.0, "relative gain difference between the two sensors (nut - bolt)"),
    "block_position_error_mm": (0.0, "block / target displaced horizontally by this, mm; "
                                     "direction drawn"),
    "exact_tracking": (0.0, "1: arms follow their IK targets exactly (kinematic), no error"),
    "gravity_compensation": (1.0, "1: joint PD feeds gravity forward; 0: the arms sag"),
    "sensor_gravity_model": (0.0, "1: each sensor subtracts the weight of gripper and held part "
                                  "in the tool's current orientation; 0: only the tare (enough "
                                  "while the tool turns about the vertical)"),
    "bolt_start_height_mm": (15.0, "screw: bolt tip above the hole entrance at reset, mm"),
    "notch_angle_deg": (60.0, "screw: counterclockwise turn from the start to the thread start, "
                              "deg (+- 30 deg drawn from the seed)"),
    "bar_friction": (0.3, "grind: friction coefficient of the metal bar"),
    "slot_clearance_mm": (0.6, "slot: total clearance between the carried block and the slot"),
    "ledge_mass_kg": (0.3, "two-arm tasks: mass of the ledge, kg"),
    "ledge_start_height_mm": (20.0, "grind/hole_search/slot: ledge above contact at reset, mm"),
}

# The parameters only some scenes use, with those scenes' tasks; every other parameter acts in
# every scene (grip, tracking, vibration, sensors, gravity).
_BOLT_TASKS = ("screw", "screw_both")
_LEDGE_TASKS = ("transport", "grind", "hole_search", "slot")
PARAM_TASKS: dict[str, tuple[str, ...]] = {
    "grasp_offset_mm": _BOLT_TASKS,
    "grasp_tilt_deg": _BOLT_TASKS,
    "bolt_start_height_mm": _BOLT_TASKS,
    "notch_angle_deg": _BOLT_TASKS,
    "block_position_error_mm": (*_BOLT_TASKS, "grind", "hole_search", "slot"),
    "bar_friction": ("grind",),
    "slot_clearance_mm": ("slot",),
    "ledge_mass_kg": _LEDGE_TASKS,
    "ledge_start_height_mm": ("grind", "hole_search", "slot"),
}


def param_used(name: str, task: str) -> bool:
    """Whether the scene of `task` uses the parameter `name` (PARAM_TASKS)."""
    return task in PARAM_TASKS.get(name, (task,))


def unused_params(scenario: Scenario) -> list[str]:
    """The parameters a scenario sets that its scene has no use for (`ledge_mass_kg` in a
    screw scene): legal, but a user who sets one expects it to change something."""
    return [k for k in scenario.params if not param_used(k, scenario.task)]


# name -> (lo, hi): the values the cell can represent (a magnitude, a std or a flag is never
# negative; an offset must leave the bolt between the jaws; vibration below the physics rate's
# Nyquist frequency). A value outside is a scenario error, not a strange run.
RANGES: dict[str, tuple[float, float]] = {
    "grasp_offset_mm": (0.0, 10.0),
    "grasp_tilt_deg": (0.0, 30.0),
    "grip_force_n": (0.0, 1000.0),
    "grip_friction": (0.0, 2.0),
    "tracking_error_deg": (0.0, 10.0),
    "vibration_deg": (0.0, 10.0),
    "vibration_hz": (0.0, 100.0),
    "sensor_noise_n": (0.0, 50.0),
    "sensor_offset_n": (0.0, 50.0),
    "calibration_diff": (-0.5, 0.5),
    "block_position_error_mm": (0.0, 50.0),
    "exact_tracking": (0.0, 1.0),
    "gravity_compensation": (0.0, 1.0),
    "sensor_gravity_model": (0.0, 1.0),
    "bolt_start_height_mm": (0.0, 300.0),
    "notch_angle_deg": (0.0, 360.0),
    "bar_friction": (0.0, 2.0),
    "slot_clearance_mm": (0.0, 20.0),
    "ledge_mass_kg": (0.01, 5.0),
    "ledge_start_height_mm": (0.0, 300.0),
}


@dataclass(frozen=True)
class Uncertainties:
    """One seeded draw of a scenario's uncertainties (SI units)."""

    grasp_offset: np.ndarray  # (2,) m, bolt axis in tool N, O
    grasp_tilt: np.ndarray  # (2,) rad, rotation of the bolt about tool N and O
    grasp_max_force: float  # N (and N*m for the angular rows), the grasp constraint's limit
    joint_offsets: dict[str, np.ndarray]  # arm -> (6,) rad
    vibration_amplitude: float  # rad
    vibration_hz: float
    vibration_phase: dict[str, np.ndarray]  # arm -> (6,) rad
    sensor_noise: float  # N per sample
    sensor_offset: dict[str, np.ndarray]  # arm -> (6,) N, N*m
    sensor_gain: dict[str, float]  # arm -> gain
    block_offset: np.ndarray  # (2,) m, world x, y
    notch_angle: float  # rad, counterclockwise turn from the start to the thread start
    exact_tracking: bool
    gravity_compensation: bool
    sensor_gravity_model: bool
    noise_seed: int


def scenario_params(scenario: Scenario) -> dict[str, float]:
    """Defaults overlaid with the scenario's values; unknown names are an error."""
    unknown = sorted(set(scenario.params) - set(PARAMS))
    if unknown:
        # lower-cased first: GRASP_TILT_DEG is as near as grasp_tilt_dg
        near = {u: difflib.get_close_matches(u.lower(), list(PARAMS), n=1, cutoff=0.7)
                for u in unknown}
        named = ", ".join(u + (f" (did you mean {near[u][0]}?)" if near[u] else "")
                          for u in unknown)
        raise CellConfigError(
            f"scenario {scenario.name!r}: unknown parameter(s) {named}; "
            f"known: {', '.join(sorted(PARAMS))}"
        )
    if scenario.task not in TASKS:
        raise CellConfigError(
            f"scenario {scenario.name!r}: unknown task {scenario.task!r}; known: {', '.join(TASKS)}"
        )
    out = {k: v[0] for k, v in PARAMS.items()}
    for k, v in scenario.params.items():
        if not math.isfinite(float(v)):
            raise CellConfigError(f"scenario {scenario.name!r}: {k} = {v} is not finite")
        lo, hi = RANGES[k]
        if not lo <= float(v) <= hi:
            # every digit when :g would round the value onto its bound (20.000001 read "20
            # is outside [0, 20]")
            raise CellConfigError(f"scenario {scenario.name!r}: {k} = {_exact(float(v))} is "
                                  f"outside [{lo:g}, {hi:g}] ({PARAMS[k][1]})")
        out[k] = float(v)
    return out


def _direction(rng: np.random.Generator) -> np.ndarray:
    a = rng.uniform(0.0, 2.0 * np.pi)
    return np.array([np.cos(a), np.sin(a)])


def draw_uncertainties(scenario: Scenario, seed: int, arms: tuple[str, ...]) -> Uncertainties:
    """Draw every uncertainty from numpy's Generator(seed); magnitudes are the scenario's values,
    directions, signs and per-joint values come from the seed."""
    p = scenario_params(scenario)
    rng = np.random.default_rng(seed)
    offset = 1e-3 * p["grasp_offset_mm"] * _direction(rng)
    tilt = np.radians(p["grasp_tilt_deg"]) * _direction(rng)
    joint_offsets = {a: np.radians(p["tracking_error_deg"]) * rng.standard_normal(6) for a in arms}
    phases = {a: rng.uniform(0.0, 2.0 * np.pi, 6) for a in arms}
    sensor_offset = {}
    for a in arms:
        o = np.zeros(6)
        o[:3] = p["sensor_offset_n"] * rng.standard_normal(3)
        o[3:] = 0.02 * p["sensor_offset_n"] * rng.standard_normal(3)
        sensor_offset[a] = o
    d = p["calibration_diff"]
    d_drawn = rng.normal(d, 0.1 * abs(d)) if d != 0.0 else 0.0
    gains = {a: 1.0 + (0.5 if a == "nut_hand" else -0.5) * d_drawn for a in arms}
    block = 1e-3 * p["block_position_error_mm"] * _direction(rng)
    notch = np.radians(p["notch_angle_deg"] + rng.uniform(-30.0, 30.0))
    return Uncertainties(
        grasp_offset=offset,
        grasp_tilt=tilt,
        grasp_max_force=2.0 * p["grip_friction"] * p["grip_force_n"],
        joint_offsets=joint_offsets,
        vibration_amplitude=float(np.radians(p["vibration_deg"])),
        vibration_hz=p["vibration_hz"],
        vibration_phase=phases,
        sensor_noise=p["sensor_noise_n"],
        sensor_offset=sensor_offset,
        sensor_gain=gains,
        block_offset=block,
        notch_angle=float(notch),
        exact_tracking=p["exact_tracking"] >= 0.5,
        gravity_compensation=p["gravity_compensation"] >= 0.5,
        sensor_gravity_model=p["sensor_gravity_model"] >= 0.5,
        noise_seed=int(rng.integers(0, 2**31 - 1)),
    )


def scenario_names() -> list[str]:
    """Names of the scenarios shipped in robots/scenarios/."""
    return sorted(f.stem for f in (data_dir() / "scenarios").glob("*.toml"))


def _from_toml(path: Path) -> Scenario:
    try:
        # utf-8-sig: a byte-order mark (Windows editors) is dropped, as skill files drop it
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise CellConfigError(f"{path}: not a text file (not UTF-8 at byte {exc.start})") from exc
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise toml_error(path, text, exc) from exc
    unknown = sorted(set(raw) - {"name", "task", "params"})
    if unknown:  # e.g. a misspelt [param] table would otherwise be ignored silently
        raise CellConfigError(f"{path}: unknown key {unknown[0]!r}; a scenario has name, task "
                              "and a [params] table")
    if "task" not in raw:
        raise CellConfigError(f"{path}: missing key 'task' (one of {', '.join(TASKS)})")
    for key in ("name", "task"):  # str() would make `name = ["a"]` the scenario "['a']"
        if key in raw and not (isinstance(raw[key], str) and raw[key].strip()):
            raise CellConfigError(f"{path}: {key} must be a non-empty string, got {raw[key]!r}")
    params = raw.get("params", {})
    if not isinstance(params, dict):
        raise CellConfigError(f"{path}: [params] must be a table of numbers")
    values: dict[str, float] = {}
    for k, v in params.items():
        # TOML has real numbers: a string or a boolean is a mistake, not a value to coerce
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise CellConfigError(f"{path}: [params] {k} must be a number, got {v!r}")
        try:
            values[str(k)] = float(v)
        except OverflowError:  # a TOML integer of 309 digits or more
            raise CellConfigError(f"{path}: [params] {k} is too large a number") from None
    sc = Scenario(name=str(raw.get("name", path.stem)), task=str(raw["task"]), params=values)
    scenario_params(sc)  # validate now, not at reset
    return sc


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A named scenario ("default", "offset_2mm", "transport", ...) or a scenario TOML file."""
    path = Path(name_or_path)
    # any existing file but a directory: a pipe too, as bash's `--scenario <(make_scene)` gives
    if path.suffix == ".toml" or (path.exists() and not path.is_dir()):
        if path.is_dir():
            raise CellConfigError(f"{path}: is a directory, not a scenario file")
        if not path.exists():
            raise CellConfigError(f"scenario file not found: {path}")
        return _from_toml(path)
    if path.is_dir() and str(name_or_path) not in scenario_names():
        # not `unknown scenario 'scenes'; known: ...`: it names something, just not a file
        raise CellConfigError(f"{path}: is a directory, not a scenario file")
    return named_scenario(str(name_or_path))


def with_params(scenario: Scenario, overrides: dict[str, float]) -> Scenario:
    """The scenario with some parameters set to other values (`--set key=value`), named
    after them (`default+grasp_tilt_deg=3`); checked as a file's values are."""
    if not overrides:
        return scenario
    params = {**scenario.params, **overrides}
    scenario_params(Scenario(scenario.name, scenario.task, params))  # errors name the scenario
    label = ",".join(f"{k}={_exact(v)}" for k, v in overrides.items())
    return Scenario(name=f"{scenario.name}+{label}", task=scenario.task, params=params)


def _exact(value: float) -> str:
    """A value as short as `:g` writes it (3, 0.1, 1e-07) if that is the value itself, else
    every digit: two runs with other values never get one scenario name."""
    short = f"{value:g}"
    return short if float(short) == value else repr(value)


def named_scenario(name: str) -> Scenario:
    """A scenario of robots/scenarios/ by its name, never a file of that name in the current
    directory: the `scenario grind` a skill names is the shipped one, whatever lies in `.`."""
    named = data_dir() / "scenarios" / f"{name}.toml"
    if not named.is_file():
        known = scenario_names()
        near = difflib.get_close_matches(name.lower(), known, n=1, cutoff=0.7)
        guess = f" (did you mean {near[0]!r}?)" if near else ""
        raise CellConfigError(
            f"unknown scenario {name!r}{guess}; known: {', '.join(known)} "
            "(or give a path to a .toml file)"
        )
    return _from_toml(named)
