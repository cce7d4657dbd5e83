"""The Recorder: one run of a skill into one Rerun `.rrd` file, buffered and sent in columns."""

from __future__ import annotations

import json
import uuid
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from types import TracebackType

import numpy as np
import rerun as rr

from skilllang.cell.api import VisualShape
from skilllang.record import columns, paths
from skilllang.record.blueprint import Point, default_blueprint, surface_origin
from skilllang.record.buffer import StepBuffer, StepColumns
from skilllang.record.frames import CycleFrame, Surface

DEFAULT_ARMS: tuple[str, ...] = ("bolt_hand", "nut_hand")
DEFAULT_CONTROL_PERIOD = 0.02  # s, until a practice step with two cycles has been seen
# Event labels shown as errors in the viewer's text log; everything else is INFO.
ERROR_LABELS: frozenset[str] = frozenset({"abort", "fail", "failure", "error", "safety"})


AXIS_COLORS: dict[str, tuple[int, int, int]] = {
    "x": (230, 80, 80),
    "y": (80, 180, 80),
    "z": (80, 120, 230),
}


# Colours for series that are no axis (controllers, practice-step figures), in the order they
# first appear: the viewer's own colours for them come from hashing the entity path and can
# repeat or all be alike.
PALETTE: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)


def pale(color: tuple[int, int, int], amount: float = 0.5) -> tuple[int, int, int]:
    """`color` mixed with white by `amount` (0: itself, 1: white)."""
    r, g, b = (int(c + (255 - c) * amount) for c in color)
    return (r, g, b)


def series_style(kind: str, axis: str) -> rr.SeriesLines:
    """Legend name and colour of one arm signal; desired values drawn thin and pale."""
    color = AXIS_COLORS.get(axis, (160, 160, 160))
    if kind.startswith("desired_"):
        return rr.SeriesLines(names=[f"{kind.replace('_', ' ')} {axis}"], colors=[pale(color)],
                              widths=[1])
    return rr.SeriesLines(names=[f"{kind.replace('_', ' ')} {axis}"], colors=[color], widths=[2])


def series_named(*names: str) -> rr.SeriesLines:
    """Legend names of a series (one per scalar of the entity); x, y, z get the axis colours."""
    colors = [AXIS_COLORS.get(n, (160, 160, 160)) for n in names]
    return rr.SeriesLines(names=list(names), colors=colors)


def phase_style() -> rr.SeriesLines:
    """The phase index is piecewise constant: draw it as steps."""
    return rr.SeriesLines(names=["phase index"], interpolation_mode="StepAfter")


def controller_style(name: str, slot: int) -> rr.SeriesLines:
    """A controller's output: its name, and the `slot`-th colour of the palette."""
    return rr.SeriesLines(names=[name], colors=[PALETTE[slot % len(PALETTE)]])


def learning_style(name: str, color: tuple[int, int, int]) -> list[rr.AsComponents]:
    """One point per practice step, joined by a line (seed 000 Fig. 4a)."""
    return [
        rr.SeriesLines(names=[name], colors=[color], widths=[1]),
        rr.SeriesPoints(names=[name], colors=[color], markers=["circle"], marker_sizes=[4]),
    ]


def curve_color(key: str, arms: Sequence[str]) -> tuple[int, int, int]:
    """A learning-curve key `arm.axis` in its axis colour, paler for each arm after the first
    (so bolt_hand.z and nut_hand.z are told apart); any other key grey."""
    arm, _, axis = key.rpartition(".")
    color = AXIS_COLORS.get(axis)
    if color is None:
        return (160, 160, 160)
    shade = list(arms).index(arm) if arm in arms else len(arms)
    return pale(color, min(0.3 * shade, 0.8))


def to_jsonable(value: object) -> object:
    """Numbers, strings, lists and dicts as they are; numpy to lists; anything else to str."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)


def _md_cell(value: object) -> str:
    text = value if isinstance(value, str) else json.dumps(to_jsonable(value))
    return text.replace("|", r"\|")  # a bare | would split the markdown cell


def _records(value: object) -> list[Mapping[str, object]] | None:
    """A list of records (a run's practice steps), drawn as a table of its own; else None."""
    if isinstance(value, list | tuple) and value and all(isinstance(v, Mapping) for v in value):
        return list(value)
    return None


def _row_fields(rows: Sequence[Mapping[str, object]]) -> list[tuple[str, str | None]]:
    """The columns of a table of records: each scalar field, and each field of a small dict
    of scalars (an axis triple: `rms_force_error_n.x`); the rest (diagnostics, per-arm and
    per-phase figures) stays in the JSON component."""
    fields: list[tuple[str, str | None]] = []
    for row in rows:
        for key, value in row.items():
            if isinstance(value, Mapping):
                subs = [(key, k) for k, v in value.items() if not isinstance(v, Mapping | list)]
                if len(subs) == len(value) <= 3:
                    fields += [f for f in subs if f not in fields]
            elif (key, None) not in fields and not (
                    isinstance(value, list) and any(isinstance(v, Mapping | list) for v in value)):
                fields.append((key, None))
    return fields


def _row_value(row: Mapping[str, object], key: str, sub: str | None) -> str:
    value = row.get(key)
    if sub is not None:
        value = value.get(sub) if isinstance(value, Mapping) else None
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return ", ".join(str(v) for v in value)
    return "" if value is None else _md_cell(value)


def markdown_table(title: str, values: Mapping[str, object]) -> str:
    """A two-column markdown table of a parameter or summary dict, for TextDocument views; a
    list of records (the run's practice steps) gets a table of its own below, one row each."""
    lines = [f"# {title}", "", "| key | value |", "| --- | --- |"]
    below: list[tuple[str, list[Mapping[str, object]]]] = []
    for key, value in values.items():
        rows = _records(value)
        if rows is not None:
            below.append((key, rows))
            lines.append(f"| {key} | {len(rows)}, in the table `{key}` below |")
        else:
            lines.append(f"| {key} | {_md_cell(value)} |")
    for key, rows in below:
        fields = _row_fields(rows)
        names = [f"{k}.{sub}" if sub is not None else k for k, sub in fields]
        lines += ["", f"## {key}", "", "| " + " | ".join(names) + " |",
                  "|" + " --- |" * len(names)]
        lines += ["| " + " | ".join(_row_value(r, k, sub) for k, sub in fields) + " |"
                  for r in rows]
    return "\n".join(lines) + "\n"


def surface_mesh(s: Surface) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid as a triangle mesh in the unit cube (inputs and output each scaled to [0, 1]),
    since inputs (N) and output (m per cycle) differ by orders of magnitude; colour = output.
    A grid of one y value (a one-input controller) has vertices but no triangles."""
    u = (s.x - s.x[0]) / (s.x[-1] - s.x[0])
    v = (s.y - s.y[0]) / (s.y[-1] - s.y[0]) if len(s.y) > 1 else np.zeros(1)
    span = float(np.ptp(s.z))
    w = (s.z - s.z.min()) / span if span > 0 else np.zeros_like(s.z)
    uu, vv = np.meshgrid(u, v)
    positions = np.stack([uu.ravel(), vv.ravel(), w.ravel()], axis=1)
    ny, nx = s.z.shape
    corner = (np.arange(ny - 1)[:, None] * nx + np.arange(nx - 1)[None, :]).ravel()
    triangles = np.concatenate(
        [
            np.stack([corner, corner + 1, corner + nx + 1], axis=1),
            np.stack([corner, corner + nx + 1, corner + nx], axis=1),
        ]
    ).astype(np.uint32)
    # Blue (low) to red (high), like Fig. 4b's shading.
    t = w.ravel()
    colors = np.stack([255 * t, 64 + 0 * t, 255 * (1 - t)], axis=1).astype(np.uint8)
    return positions, triangles, colors


def shape_archetype(shape: VisualShape) -> rr.AsComponents:
    """The static geometry of one drawn body, in the body's own frame."""
    color = [tuple(shape.color)]
    offset = np.asarray(shape.offset, dtype=np.float64).reshape(1, 3)
    if shape.kind == "box":
        return rr.Boxes3D(
            half_sizes=[shape.size[:3]], centers=offset, colors=color, fill_mode="solid"
        )
    if shape.kind == "cylinder":
        radius, length = shape.size[:2]
        return rr.Cylinders3D(
            lengths=[length], radii=[radius], centers=offset, colors=color, fill_mode="solid"
        )
    if shape.kind == "sphere":
        r = shape.size[0]
        return rr.Ellipsoids3D(
            half_sizes=[(r, r, r)], centers=offset, colors=color, fill_mode="solid"
        )
    if shape.kind == "mesh":
        if shape.vertices is None or shape.triangles is None:
            raise ValueError(f"mesh shape {shape.name!r} needs vertices and triangles")
        return rr.Mesh3D(
            vertex_positions=np.asarray(shape.vertices, dtype=np.float64) + offset,
            triangle_indices=np.asarray(shape.triangles, dtype=np.uint32),
            albedo_factor=(*shape.color, 255),
        )
    raise ValueError(
        f"shape {shape.name!r} has kind {shape.kind!r}; expected box, cylinder, sphere or mesh"
    )


class Recorder:
    """Writes one run to one `.rrd` file with a default blueprint.

    Per cycle `log_cycle` only copies numbers into a buffer; the step's columns are sent at
    `end_practice` (or when a frame of another practice step arrives) and at `close`, so a run
    that aborts and then closes still leaves a complete file. Also a context manager.
    `pose_every=N` keeps the bodies' poses every N-th cycle only (the 3D view; all the
    signals are kept every cycle); `arms` names the per-arm tabs of the default blueprint and
    `eye` (position, look target) its 3D cell view's camera; `surfaces` (how many control
    surfaces the run will log) frames the surface view on them all.
    """

    def __init__(
        self,
        path: Path | str,
        run_params: Mapping[str, object],
        application_id: str = "skilllang",
        *,
        arms: Sequence[str] = DEFAULT_ARMS,
        recording_id: str | None = None,
        pose_every: int = 1,
        eye: tuple[Point, Point] | None = None,
        surfaces: int = 0,
    ) -> None:
        if pose_every < 1:
            raise ValueError(f"pose_every must be a positive number of cycles, got {pose_every}")
        self._pose_every = pose_every
        self._arms = tuple(arms)
        self._surfaces = surfaces
        self.path = Path(path)
        if self.path.is_dir():
            raise ValueError(f"recording path {self.path} is a directory, expected a .rrd file")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.recording_id = recording_id or str(uuid.uuid4())
        # Own stream (never the global recording) so several runs in one process don't mix.
        self._stream = rr.RecordingStream(application_id, recording_id=self.recording_id)
        self._stream.set_log_tick_enabled(False)
        self._stream.set_log_time_enabled(False)
        try:
            self._stream.save(self.path, default_blueprint=default_blueprint(arms, eye, surfaces))
        except RuntimeError as exc:  # rerun reports file errors as RuntimeError
            raise OSError(f"cannot write the recording {self.path}: {exc}") from None
        self._closed = False
        self._buffer: StepBuffer | None = None
        self._offsets: dict[int, float] = {}  # practice step -> run_time of its t = 0
        # practice step -> run_time of its last row (a cycle, a phase line or an event)
        self._step_end: dict[int, float] = {}
        self._cycled: set[int] = set()  # the practice steps that logged a cycle
        self._run_end = 0.0
        # The gap between practice steps on run_time: the last measured control period.
        self._period = DEFAULT_CONTROL_PERIOD
        self._controller_arm: dict[str, str] = {}
        self._surface_slot: dict[str, int] = {}
        self._styled: set[str] = set()
        self._phases_logged: set[tuple[int, int]] = set()  # (practice, phase) from log_phase
        self._log(paths.CELL, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_document(paths.RUN_PARAMS, "Run parameters", run_params, "params_json")

    # -- public API ------------------------------------------------------------------------

    def log_scene(self, shapes: Iterable[VisualShape]) -> None:
        """Static geometry of every body, once; poses come with each cycle."""
        self._check_open()
        for shape in shapes:
            self._log(paths.body(shape.name), shape_archetype(shape), static=True)

    def log_cycle(self, frame: CycleFrame) -> None:
        """Buffer one control cycle (sent in columns at the end of its practice step)."""
        buf = self._buffer
        if buf is None or buf.practice != frame.practice:
            self._check_open()
            self._flush_step()
            self._offset(frame.practice)
            buf = self._buffer = StepBuffer(frame.practice, frame, self._pose_every)
        buf.append(frame)

    def log_event(
        self,
        time: float,
        practice: int,
        label: str,
        message: str,
        arm: str | None = None,
        level: str | None = None,
        phase_index: int | None = None,
    ) -> None:
        """A guard event (contact, hole_found, notch, regrasp, seated, abort...) at its time;
        `phase_index` is the phase it happened in (orders it among phases of no cycles)."""
        self._check_open()
        if not label:
            raise ValueError("an event needs a label (contact, hole_found, notch, ...)")
        lvl = level or ("ERROR" if label in ERROR_LABELS else "INFO")
        text = f"{label} [{arm}]: {message}" if arm else f"{label}: {message}"
        run = self._offset(practice) + time
        self._extend_step(practice, run)
        # AnyValues drops empty strings: no arm (or message) means the value is absent.
        values: dict[str, object] = {"label": label, "message": message, "arm": arm or ""}
        if phase_index is not None:
            values["phase_index"] = phase_index
        self._log_at(
            paths.EVENTS,
            [rr.TextLog(text, level=lvl), rr.AnyValues(**values)],
            sim_time=time,
            run_time=run,
            practice=practice,
        )

    def log_phase(self, time: float, practice: int, phase_index: int, phase: str) -> None:
        """A phase begins: its line in the phase log, sent now, so that a phase whose guard
        fires before its first cycle is in the log too (frames alone never show it)."""
        self._check_open()
        run = self._offset(practice) + time
        self._extend_step(practice, run)
        self._log_at(
            paths.PHASE,
            [rr.TextLog(f"phase {phase_index}: {phase}", level="INFO"),
             rr.AnyValues(phase=phase, phase_index=phase_index)],
            sim_time=time,
            run_time=run,
            practice=practice,
        )
        self._phases_logged.add((practice, phase_index))

    def end_practice(
        self,
        practice: int,
        summary: Mapping[str, object],
        mse_force: Mapping[str, float],
        surfaces: Sequence[Surface] = (),
    ) -> None:
        """Flush the step's cycles; log its learning-curve point (Fig. 4a) and surfaces (4b),
        at the step's end on run_time. A step that logged no cycle (stopped at its first) gets
        no learning-curve point: a mean over no cycles is no error of 0."""
        self._check_open()
        self._flush_step()
        end = self._step_end.get(practice, self._offset(practice))
        at = {"run_time": end, "practice": practice}
        curve = dict(mse_force) if practice in self._cycled else {}
        for key, value in curve.items():
            entity = paths.mse_force(key)
            self._style_once(entity, learning_style, key, curve_color(key, self._arms))
            self._log_at(entity, [rr.Scalars(float(value))], **at)
        for key, value in summary.items():
            if isinstance(value, bool | int | float | np.number):
                entity = paths.practice_value(key)
                self._style_once(entity, learning_style, key, PALETTE[0])
                self._log_at(entity, [rr.Scalars(float(value))], **at)
        doc = {"practice": practice, **summary, "mse_force": curve}
        self._log_at(
            paths.PRACTICE_SUMMARY,
            [
                rr.TextDocument(
                    markdown_table(f"Practice step {practice}", doc), media_type="text/markdown"
                ),
                rr.AnyValues(summary_json=json.dumps(to_jsonable(doc))),
            ],
            **at,
        )
        for s in surfaces:
            self._log_surface(s, **at)

    def log_summary(self, summary: Mapping[str, object]) -> None:
        """The run's final summary, as a markdown document (static: the last call wins)."""
        self._check_open()
        self._log_document(paths.RUN_SUMMARY, "Run summary", summary, "summary_json")

    def close(self) -> None:
        """Flush whatever is buffered and finish the file. Safe to call twice."""
        if self._closed:
            return
        try:
            self._flush_step()
        finally:
            self._closed = True
            self._stream.flush()
            self._stream.disconnect()  # finalises the file sink: footer and manifest

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    # -- internals -------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"the recording {self.path} is closed")

    def _style_once(
        self,
        entity: str,
        style: Callable[..., rr.AsComponents | list[rr.AsComponents]],
        *args: object,
    ) -> None:
        """Static series styling (legend name, colour), logged the first time an entity is."""
        if entity in self._styled:
            return
        self._styled.add(entity)
        made = style(*args)
        self._log(entity, *(made if isinstance(made, list) else [made]), static=True)

    def _log(self, entity: str, *archetypes: rr.AsComponents, static: bool = False) -> None:
        self._stream.log(entity, *archetypes, static=static, strict=True)

    def _log_at(
        self,
        entity: str,
        archetypes: Sequence[rr.AsComponents],
        *,
        run_time: float,
        practice: int,
        sim_time: float | None = None,
    ) -> None:
        """Log one row at explicit times (the stream's time state is only used inside here)."""
        stream = self._stream
        stream.reset_time()
        if sim_time is not None:
            stream.set_time(paths.SIM_TIME, duration=sim_time)
        stream.set_time(paths.RUN_TIME, duration=run_time)
        stream.set_time(paths.PRACTICE, sequence=practice)
        stream.log(entity, *archetypes, strict=True)
        stream.reset_time()

    def _log_document(
        self, entity: str, title: str, values: Mapping[str, object], json_name: str
    ) -> None:
        self._log(
            entity,
            rr.TextDocument(markdown_table(title, values), media_type="text/markdown"),
            rr.AnyValues(**{json_name: json.dumps(to_jsonable(dict(values)))}),
            static=True,
        )

    def _offset(self, practice: int) -> float:
        """run_time of the step's t = 0: steps follow each other one control period apart."""
        if practice not in self._offsets:
            start = self._run_end + self._period if self._offsets else 0.0
            self._offsets[practice] = start
            self._run_end = max(self._run_end, start)
        return self._offsets[practice]

    def _extend_step(self, practice: int, run_time: float) -> None:
        """The step lasts at least until `run_time` (a cycle, a phase line or an event: the
        guard that ends a step fires after its last cycle), and the next starts after it."""
        self._step_end[practice] = max(self._step_end.get(practice, run_time), run_time)
        self._run_end = max(self._run_end, run_time)

    def _flush_step(self) -> None:
        buf, self._buffer = self._buffer, None
        if buf is None or len(buf) == 0:
            return
        cols = buf.columns()
        offset = self._offsets[cols.practice]
        run = offset + cols.time
        self._send_step(cols, run)
        self._cycled.add(cols.practice)
        self._extend_step(cols.practice, float(run[-1]))
        if len(cols.time) > 1:
            period = float(np.median(np.diff(cols.time)))
            if period > 0:
                self._period = period

    def _send_step(self, cols: StepColumns, run: np.ndarray) -> None:
        """The whole practice step: one record batch for every entity with a row per cycle,
        one small batch per controller that was active in only some cycles, the phase log."""
        n = len(cols.time)
        practice = np.full(n, cols.practice, dtype=np.int64)
        batch = columns.index_columns(cols.time, run, practice)
        for k, arm in enumerate(cols.layout.arms):
            block = cols.arm_block(k)
            for j, (quantity, axis) in enumerate(paths.WRENCH_PARTS):
                for m, kind in enumerate(paths.signal_kinds(quantity)):
                    entity = paths.arm_signal(arm, kind, axis)
                    self._style_once(entity, series_style, kind, axis)
                    batch.append(columns.scalar_column(entity, block[:, 6 * m + j]))
            self._style_once(paths.arm_tool_position(arm), series_named, *paths.AXES)
            batch.append(columns.scalar_column(paths.arm_tool_position(arm), block[:, 18:21]))
            self._style_once(paths.arm_wrist_angle(arm), series_named, "wrist angle")
            batch.append(columns.scalar_column(paths.arm_wrist_angle(arm), cols.wrist_angle[:, k]))
        poses: list[columns.Column] = []
        for b, name in enumerate(cols.layout.bodies):
            pose = cols.body_block(b)
            poses += columns.transform_columns(paths.body(name), pose[:, :3], pose[:, 3:7])
        if len(cols.pose_rows) == n:
            batch += poses
        elif poses:  # decimated poses (pose_every > 1): their own rows
            r = cols.pose_rows
            index = columns.index_columns(cols.time[r], run[r], practice[r])
            self._stream.send_record_batch(columns.record_batch(index + poses))
        self._style_once(paths.PHASE_INDEX, phase_style)
        batch.append(columns.scalar_column(paths.PHASE_INDEX, cols.phase_index))
        clashes: list[str] = []
        for (arm, name), (rows, values) in cols.outputs.items():
            owner = self._controller_arm.setdefault(name, arm)
            if owner != arm:  # left out, reported once the rest of the step is sent
                clashes.append(f"controller {name!r} reported by both {owner!r} and {arm!r}")
                continue
            entity = paths.controller_output(name)
            self._style_once(entity, controller_style, name, len(self._controller_arm) - 1)
            if len(rows) == n:
                batch.append(columns.scalar_column(entity, values))
            else:  # active in some phases only: its own rows
                sparse = columns.index_columns(cols.time[rows], run[rows], practice[rows])
                sparse.append(columns.scalar_column(entity, values))
                self._stream.send_record_batch(columns.record_batch(sparse))
        self._stream.send_record_batch(columns.record_batch(batch))
        # the phase log from the frames, for the phases log_phase did not announce
        logged = self._phases_logged
        changes = [c for c in cols.phase_changes if (cols.practice, c[1]) not in logged]
        if changes:
            self._send_phase_changes(cols, run, practice, changes)
        if clashes:
            raise ValueError("; ".join(clashes) + "; controller names must be unique in a run")

    def _send_phase_changes(self, cols: StepColumns, run: np.ndarray, practice: np.ndarray,
                            changes: list[tuple[int, int, str]]) -> None:
        rows = np.asarray([r for r, _, _ in changes], dtype=np.int64)
        self._stream.send_columns(
            paths.PHASE,
            [
                rr.TimeColumn(paths.SIM_TIME, duration=cols.time[rows]),
                rr.TimeColumn(paths.RUN_TIME, duration=run[rows]),
                rr.TimeColumn(paths.PRACTICE, sequence=practice[rows]),
            ],
            [
                *rr.TextLog.columns(
                    text=[f"phase {i}: {name}" for _, i, name in changes],
                    level=["INFO"] * len(rows),
                ),
                *rr.AnyValues.columns(
                    phase=[name for _, _, name in changes],
                    phase_index=np.asarray([i for _, i, _ in changes]),
                ),
            ],
            strict=True,
        )

    def _log_surface(self, s: Surface, *, run_time: float, practice: int) -> None:
        """Mesh for the eye (one unit cube per controller, in a grid) + exact grid values."""
        slot = self._surface_slot.setdefault(s.controller, len(self._surface_slot))
        positions, triangles, colors = surface_mesh(s)
        corner = np.array(surface_origin(slot, self._surfaces))
        positions = positions + corner
        entity = paths.surface(s.controller)
        at = {"run_time": run_time, "practice": practice}
        if len(s.y) > 1:
            drawn: rr.AsComponents = rr.Mesh3D(
                vertex_positions=positions, triangle_indices=triangles, vertex_colors=colors
            )
        else:  # a one-input controller: its output curve in the cube's x-z plane
            drawn = rr.LineStrips3D([positions], colors=[(230, 120, 40)], radii=[0.01])
        self._log_at(
            entity,
            [
                drawn,
                rr.AnyValues(
                    x=s.x,
                    y=s.y,
                    x_name=s.x_name,
                    y_name=s.y_name,
                    unit=s.unit,
                    z_min=float(s.z.min()),
                    z_max=float(s.z.max()),
                ),
            ],
            **at,
        )
        self._log_at(f"{entity}/values", [rr.Tensor(s.z, dim_names=[s.y_name, s.x_name])], **at)
        origin = np.tile(corner, (3, 1))
        self._log_at(
            f"{entity}/axes",
            [
                rr.Arrows3D(
                    origins=origin,
                    vectors=np.eye(3) * 1.1,
                    labels=[s.x_name, s.y_name, f"{s.controller} [{s.unit}]"],
                    colors=[(200, 80, 80), (80, 200, 80), (80, 80, 200)],
                )
            ],
            **at,
        )
