"""The default viewer layout stored in every recording: cell, per-arm signals, learning."""

from __future__ import annotations

import math
from collections.abc import Sequence

import rerun.blueprint as rrb

from skilllang.record import paths

Point = tuple[float, float, float]
SURFACE_PITCH = 1.5  # the control surfaces' unit cubes stand in a grid, this far apart


def surface_grid(count: int) -> int:
    """Columns of the grid of `count` surfaces: about square, so that a narrow view holds it."""
    return max(1, math.ceil(math.sqrt(count)))


def surface_origin(slot: int, count: int) -> Point:
    """Where the `slot`-th of `count` surfaces' unit cube stands: left to right, then the next
    row down (rows go down in z, so a front view sees every one-input curve face on). A
    count of 0 (not known) puts them all in one row."""
    columns = surface_grid(count) if count > 0 else slot + 1
    return (SURFACE_PITCH * (slot % columns), 0.0, -SURFACE_PITCH * (slot // columns))


def surface_eye(count: int) -> tuple[Point, Point]:
    """A camera on the grid of `count` unit cubes, from the front (-y) and a little above,
    far enough back that the whole grid is within 20 degrees of its axis."""
    columns = surface_grid(count)
    rows = math.ceil(count / columns)
    width, height = (SURFACE_PITCH * (n - 1) + 1.0 for n in (columns, rows))
    centre = (width / 2, 0.5, 1.0 - height / 2)
    # a sphere around the grid seen under 2 x 17 degrees: distance = radius / tan(17 deg)
    distance = 0.5 * math.sqrt(width**2 + height**2 + 1.0) / math.tan(math.radians(17.0))
    up = math.radians(20.0)  # looking down a little: a surface's height still reads
    return (centre[0], centre[1] - distance * math.cos(up),
            centre[2] + distance * math.sin(up)), centre


def _arm_series(arm: str, quantity: str) -> rrb.TimeSeriesView:
    """Measured and desired `quantity` of one arm in one plot, its error in the next."""
    measured, desired, _ = paths.signal_kinds(quantity)
    origin = f"arms/{paths.part(arm)}"
    return rrb.TimeSeriesView(
        name=f"{arm} {quantity}",
        origin=origin,
        contents=[f"$origin/{measured}/**", f"$origin/{desired}/**"],
    )


def _arm_error(arm: str, quantity: str) -> rrb.TimeSeriesView:
    _, _, error = paths.signal_kinds(quantity)
    return rrb.TimeSeriesView(
        name=f"{arm} {error}",
        origin=f"arms/{paths.part(arm)}/{error}",
    )


# The practice-step figures the learning column plots, each in a tab of its own.
PRACTICE_TABS: tuple[tuple[str, str], ...] = (
    ("success", "Success per step"), ("sim_time_s", "Duration per step (s)"),
    ("regrasps", "Re-grasps per step"), ("cycles", "Control cycles per step"),
)


def _camera(eye: tuple[Point, Point] | None) -> rrb.EyeControls3D | None:
    if eye is None:
        return None
    return rrb.EyeControls3D(position=eye[0], look_target=eye[1], eye_up=(0.0, 0.0, 1.0))


def default_blueprint(arms: Sequence[str], eye: tuple[Point, Point] | None = None,
                      surfaces: int = 0) -> rrb.Blueprint:
    """Three columns: the 3D cell over the text logs; per-arm time series; learning.
    `eye` (position, look target; world, m, z up) sets the cell view's camera; without it the
    viewer picks one of its own, which may open close up on a part. `surfaces`, the number of
    control surfaces the run will log, frames the surface view on all of them (the viewer's
    own camera left the third and fourth out)."""
    controls = _camera(eye)
    cell_column = rrb.Vertical(
        rrb.Spatial3DView(name="Cell", origin=paths.CELL, eye_controls=controls),
        rrb.Tabs(
            rrb.TextLogView(name="Events", origin=paths.EVENTS),
            rrb.TextLogView(name="Phases", origin=paths.PHASE),
            rrb.TextDocumentView(name="Parameters", origin=paths.RUN_PARAMS),
            rrb.TextDocumentView(name="Summary", origin=paths.RUN_SUMMARY),
            rrb.TextDocumentView(name="Practice step", origin=paths.PRACTICE_SUMMARY),
        ),
        row_shares=[3, 2],
    )
    signals_column = rrb.Vertical(
        rrb.Tabs(*[_arm_series(arm, "force") for arm in arms]),
        rrb.Tabs(
            *[_arm_error(arm, "force") for arm in arms],
            *[_arm_series(arm, "torque") for arm in arms],
            *[_arm_error(arm, "torque") for arm in arms],
        ),
        rrb.TimeSeriesView(name="Controller outputs", origin="controllers"),
        rrb.TimeSeriesView(name="Phase", origin=paths.PHASE_INDEX),
        row_shares=[3, 3, 3, 1],
    )
    learning_column = rrb.Vertical(
        rrb.TimeSeriesView(name="Learning curve: MSE of force", origin="learning/mse_force"),
        rrb.Spatial3DView(name="Control surface", origin="learning/surface",
                          eye_controls=_camera(surface_eye(surfaces) if surfaces else None)),
        # one tab per figure: success (0/1), seconds and cycle counts share no scale
        rrb.Tabs(*[rrb.TimeSeriesView(name=name, origin=paths.practice_value(key))
                   for key, name in PRACTICE_TABS]),
        row_shares=[2, 3, 1],
    )
    return rrb.Blueprint(
        rrb.Horizontal(cell_column, signals_column, learning_column, column_shares=[3, 3, 2]),
        rrb.TimePanel(timeline=paths.RUN_TIME),
        collapse_panels=False,
    )
