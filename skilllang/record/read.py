"""Reading a recording back (tests, checks): entities, scalar series, events, surfaces, docs."""

# Uses `rerun.chunk.RrdReader` and pyarrow only; `Recording.dataframe` adds the DataFusion view
# (rerun-sdk's `catalog` extra) for ad-hoc queries.

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from rerun.chunk import LazyChunkStream, RrdReader

from skilllang.record import paths
from skilllang.record.frames import Surface

_ROW_ID = "rerun.controls.RowId"
_TIMELINES = (paths.SIM_TIME, paths.RUN_TIME, paths.PRACTICE)


@dataclass(frozen=True)
class ScalarSeries:
    """One scalar entity over time; a timeline array is None where the entity lacks it."""

    entity: str
    values: np.ndarray  # (n,) one scalar per row, or (n, k) for k scalars per row
    sim_time: np.ndarray | None  # (n,) s within the practice step
    run_time: np.ndarray | None  # (n,) s since the run's start
    practice: np.ndarray | None  # (n,) practice-step index

    def __len__(self) -> int:
        return len(self.values)

    def in_practice(self, step: int) -> ScalarSeries:
        """Only the rows of one practice step."""
        if self.practice is None:
            raise ValueError(f"{self.entity} is not on the practice timeline")
        keep = self.practice == step
        return ScalarSeries(
            entity=self.entity,
            values=self.values[keep],
            sim_time=None if self.sim_time is None else self.sim_time[keep],
            run_time=None if self.run_time is None else self.run_time[keep],
            practice=self.practice[keep],
        )


@dataclass(frozen=True)
class Event:
    time: float  # s within the practice step (sim_time)
    run_time: float
    practice: int
    label: str
    message: str
    arm: str | None
    level: str


@dataclass(frozen=True)
class PhaseChange:
    time: float  # sim_time of the first cycle in the phase
    practice: int
    phase_index: int
    phase: str


@dataclass(frozen=True)
class BlueprintView:
    kind: str  # e.g. "3D", "TimeSeries", "TextLog", "TextDocument"
    origin: str
    name: str | None


class _Table:
    """All rows of one entity (static or temporal), columns merged across chunks."""

    def __init__(self, batches: list[pa.RecordBatch]) -> None:
        names: list[str] = []
        for b in batches:
            names += [n for n in b.schema.names if n not in names]
        self.columns: dict[str, list[Any]] = {n: [] for n in names}
        for b in batches:
            d = b.to_pydict()
            for n in names:
                self.columns[n] += d[n] if n in d else [None] * b.num_rows
        self.n = sum(b.num_rows for b in batches)
        self.durations = {f.name for b in batches for f in b.schema if pa.types.is_duration(f.type)}
        order = self._order()
        self.columns = {n: [col[i] for i in order] for n, col in self.columns.items()}

    def _order(self) -> list[int]:
        # Chronological on run_time, ties in logging order (row ids are time-ordered TUIDs).
        run = self.columns.get(paths.RUN_TIME)
        rid = self.columns.get(_ROW_ID, [b""] * self.n)
        key = [
            (_seconds(run[i]) if run and run[i] is not None else 0.0, rid[i]) for i in range(self.n)
        ]
        return sorted(range(self.n), key=key.__getitem__)

    def timeline(self, name: str) -> np.ndarray | None:
        col = self.columns.get(name)
        if col is None or any(v is None for v in col):
            return None
        if name in self.durations:
            return np.array([_seconds(v) for v in col], dtype=np.float64)
        return np.array(col, dtype=np.int64)

    def component(self, name: str) -> list[Any]:
        if name not in self.columns:
            raise KeyError(name)
        return self.columns[name]

    def first(self, name: str) -> list[Any]:
        """The single value of a one-element component in each row (None where absent)."""
        col = self.columns.get(name, [None] * self.n)
        return [v[0] if v else None for v in col]


def _seconds(value: Any) -> float:
    """pyarrow hands durations to Python as datetime.timedelta (or pandas Timedelta)."""
    if hasattr(value, "value"):  # pandas Timedelta: exact integer nanoseconds
        return int(value.value) / 1e9
    return value.total_seconds()


class Recording:
    """A `.rrd` file loaded for queries. Entity paths are written without the leading slash."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"no recording at {self.path}")
        reader = RrdReader(self.path)
        recordings = reader.recordings()
        if not recordings:
            raise ValueError(f"{self.path} holds no recording")
        self.application_id = recordings[0].application_id
        self.recording_id = recordings[0].recording_id
        self._reader = reader
        temporal: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        static: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        self.timelines: set[str] = set()
        for chunk in _chunks(reader):
            entity = chunk.entity_path.lstrip("/")
            (static if chunk.is_static else temporal)[entity].append(chunk.to_record_batch())
            self.timelines.update(chunk.timeline_names)
        self._temporal = {e: _Table(b) for e, b in temporal.items()}
        self._static = {e: _Table(b) for e, b in static.items()}
        self.blueprint_views = self._read_blueprint()

    # -- what is there ---------------------------------------------------------------------

    def entity_paths(self) -> set[str]:
        """Every entity with data (written without the leading slash)."""
        return {e for e in (*self._temporal, *self._static) if not e.startswith("__")}

    def entities_under(self, prefix: str) -> set[str]:
        p = paths.normalize(prefix).lstrip("/").rstrip("/")
        return {e for e in self.entity_paths() if e == p or e.startswith(p + "/")}

    def components(self, entity: str) -> set[str]:
        e = _key(entity)
        names = set()
        for table in (self._temporal.get(e), self._static.get(e)):
            if table is not None:
                names |= {n for n in table.columns if n != _ROW_ID and n not in _TIMELINES}
        return names

    @property
    def has_blueprint(self) -> bool:
        return bool(self._reader.blueprints())

    # -- values ----------------------------------------------------------------------------

    def scalars(self, entity: str) -> ScalarSeries:
        """The values of a Scalars entity over time, with its timelines."""
        table = self._table(entity)
        rows = table.component("Scalars:scalars")
        widths = {len(r) for r in rows}
        values = np.array(rows, dtype=np.float64)
        if widths == {1}:
            values = values[:, 0]
        return ScalarSeries(
            entity=_key(entity),
            values=values,
            sim_time=table.timeline(paths.SIM_TIME),
            run_time=table.timeline(paths.RUN_TIME),
            practice=table.timeline(paths.PRACTICE),
        )

    def signal(self, label: str) -> ScalarSeries:
        """A recorded signal by the language's label, e.g. `force_error.bolt_hand.z`."""
        return self.scalars(paths.signal_entity(label))

    def transforms(self, body_name: str) -> tuple[ScalarSeries, np.ndarray]:
        """(translations as a series of (n, 3), quaternions x y z w (n, 4)) of a drawn body."""
        entity = paths.body(body_name)
        table = self._table(entity)
        translation = np.array(table.first("Transform3D:translation"), dtype=np.float64)
        quaternion = np.array(table.first("Transform3D:quaternion"), dtype=np.float64)
        series = ScalarSeries(
            entity=_key(entity),
            values=translation,
            sim_time=table.timeline(paths.SIM_TIME),
            run_time=table.timeline(paths.RUN_TIME),
            practice=table.timeline(paths.PRACTICE),
        )
        return series, quaternion

    def static_components(self, entity: str) -> dict[str, Any]:
        """The latest static value of each component of an entity (e.g. a body's geometry)."""
        table = self._static.get(_key(entity))
        if table is None:
            raise KeyError(f"no static data at {entity!r}; static entities: {sorted(self._static)}")
        return {n: col[-1] for n, col in table.columns.items() if n != _ROW_ID}

    def body_geometry(self, body_name: str) -> dict[str, Any]:
        """The static geometry logged by `log_scene` for one body (by its VisualShape name)."""
        return self.static_components(paths.body(body_name))

    def events(self) -> list[Event]:
        if paths.EVENTS not in self._temporal:
            return []
        t = self._temporal[paths.EVENTS]
        sim, run, practice = (t.timeline(n) for n in _TIMELINES)
        return [
            Event(
                time=float(sim[i]),
                run_time=float(run[i]),
                practice=int(practice[i]),
                label=label,
                message=message or "",
                arm=arm or None,
                level=level,
            )
            for i, (label, message, arm, level) in enumerate(
                zip(
                    t.first("label"),
                    t.first("message"),
                    t.first("arm"),
                    t.first("TextLog:level"),
                    strict=True,
                )
            )
        ]

    def phases(self) -> list[PhaseChange]:
        if paths.PHASE not in self._temporal:
            return []
        t = self._temporal[paths.PHASE]
        sim, practice = t.timeline(paths.SIM_TIME), t.timeline(paths.PRACTICE)
        return [
            PhaseChange(time=float(sim[i]), practice=int(practice[i]), phase_index=int(k), phase=n)
            for i, (k, n) in enumerate(zip(t.first("phase_index"), t.first("phase"), strict=True))
        ]

    def mse_force(self) -> dict[str, dict[int, float]]:
        """Learning curve: key (e.g. "bolt_hand.z") -> practice step -> mean-squared error."""
        out: dict[str, dict[int, float]] = {}
        for entity in sorted(self.entities_under("learning/mse_force")):
            s = self.scalars(entity)
            key = _unescape(entity.split("/", 2)[2])
            out[key] = {int(p): float(v) for p, v in zip(s.practice, s.values, strict=True)}
        return out

    def practice_summaries(self) -> dict[int, dict[str, Any]]:
        if paths.PRACTICE_SUMMARY not in self._temporal:
            return {}
        t = self._temporal[paths.PRACTICE_SUMMARY]
        practice = t.timeline(paths.PRACTICE)
        return {
            int(p): json.loads(doc)
            for p, doc in zip(practice, t.first("summary_json"), strict=True)
        }

    def surfaces(self, controller: str) -> dict[int, Surface]:
        """The control surface of a controller after each practice step (exact grid values)."""
        entity = paths.surface(controller)
        meta = self._table(entity)
        values = self._table(f"{entity}/values")
        out: dict[int, Surface] = {}
        practice = meta.timeline(paths.PRACTICE)
        tensors = dict(
            zip(values.timeline(paths.PRACTICE), values.first("Tensor:data"), strict=True)
        )
        for i, p in enumerate(practice):
            tensor = tensors[p]
            z = np.array(tensor["buffer"], dtype=np.float64).reshape(tensor["shape"])
            out[int(p)] = Surface(
                controller=controller,
                x_name=meta.component("x_name")[i][0],
                y_name=meta.component("y_name")[i][0],
                x=np.array(meta.component("x")[i], dtype=np.float64),
                y=np.array(meta.component("y")[i], dtype=np.float64),
                z=z,
                unit=meta.component("unit")[i][0],
            )
        return out

    @property
    def params(self) -> dict[str, Any]:
        return self._json_doc(paths.RUN_PARAMS, "params_json") or {}

    @property
    def summary(self) -> dict[str, Any] | None:
        """The run's final summary, or None if `log_summary` was never called (e.g. abort)."""
        return self._json_doc(paths.RUN_SUMMARY, "summary_json")

    def document(self, entity: str) -> str:
        """The markdown text of a static TextDocument (run/params, run/summary)."""
        return self.static_components(entity)["TextDocument:text"][0]

    def dataframe(self, index: str | None, contents: str | list[str] | None = None) -> Any:
        """A DataFusion DataFrame over the recording (needs rerun-sdk's `catalog` extra)."""
        store = self._reader.stream().collect()
        return store.reader(index=index, contents=contents)

    # -- internals -------------------------------------------------------------------------

    def _table(self, entity: str) -> _Table:
        e = _key(entity)
        if e not in self._temporal:
            raise KeyError(f"no time-varying data at {e!r}; entities: {sorted(self._temporal)}")
        return self._temporal[e]

    def _json_doc(self, entity: str, name: str) -> dict[str, Any] | None:
        table = self._static.get(entity)
        if table is None or name not in table.columns:
            return None
        return json.loads(table.columns[name][-1][0])

    def _read_blueprint(self) -> list[BlueprintView]:
        views: list[BlueprintView] = []
        for store in self._reader.blueprints():
            for chunk in self._reader.stream(store=store):
                if not chunk.entity_path.startswith("/view/") or chunk.entity_path.count("/") != 2:
                    continue
                d = chunk.to_record_batch().to_pydict()
                for i in range(chunk.num_rows):
                    kind = d.get("ViewBlueprint:class_identifier", [None] * chunk.num_rows)[i]
                    origin = d.get("ViewBlueprint:space_origin", [None] * chunk.num_rows)[i]
                    name = d.get("ViewBlueprint:display_name", [None] * chunk.num_rows)[i]
                    if kind:
                        views.append(
                            BlueprintView(
                                kind=kind[0],
                                origin=origin[0] if origin else "/",
                                name=name[0] if name else None,
                            )
                        )
        return views


def _chunks(reader: RrdReader) -> LazyChunkStream:
    """The recording's chunks: via the footer's manifest, or by a plain scan of a file that
    lacks one (a writer that was killed before `Recorder.close`)."""
    try:
        return reader.store().stream()
    except (ValueError, RuntimeError, OSError):
        return reader.stream()


def _key(entity: str) -> str:
    return paths.normalize(entity).lstrip("/")


def _unescape(part: str) -> str:
    """Undo rr.escape_entity_path_part for names made of ordinary characters."""
    out, i = [], 0
    while i < len(part):
        if part[i] == "\\" and i + 1 < len(part):
            i += 1
        out.append(part[i])
        i += 1
    return "".join(out)


def load_recording(path: Path | str) -> Recording:
    """Open a `.rrd` written by `Recorder` for queries (see docs/recording.md)."""
    return Recording(path)
