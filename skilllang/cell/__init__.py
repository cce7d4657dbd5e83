"""skilllang.cell: the Cell interface and the simulated two-arm cell in PyBullet."""

from skilllang.cell.api import (
    CLOCKWISE,
    ArmState,
    BodyPose,
    Cell,
    SafetyLimits,
    Scenario,
    VisualShape,
)
from skilllang.cell.description import CellConfigError, load_description
from skilllang.cell.scenario import (
    PARAMS,
    load_scenario,
    named_scenario,
    scenario_names,
    unused_params,
    with_params,
)

__all__ = [
    "CLOCKWISE",
    "PARAMS",
    "ArmState",
    "BodyPose",
    "Cell",
    "CellConfigError",
    "PyBulletCell",
    "SafetyLimits",
    "Scenario",
    "VisualShape",
    "load_description",
    "load_scenario",
    "named_scenario",
    "scenario_names",
    "unused_params",
    "with_params",
]


def __getattr__(name: str) -> object:
    # PyBulletCell imports pybullet; load it only when asked so that skilllang.cell.api users
    # (the runtime, the recorder) never pull in the simulator.
    if name == "PyBulletCell":
        from skilllang.cell.pybullet_cell import PyBulletCell

        return PyBulletCell
    raise AttributeError(name)
