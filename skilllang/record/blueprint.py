"""The default viewer layout stored in every recording: cell, per-arm signals, learning."""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from skilllang.record import paths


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


def default_blueprint(arms: Sequence[str]) -> rrb.Blueprint:
    """Three columns: the 3D cell over the text logs; per-arm time series; learning."""
    cell_column = rrb.Vertical(
        rrb.Spatial3DView(name="Cell", origin=paths.CELL),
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
        rrb.Spatial3DView(name="Control surface", origin="learning/surface"),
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
