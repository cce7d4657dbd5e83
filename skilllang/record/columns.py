"""Arrow columns for `RecordingStream.send_record_batch`: a whole practice step in one batch."""

# One batch holds every entity that has a row in every cycle; Rerun splits it into one chunk
# per entity in native code, several times cheaper than one `send_columns` per entity. Each
# column carries the `rerun:*` field metadata that `rerun.chunk.Chunk.from_record_batch` reads
# (entity path, archetype, component, component type).

from __future__ import annotations

import numpy as np
import pyarrow as pa

from skilllang.record import paths

Column = tuple[pa.Field, pa.Array]


def _ns(seconds: np.ndarray) -> pa.Array:
    """Duration timelines are integer nanoseconds."""
    return pa.array(np.round(np.asarray(seconds) * 1e9).astype(np.int64), pa.duration("ns"))


def index_columns(
    sim_time: np.ndarray | None, run_time: np.ndarray, practice: np.ndarray
) -> list[Column]:
    """The timelines of a batch (sim_time is left out for per-step data such as the MSE)."""
    cols: list[Column] = []
    named = [(paths.SIM_TIME, sim_time), (paths.RUN_TIME, run_time)]
    for name, seconds in named:
        if seconds is not None:
            field = pa.field(name, pa.duration("ns"), metadata=_index_meta(name))
            cols.append((field, _ns(seconds)))
    field = pa.field(paths.PRACTICE, pa.int64(), metadata=_index_meta(paths.PRACTICE))
    cols.append((field, pa.array(np.asarray(practice, dtype=np.int64))))
    return cols


def _index_meta(name: str) -> dict[str, str]:
    return {"rerun:kind": "index", "rerun:index_name": name}


def _component_field(
    entity: str, archetype: str, component: str, component_type: str, arrow_type: pa.DataType
) -> pa.Field:
    entity = paths.normalize(entity)
    return pa.field(
        f"{entity}:{component}",
        arrow_type,
        metadata={
            "rerun:kind": "data",
            "rerun:entity_path": entity,
            "rerun:archetype": f"rerun.archetypes.{archetype}",
            "rerun:component": component,
            "rerun:component_type": f"rerun.components.{component_type}",
        },
    )


def scalar_column(entity: str, values: np.ndarray) -> Column:
    """Scalars: (n,) gives one series; (n, k) gives k series (one scalar batch of k per row)."""
    v = np.ascontiguousarray(values, dtype=np.float64)
    if v.ndim == 1:
        array: pa.Array = pa.array(v)
    else:
        n, k = v.shape
        offsets = pa.array(np.arange(0, n * k + 1, k, dtype=np.int32))
        array = pa.ListArray.from_arrays(offsets, pa.array(v.ravel()))
    return _component_field(entity, "Scalars", "Scalars:scalars", "Scalar", array.type), array


def _fixed_f32(values: np.ndarray, width: int) -> pa.Array:
    flat = np.ascontiguousarray(values, dtype=np.float32).ravel()
    return pa.FixedSizeListArray.from_arrays(pa.array(flat), width)


def transform_columns(entity: str, translation: np.ndarray, quaternion: np.ndarray) -> list[Column]:
    """Transform3D translation and quaternion (x, y, z, w), as Rerun stores them (float32)."""
    t = _fixed_f32(translation, 3)
    q = _fixed_f32(quaternion, 4)
    return [
        (
            _component_field(
                entity, "Transform3D", "Transform3D:translation", "Translation3D", t.type
            ),
            t,
        ),
        (
            _component_field(
                entity, "Transform3D", "Transform3D:quaternion", "RotationQuat", q.type
            ),
            q,
        ),
    ]


def record_batch(columns: list[Column]) -> pa.RecordBatch:
    fields, arrays = zip(*columns, strict=True)
    return pa.RecordBatch.from_arrays(list(arrays), schema=pa.schema(list(fields)))
