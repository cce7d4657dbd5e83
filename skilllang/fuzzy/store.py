"""Vertex files: learned controller vertices saved as JSON, atomically, tied to the skill's hash.

Format (version 2): {"format": "skilllang-vertices", "version": 2, "source_hash": "...",
"meta": {...}, "controllers": {name: {"shape": [...], "vertices": nested lists}},
"progress": {...} or null}. `progress` is how far the saved run's practice went (the runtime's
`plan.progress_record`; this module only keeps it, as an object); version 1, written before
it existed, is the same without it and still reads (its progress is None). Floats are written
with Python's shortest round-tripping repr, so a load returns bit-identical arrays.
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT = "skilllang-vertices"
RRD_MAGIC = b"RRF2"  # how a Rerun recording begins: named as such when given for a vertex file
VERSION = 2
READABLE = (1, 2)  # version 1: no `progress` (a run loaded from it starts its plan afresh)


class VertexFileError(ValueError):
    """A vertex file that cannot be used: missing, corrupt, for another skill, wrong shapes."""


class OtherSkillError(VertexFileError):
    """A vertex file saved for another skill, or another version of this one (its hash)."""


@dataclass(frozen=True)
class VertexFile:
    """What a vertex file holds: the vertices, and the saved run's progress (None if the file
    does not record one: version 1, or saved without it)."""

    vertices: dict[str, np.ndarray]
    progress: dict | None


def _encode(source_hash: str, vertices: Mapping[str, np.ndarray], meta: dict | None,
            progress: dict | None) -> str:
    controllers: dict[str, dict[str, object]] = {}
    for name, value in vertices.items():
        v = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(v)):
            raise ValueError(f"vertices of controller {name!r} are not all finite")
        controllers[str(name)] = {"shape": list(v.shape), "vertices": v.tolist()}
    doc = {"format": FORMAT, "version": VERSION, "source_hash": source_hash,
           "meta": dict(meta or {}), "controllers": controllers,
           "progress": None if progress is None else dict(progress)}
    # allow_nan=False: a NaN in meta would make the file unreadable by strict JSON readers
    return json.dumps(doc, indent=1, allow_nan=False) + "\n"


def save_vertices(path: str | os.PathLike[str], source_hash: str,
                  vertices: Mapping[str, np.ndarray], meta: dict | None = None,
                  progress: dict | None = None) -> None:
    """Write the vertices (and the run's `progress`, a JSON object) atomically: a temp file in
    the same directory, fsync, os.replace.

    A failure at any point leaves an existing file at `path` as it was, and the file that
    replaces it keeps its permissions. A symlink is followed (the file it names is replaced, the
    link stays); a path that is not a regular file (a device, a pipe) is refused with
    ValueError, since the rename would put a file in its place.
    """
    target = Path(path)
    if target.is_symlink():
        target = target.resolve()
    if target.exists() and not target.is_file():
        raise ValueError(f"{path} is not a regular file (a vertex file is written anew and "
                         "renamed into place)")
    text = _encode(source_hash, vertices, meta, progress)  # fails before touching the disk
    # an existing file keeps its permissions (a private one stays private); a new one gets the
    # umask's, not mkstemp's 0600
    mode = stat.S_IMODE(target.stat().st_mode) if target.exists() else 0o666 & ~_umask()
    directory = target.parent if str(target.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_directory(directory)


def _umask() -> int:
    """The process's umask, read without changing it where the system allows (Linux)."""
    with contextlib.suppress(OSError, ValueError, StopIteration):
        status = Path("/proc/self/status").read_text().splitlines()
        return int(next(ln for ln in status if ln.startswith("Umask:")).split()[1], 8)
    mask = os.umask(0)  # elsewhere the only way to read it is to set it, briefly
    os.umask(mask)
    return mask


def _fsync_directory(directory: Path) -> None:
    """Make the rename durable too (not possible on every platform; best effort)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def read_vertex_file(path: str | os.PathLike[str]) -> dict:
    """The parsed document of a vertex file, with its structure checked (no hash check)."""
    target = Path(path)
    try:
        text = target.read_text(encoding="utf-8-sig")  # a hand-edited file may have a BOM
    except FileNotFoundError:
        raise VertexFileError(f"{target}: no such vertex file") from None
    except IsADirectoryError:
        raise VertexFileError(f"{target}: is a directory, not a vertex file") from None
    except UnicodeDecodeError as err:  # a vertex file is JSON text, so this is no vertex file
        if err.object[:4] == RRD_MAGIC:  # `--load runs/x.rrd`: the run's other output
            raise VertexFileError(f"{target}: a Rerun recording, not a vertex file (a run "
                                  "writes its vertices with --save)") from None
        raise VertexFileError(f"{target}: not a skilllang vertex file (not UTF-8 text: byte "
                              f"0x{err.object[err.start]:02x} at offset {err.start})") from None
    except OSError as err:
        raise VertexFileError(f"{target}: cannot read vertex file "
                              f"({err.strerror or err})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        if target.suffix == ".skill":  # `--load other.skill`: not JSON, and not corrupt
            raise VertexFileError(f"{target}: a skill file, not a vertex file (a run writes "
                                  "its vertices with --save)") from None
        raise VertexFileError(f"{target}: corrupt vertex file (invalid JSON at line "
                              f"{err.lineno}, column {err.colno})") from None
    except RecursionError:  # `[[[[...` nested deeper than the parser's stack allows
        raise VertexFileError(f"{target}: corrupt vertex file (nested too deeply)") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise VertexFileError(f"{target}: not a skilllang vertex file")
    version = doc.get("version")
    if type(version) is not int or version not in READABLE:  # `true` == 1 in Python
        raise VertexFileError(f"{target}: unsupported vertex file version {doc.get('version')!r}")
    if not isinstance(doc.get("controllers"), dict) or not isinstance(doc.get("source_hash"), str):
        raise VertexFileError(f"{target}: corrupt vertex file (missing controllers or hash)")
    if not isinstance(doc.get("progress"), dict | None):
        raise VertexFileError(f"{target}: corrupt vertex file (its practice progress is not "
                              "an object)")
    return doc


def _numbers_only(nested: object) -> bool:
    """Whether a JSON value is a number or nested lists of numbers (a bool is not one)."""
    if isinstance(nested, list):
        return all(_numbers_only(item) for item in nested)
    return isinstance(nested, int | float) and not isinstance(nested, bool)


def _shape(header: object) -> tuple[int, ...]:
    """A shape header: a list of whole numbers (int() would take "9" for 9 and 9.5 for 9)."""
    if not isinstance(header, list) or not all(
            isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in header):
        raise ValueError(f"shape {header!r} is not a list of whole numbers")
    return tuple(header)


def load_vertices(path: str | os.PathLike[str], expected_hash: str,
                  expected_shapes: Mapping[str, tuple[int, ...]] | None = None
                  ) -> dict[str, np.ndarray]:
    """Read vertices saved for the skill with content hash `expected_hash` (`load_vertex_file`
    without the progress)."""
    return load_vertex_file(path, expected_hash, expected_shapes).vertices


def load_vertex_file(path: str | os.PathLike[str], expected_hash: str,
                     expected_shapes: Mapping[str, tuple[int, ...]] | None = None
                     ) -> VertexFile:
    """Read vertices saved for the skill with content hash `expected_hash`, and the progress.

    Raises VertexFileError (one line) on a missing or corrupt file, a hash mismatch, or, when
    `expected_shapes` is given, a missing or an extra controller or one of another shape.
    """
    target = Path(path)
    doc = read_vertex_file(target)
    if doc["source_hash"] != expected_hash:
        meta = doc.get("meta")
        learned_for = meta.get("skill") if isinstance(meta, dict) else None
        where = f" (saved from {learned_for})" if isinstance(learned_for, str) else ""
        raise OtherSkillError(f"{target}: vertices were learned for another version of the skill "
                              f"or another skill{where} (hash {doc['source_hash'][:12]}..., "
                              f"expected {expected_hash[:12]}...)")
    out: dict[str, np.ndarray] = {}
    for name, entry in doc["controllers"].items():
        try:
            shape = _shape(entry["shape"])
            if not _numbers_only(entry["vertices"]):
                raise ValueError("not numbers")  # np.array would take "0" and true for 0 and 1
            values = np.array(entry["vertices"], dtype=np.float64)
        except (TypeError, KeyError, ValueError, OverflowError):  # 1e999 as an integer
            raise VertexFileError(f"{target}: corrupt vertices for controller {name!r}") from None
        if values.shape != shape:
            raise VertexFileError(f"{target}: corrupt vertices for controller {name!r} "
                                  f"(shape {values.shape}, header says {shape})")
        if not np.all(np.isfinite(values)):
            bad = int(np.count_nonzero(~np.isfinite(values)))
            raise VertexFileError(f"{target}: corrupt vertices for controller {name!r} "
                                  f"({bad} not finite)")
        out[name] = values
    if expected_shapes is not None:
        extra = sorted(set(out) - set(expected_shapes))
        if extra:  # the hash matched, so the file was edited by hand: refuse, do not guess
            raise VertexFileError(f"{target}: vertices for controller {extra[0]!r}, which the "
                                  "skill does not have")
    for name, shape in (expected_shapes or {}).items():
        if name not in out:
            raise VertexFileError(f"{target}: no vertices for controller {name!r}")
        if out[name].shape != tuple(shape):
            raise VertexFileError(f"{target}: controller {name!r} has vertices of shape "
                                  f"{out[name].shape}, the skill needs {tuple(shape)}")
    # version 1 had no progress: a key of that name in one was not written by skilllang
    return VertexFile(out, doc.get("progress") if doc["version"] >= 2 else None)
