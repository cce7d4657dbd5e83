"""The recording's one entity-path scheme (documented in docs/recording.md); pure functions."""

from __future__ import annotations

from collections.abc import Sequence

import rerun as rr

# Timelines: time within the practice step, time over the whole run, and the step index.
SIM_TIME = "sim_time"
RUN_TIME = "run_time"
PRACTICE = "practice"

CELL = "cell"
EVENTS = "events"
PHASE = "phase"
PHASE_INDEX = "phase/index"
RUN_PARAMS = "run/params"
RUN_SUMMARY = "run/summary"
PRACTICE_SUMMARY = "learning/practice_summary"

AXES: tuple[str, ...] = ("x", "y", "z")
# The six wrench components in ArmFrame order, as (quantity, axis) of the entity path.
WRENCH_PARTS: tuple[tuple[str, str], ...] = tuple(
    [("force", a) for a in AXES] + [("torque", a) for a in AXES]
)


def part(name: str) -> str:
    """One entity-path part for a free-form name ("bolt_hand/link3" stays one part)."""
    if not name:
        raise ValueError("an entity name must not be empty")
    return rr.escape_entity_path_part(name)


def body(name: str) -> str:
    """A drawn link or part: one flat child of `cell`, so body transforms never compose."""
    return f"{CELL}/{part(name)}"


def arm_signal(arm: str, kind: str, axis: str) -> str:
    """kind: force, torque, desired_force, desired_torque, force_error, torque_error."""
    return f"arms/{part(arm)}/{kind}/{axis}"


def arm_tool_position(arm: str) -> str:
    return f"arms/{part(arm)}/tool_position"


def arm_wrist_angle(arm: str) -> str:
    return f"arms/{part(arm)}/wrist_angle"


def controller_output(name: str) -> str:
    return f"controllers/{part(name)}/output"


def mse_force(key: str) -> str:
    return f"learning/mse_force/{part(key)}"


def practice_value(key: str) -> str:
    """A numeric field of a practice step's summary, on the practice timeline."""
    return f"learning/summary/{part(key)}"


def surface(controller: str) -> str:
    return f"learning/surface/{part(controller)}"


def signal_kinds(quantity: str) -> tuple[str, str, str]:
    """("force") -> ("force", "desired_force", "force_error"): measured, desired, error."""
    return quantity, f"desired_{quantity}", f"{quantity}_error"


# Every per-axis signal of an arm in a recording: <kind>.<arm>.<axis> (arm_signal's kinds).
ARM_SIGNAL_KINDS: tuple[str, ...] = ("force", "torque", "desired_force", "desired_torque",
                                     "force_error", "torque_error")


def signal_label(parts: Sequence[str]) -> str | None:
    """The signal name of an entity given as its unescaped path parts, the reverse of the
    functions above: `force_error.bolt_hand.z` (the language's label), `desired_force.<arm>.z`,
    `wrist_angle.<arm>`, `tool_position.<arm>`, `phase` (the phase index), a controller's
    name (its output); None for an entity that is no signal."""
    if len(parts) == 4 and parts[0] == "arms" and parts[2] in ARM_SIGNAL_KINDS:
        return f"{parts[2]}.{parts[1]}.{parts[3]}"
    if len(parts) == 3 and parts[0] == "arms" and parts[2] in ("wrist_angle", "tool_position"):
        return f"{parts[2]}.{parts[1]}"
    if len(parts) == 3 and parts[0] == "controllers" and parts[2] == "output":
        return parts[1]
    if "/".join(parts) == PHASE_INDEX:
        return "phase"
    return None


def normalize(path: str) -> str:
    """Entity paths as the store spells them: with one leading slash."""
    return path if path.startswith("/") else "/" + path
