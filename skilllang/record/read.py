"""Reading a recording back (tests, checks): entities, scalar series, events, surfaces, docs."""

# Uses `rerun.chunk.RrdReader` and pyarrow only; `Recording.dataframe` adds the DataFusion view
# (rerun-sdk's `catalog` extra) for ad-hoc queries.

from __future__ import annotations

import difflib
import json
import struct
import tempfile
import warnings
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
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
    phase_index: int | None = None  # the phase it happened in (None: outside one, or unknown)


@dataclass(frozen=True)
class PhaseChange:
    time: float  # sim_time at the phase's start (its first cycle's, if it had one)
    practice: int
    phase_index: int
    phase: str


@dataclass(frozen=True)
class BlueprintView:
    kind: str  # e.g. "3D", "TimeSeries", "TextLog", "TextDocument"
    origin: str
    name: str | None
    # a 3D view's camera, if the blueprint sets one: (position, look target)
    eye: tuple[tuple[float, ...], tuple[float, ...]] | None = None


class _Table:
    """All rows of one entity (static or temporal) as one Arrow table, sorted by run_time."""

    def __init__(self, batches: list[pa.RecordBatch]) -> None:
        tables = [pa.Table.from_batches([b]) for b in batches]
        table = (
            tables[0]
            if len(tables) == 1
            else pa.concat_tables(tables, promote_options="permissive")
        )
        # Chronological on run_time, ties in logging order (row ids are time-ordered TUIDs).
        keys = [(c, "ascending") for c in (paths.RUN_TIME, _ROW_ID) if c in table.column_names]
        self.table = table.sort_by(keys) if keys else table
        self.n = self.table.num_rows
        self.columns = set(self.table.column_names)

    def timeline(self, name: str) -> np.ndarray | None:
        """Seconds for a duration timeline, integers for a sequence; None if absent anywhere."""
        if name not in self.columns:
            return None
        col = self.table.column(name)
        if col.null_count:
            return None
        ints = col.cast(pa.int64()).to_numpy()
        return ints / 1e9 if pa.types.is_duration(col.type) else ints

    def component(self, name: str) -> pa.ChunkedArray:
        if name not in self.columns:
            raise KeyError(name)
        return self.table.column(name)

    def first(self, name: str) -> list[Any]:
        """The single value of a one-element component in each row (None where absent)."""
        if name not in self.columns:
            return [None] * self.n
        return [v[0] if v else None for v in self.table.column(name).to_pylist()]

    def numbers(self, name: str, width: int | None = None) -> np.ndarray:
        """A numeric component as float64: (n,) if one value per row, else (n, k)."""
        col = self.component(name).combine_chunks()
        if col.null_count:
            raise ValueError(f"component {name} has rows without a value")
        lengths = pc.list_value_length(col).to_numpy()
        flat = col.flatten()
        if pa.types.is_fixed_size_list(flat.type):  # e.g. Translation3D: list of [f32; 3]
            flat = flat.flatten()
        values = flat.to_numpy(zero_copy_only=False).astype(np.float64)
        if width is None and np.all(lengths == 1):
            return values
        return values.reshape(self.n, -1)

    def last(self, name: str) -> Any:
        return self.table.column(name)[-1].as_py()


class _LazyTables:
    """entity -> _Table, each merged and sorted the first time it is asked for."""

    def __init__(self, batches: dict[str, list[pa.RecordBatch]]) -> None:
        self._batches = dict(batches)
        self._tables: dict[str, _Table] = {}

    def __contains__(self, entity: object) -> bool:
        return entity in self._batches

    def __iter__(self) -> Iterator[str]:
        return iter(self._batches)

    def __getitem__(self, entity: str) -> _Table:
        table = self._tables.get(entity)
        if table is None:
            table = self._tables[entity] = _Table(self._batches[entity])
        return table

    def get(self, entity: str) -> _Table | None:
        return self[entity] if entity in self._batches else None


class Recording:
    """A `.rrd` file loaded for queries. Entity paths are written without the leading slash."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"no recording at {self.path}")
        # A writer killed mid-message (kill -9, out of memory) leaves a cut-off last frame,
        # which the reader refuses: then the whole frames before it are read.
        self.salvaged: tuple[int, int] | None = None  # (bytes read, file size) if cut off
        try:
            with warnings.catch_warnings():  # a file with no footer is read by a plain scan
                warnings.filterwarnings("ignore", message=".*no footer")
                reader = RrdReader(self.path)
            recordings = reader.recordings()
        except RuntimeError as exc:
            reader = self._salvage(exc)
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
        # Tables are built on first use: a query touches a few of the many entities.
        self._temporal = _LazyTables(temporal)
        self._static = _LazyTables(static)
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
        values = table.numbers("Scalars:scalars")
        return ScalarSeries(
            entity=_key(entity),
            values=values,
            sim_time=table.timeline(paths.SIM_TIME),
            run_time=table.timeline(paths.RUN_TIME),
            practice=table.timeline(paths.PRACTICE),
        )

    def signal_names(self) -> dict[str, str]:
        """Every recorded signal by name -> its entity: the language's labels
        (`force_error.bolt_hand.z`, `wrist_angle.nut_hand`), `desired_force.<arm>.<axis>`,
        `tool_position.<arm>`, `phase` (the phase index) and each controller's name (its
        output)."""
        out: dict[str, str] = {}
        for entity in sorted(self.entity_paths()):
            name = paths.signal_label([_unescape(p) for p in _split_path(entity)])
            if name is not None:
                out[name] = entity
        return out

    def signal(self, name: str) -> ScalarSeries:
        """A recorded signal by name (any of `signal_names`), e.g. `force_error.bolt_hand.z`,
        `tool_position.bolt_hand`, `phase`, `ZCtl`; a ValueError names what the file has."""
        known = self.signal_names()
        if name not in known:
            guess = difflib.get_close_matches(name, list(known), n=1)
            hint = f" (did you mean {guess[0]}?)" if guess else ""
            raise ValueError(f"signal {name!r} is not recorded in {self.path}{hint}; it has "
                             f"{', '.join(known) or 'no signals'}")
        return self.scalars(known[name])

    def transforms(self, body_name: str) -> tuple[ScalarSeries, np.ndarray]:
        """(translations as a series of (n, 3), quaternions x y z w (n, 4)) of a drawn body."""
        entity = paths.body(body_name)
        table = self._table(entity)
        translation = table.numbers("Transform3D:translation", width=3)
        quaternion = table.numbers("Transform3D:quaternion", width=4)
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
        return {n: table.last(n) for n in sorted(table.columns) if n != _ROW_ID}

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
                phase_index=None if k is None else int(k),
            )
            for i, (label, message, arm, level, k) in enumerate(
                zip(
                    t.first("label"),
                    t.first("message"),
                    t.first("arm"),
                    t.first("TextLog:level"),
                    t.first("phase_index"),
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
        x_name, y_name, unit = meta.first("x_name"), meta.first("y_name"), meta.first("unit")
        xs, ys = meta.component("x").to_pylist(), meta.component("y").to_pylist()
        for i, p in enumerate(practice):
            tensor = tensors[p]
            z = np.array(tensor["buffer"], dtype=np.float64).reshape(tensor["shape"])
            out[int(p)] = Surface(
                controller=controller,
                x_name=x_name[i],
                y_name=y_name[i] or "",  # a curve's y has no name, and Rerun drops ""
                x=np.array(xs[i], dtype=np.float64),
                y=np.array(ys[i], dtype=np.float64),
                z=z,
                unit=unit[i],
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

    def _salvage(self, error: RuntimeError) -> RrdReader:
        """A reader of the file's whole frames if only its end is cut off; else a ValueError
        naming the file and `error`, rerun's own."""
        data = self.path.read_bytes()
        end = complete_frames(data)
        if end is None or end == len(data):  # rerun's own error: not an .rrd at all
            raise ValueError(f"{self.path}: not a readable recording ({error})") from None
        self._salvage_dir = tempfile.TemporaryDirectory(prefix="skilllang-rrd-")
        cut = Path(self._salvage_dir.name) / self.path.name
        cut.write_bytes(data[:end])
        self.salvaged = (end, len(data))
        with warnings.catch_warnings():  # it has no footer: it was cut off
            warnings.filterwarnings("ignore", message=".*no footer")
            return RrdReader(cut)

    def _table(self, entity: str) -> _Table:
        e = _key(entity)
        if e not in self._temporal:
            raise KeyError(f"no time-varying data at {e!r}; entities: {sorted(self._temporal)}")
        return self._temporal[e]

    def _json_doc(self, entity: str, name: str) -> dict[str, Any] | None:
        table = self._static.get(entity)
        if table is None or name not in table.columns:
            return None
        return json.loads(table.last(name)[0])

    def _read_blueprint(self) -> list[BlueprintView]:
        views: dict[str, BlueprintView] = {}
        eyes: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {}
        for store in self._reader.blueprints():
            for chunk in self._reader.stream(store=store):
                parts = chunk.entity_path.split("/")  # "", "view", id[, archetype]
                if len(parts) < 3 or parts[1] != "view":
                    continue
                d = chunk.to_record_batch().to_pydict()
                if parts[3:] == ["EyeControls3D"]:
                    position = d.get("EyeControls3D:position", [None])[-1]
                    target = d.get("EyeControls3D:look_target", [None])[-1]
                    if position and target:
                        eyes[parts[2]] = (tuple(position[0]), tuple(target[0]))
                    continue
                if len(parts) != 3:
                    continue
                for i in range(chunk.num_rows):
                    kind = d.get("ViewBlueprint:class_identifier", [None] * chunk.num_rows)[i]
                    origin = d.get("ViewBlueprint:space_origin", [None] * chunk.num_rows)[i]
                    name = d.get("ViewBlueprint:display_name", [None] * chunk.num_rows)[i]
                    if kind:
                        views[parts[2]] = BlueprintView(
                            kind=kind[0],
                            origin=origin[0] if origin else "/",
                            name=name[0] if name else None,
                        )
        return [replace(v, eye=eyes.get(key)) for key, v in views.items()]


# The .rrd framing (rerun-sdk 0.41): a 12-byte file header (b"RRF2", version, options), then
# frames of a 16-byte header (kind, payload length: little-endian u64) and the payload.
_FILE_HEADER = 12
_FRAME_HEADER = struct.Struct("<QQ")


def frame_ends(data: bytes) -> list[int] | None:
    """The offsets at which `data`'s whole frames end, in order; None if it is no .rrd."""
    if len(data) < _FILE_HEADER or data[:4] != b"RRF2":
        return None
    ends, offset = [], _FILE_HEADER
    while offset + _FRAME_HEADER.size <= len(data):
        _, length = _FRAME_HEADER.unpack_from(data, offset)
        if offset + _FRAME_HEADER.size + length > len(data):
            break
        offset += _FRAME_HEADER.size + length
        ends.append(offset)
    return ends


def complete_frames(data: bytes) -> int | None:
    """The length of `data`'s leading whole frames; None if it is no .rrd at all."""
    ends = frame_ends(data)
    if ends is None:
        return None
    return ends[-1] if ends else _FILE_HEADER


def _chunks(reader: RrdReader) -> LazyChunkStream:
    """The recording's chunks: via the footer's manifest, or by a plain scan of a file that
    lacks one (a writer that was killed before `Recorder.close`)."""
    try:
        return reader.store().stream()
    except (ValueError, RuntimeError, OSError):
        return reader.stream()


def _key(entity: str) -> str:
    return paths.normalize(entity).lstrip("/")


def _split_path(entity: str) -> list[str]:
    """Entity-path parts, an escaped slash (`bolt_hand\\/link3`) kept inside its part."""
    parts, cur, i = [], [], 0
    while i < len(entity):
        if entity[i] == "\\" and i + 1 < len(entity):
            cur.append(entity[i:i + 2])
            i += 2
            continue
        if entity[i] == "/":
            parts.append("".join(cur))
            cur = []
        else:
            cur.append(entity[i])
        i += 1
    parts.append("".join(cur))
    return parts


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
