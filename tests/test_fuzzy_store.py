"""Vertex files: exact round trip, hash check, clear errors, atomic replacement."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from skilllang.fuzzy import VertexFileError, load_vertices, save_vertices
from skilllang.fuzzy import store as store_module

HASH = "ab" * 32


def sample() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    return {"approach_z": rng.normal(size=(7, 7)) * 1e-3,
            "screw_rot": np.array([0.1, 1 / 3, -2.5e-300, 5e300, 0.0, -0.0]),
            "scalar_grid": rng.normal(size=(2, 3, 4))}


def test_round_trip_is_bit_exact(tmp_path):
    path = tmp_path / "skill.vertices.json"
    save_vertices(path, HASH, sample(), meta={"practice_steps": 3, "skill": "screw"})
    loaded = load_vertices(path, HASH)
    assert loaded.keys() == sample().keys()
    for name, v in sample().items():
        assert loaded[name].dtype == np.float64
        assert loaded[name].shape == v.shape
        assert loaded[name].tobytes() == v.tobytes(), name  # same bits, signed zero included


def test_file_is_human_readable_json_with_hash_and_meta(tmp_path):
    path = tmp_path / "v.json"
    save_vertices(path, HASH, sample(), meta={"note": "after stage 2"})
    doc = json.loads(path.read_text())
    assert doc["format"] == "skilllang-vertices"
    assert doc["source_hash"] == HASH
    assert doc["meta"] == {"note": "after stage 2"}
    assert doc["controllers"]["approach_z"]["shape"] == [7, 7]
    assert "\n" in path.read_text()  # indented, not one long line


def test_hash_mismatch_is_a_clear_error(tmp_path):
    path = tmp_path / "v.json"
    save_vertices(path, HASH, sample())
    with pytest.raises(VertexFileError, match="another version of the skill") as info:
        load_vertices(path, "cd" * 32)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(VertexFileError, match="no such vertex file"):
        load_vertices(tmp_path / "absent.json", HASH)
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "skilllang-vertices", "vers')
    with pytest.raises(VertexFileError, match="corrupt vertex file"):
        load_vertices(broken, HASH)
    other = tmp_path / "other.json"
    other.write_text('{"hello": 1}')
    with pytest.raises(VertexFileError, match="not a skilllang vertex file"):
        load_vertices(other, HASH)
    ragged = tmp_path / "ragged.json"
    save_vertices(ragged, HASH, {"c": np.zeros((2, 2))})
    doc = json.loads(ragged.read_text())
    doc["controllers"]["c"]["vertices"] = [[0.0, 1.0], [2.0]]
    ragged.write_text(json.dumps(doc))
    with pytest.raises(VertexFileError, match="corrupt vertices for controller 'c'"):
        load_vertices(ragged, HASH)
    doc["controllers"]["c"]["vertices"] = [[0.0, float("nan")], [float("inf"), 1.0]]
    ragged.write_text(json.dumps(doc))  # Python's json writes NaN and Infinity
    with pytest.raises(VertexFileError, match=r"controller 'c' \(2 not finite\)"):
        load_vertices(ragged, HASH)
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(VertexFileError):
        load_vertices(binary, HASH)


def test_expected_shapes(tmp_path):
    path = tmp_path / "v.json"
    save_vertices(path, HASH, sample())
    shapes = {name: v.shape for name, v in sample().items()}
    ok = load_vertices(path, HASH, expected_shapes=shapes)
    assert ok["approach_z"].shape == (7, 7)
    with pytest.raises(VertexFileError, match=r"shape \(7, 7\), the skill needs \(9, 9\)"):
        load_vertices(path, HASH, expected_shapes={**shapes, "approach_z": (9, 9)})
    with pytest.raises(VertexFileError, match="no vertices for controller 'nut_x'"):
        load_vertices(path, HASH, expected_shapes={**shapes, "nut_x": (7,)})
    del shapes["screw_rot"]  # a controller the skill does not have is not ignored
    with pytest.raises(VertexFileError, match="controller 'screw_rot', which the skill does not"):
        load_vertices(path, HASH, expected_shapes=shapes)


def test_non_finite_vertices_are_refused_before_writing(tmp_path):
    path = tmp_path / "v.json"
    save_vertices(path, HASH, sample())
    before = path.read_bytes()
    with pytest.raises(ValueError, match="not all finite"):
        save_vertices(path, HASH, {"bad": np.array([1.0, np.nan])})
    assert path.read_bytes() == before


def test_a_failure_during_the_write_leaves_the_old_file_intact(tmp_path, monkeypatch):
    path = tmp_path / "v.json"
    save_vertices(path, HASH, sample())
    before = path.read_bytes()

    def failing_fsync(fd: int) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(store_module.os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="disk full"):
        save_vertices(path, HASH, {"new": np.ones(3)})
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert load_vertices(path, HASH).keys() == sample().keys()
    assert sorted(os.listdir(tmp_path)) == ["v.json"]  # no temp file left behind


def test_a_failure_at_the_rename_leaves_the_old_file_intact(tmp_path, monkeypatch):
    path = tmp_path / "v.json"
    save_vertices(path, HASH, sample())
    before = path.read_bytes()

    def failing_replace(src: str, dst: str) -> None:
        raise KeyboardInterrupt  # even an interrupt must not leave a half-written file

    monkeypatch.setattr(store_module.os, "replace", failing_replace)
    with pytest.raises(KeyboardInterrupt):
        save_vertices(path, HASH, {"new": np.ones(3)})
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["v.json"]


def test_save_replaces_an_existing_file(tmp_path):
    path = tmp_path / "v.json"
    save_vertices(path, HASH, sample())
    save_vertices(path, HASH, {"only": np.arange(3.0)})
    assert list(load_vertices(path, HASH)) == ["only"]


def test_a_saved_file_has_the_permissions_of_any_new_file(tmp_path):
    """The temp file of the atomic write is private (0600); the saved file must not be."""
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    path = tmp_path / "v.json"
    save_vertices(path, HASH, sample())
    assert (path.stat().st_mode & 0o777) == (plain.stat().st_mode & 0o777)


@pytest.mark.parametrize("leaf", ["0", True, None, {"v": 0.0}])
def test_a_vertex_that_is_not_a_number_is_corrupt(tmp_path, leaf):
    # np.array(..., dtype=float64) would read "0" as 0.0 and true as 1.0
    path = tmp_path / "v.json"
    save_vertices(path, HASH, {"c": np.zeros((2, 2))})
    doc = json.loads(path.read_text())
    doc["controllers"]["c"]["vertices"] = [[0.0, leaf], [2.0, 3]]  # an int is a number
    path.write_text(json.dumps(doc))
    with pytest.raises(VertexFileError, match="corrupt vertices for controller 'c'"):
        load_vertices(path, HASH)
    doc["controllers"]["c"]["vertices"] = [[0.0, 1], [2.0, 3]]
    path.write_text(json.dumps(doc))
    assert load_vertices(path, HASH)["c"].tolist() == [[0.0, 1.0], [2.0, 3.0]]


def test_a_save_through_a_symlink_replaces_the_file_it_names(tmp_path):
    real = tmp_path / "real.json"
    link = tmp_path / "link.json"
    link.symlink_to(real)
    save_vertices(link, HASH, sample())
    assert link.is_symlink() and real.is_file()
    assert load_vertices(real, HASH).keys() == sample().keys()


def test_a_save_over_a_pipe_is_refused_and_leaves_it(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="not a regular file"):
        save_vertices(fifo, HASH, sample())
    assert fifo.exists() and not fifo.is_file()
    assert not list(tmp_path.glob(".fifo.*"))  # no temp file left behind


@pytest.mark.parametrize("leaf", ["10" + "0" * 400, "-1" + "0" * 400])
def test_an_integer_too_large_for_a_float_is_corrupt_not_an_internal_error(tmp_path, leaf):
    # json reads it as a Python int, which np.array cannot convert (OverflowError)
    path = tmp_path / "v.json"
    save_vertices(path, HASH, {"c": np.zeros(2)})
    path.write_text(path.read_text().replace("0.0,", leaf + ",", 1))
    with pytest.raises(VertexFileError, match="corrupt vertices for controller 'c'"):
        load_vertices(path, HASH)


@pytest.mark.parametrize("shape", ["2", [2.5], [2.0], [True, True], None, [-2]])
def test_a_shape_header_that_is_not_a_list_of_whole_numbers_is_corrupt(tmp_path, shape):
    # int() would have read "2" and 2.5 as the 2 the vertices have
    path = tmp_path / "v.json"
    save_vertices(path, HASH, {"c": np.zeros(2)})
    doc = json.loads(path.read_text())
    doc["controllers"]["c"]["shape"] = shape
    path.write_text(json.dumps(doc))
    with pytest.raises(VertexFileError, match="corrupt vertices for controller 'c'"):
        load_vertices(path, HASH)


def test_a_vertex_file_with_a_byte_order_mark_is_read(tmp_path):
    # a hand-edited file saved by a Windows editor: json.loads refuses the BOM
    path = tmp_path / "v.json"
    save_vertices(path, HASH, sample())
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert load_vertices(path, HASH).keys() == sample().keys()



def test_deeply_nested_json_is_corrupt_not_an_internal_error(tmp_path):
    """`[[[[...` 100 000 deep made json.loads raise RecursionError, which `run --load` reported
    as an internal error and `export` as a traceback."""
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000)
    with pytest.raises(VertexFileError,
                       match=r"deep.json: corrupt vertex file \(nested too deeply\)"):
        load_vertices(path, HASH)


def test_a_replaced_file_keeps_its_permissions(tmp_path):
    """The rename put a file of the umask's mode in place: a private (0600) vertex file became
    world-readable at the next save (fmt and export -o keep a file's mode)."""
    path = tmp_path / "v.json"
    save_vertices(path, HASH, sample())
    path.chmod(0o600)
    save_vertices(path, HASH, {"only": np.arange(3.0)})
    assert (path.stat().st_mode & 0o777) == 0o600
    assert list(load_vertices(path, HASH)) == ["only"]


def test_the_progress_is_kept_and_a_version_1_file_without_it_still_reads(tmp_path):
    path = tmp_path / "v.json"
    progress = {"steps": 1, "plan": [{"stage": "main", "mse_force_n2": {"a.z": 0.1 + 0.2}}]}
    save_vertices(path, HASH, sample(), progress=progress)
    doc = json.loads(path.read_text())
    assert doc["version"] == 2
    assert store_module.load_vertex_file(path, HASH).progress == progress  # floats exact
    old = {k: v for k, v in doc.items() if k != "progress"} | {"version": 1}
    path.write_text(json.dumps(old))  # as vertex files were written before the progress
    saved = store_module.load_vertex_file(path, HASH)
    assert saved.progress is None
    path.write_text(json.dumps(old | {"progress": progress}))  # not a version 1 key: ignored
    assert store_module.load_vertex_file(path, HASH).progress is None
    assert all(saved.vertices[n].tobytes() == v.tobytes() for n, v in sample().items())
    save_vertices(path, HASH, sample())  # without a progress: null, read as none
    assert json.loads(path.read_text())["progress"] is None
    assert store_module.load_vertex_file(path, HASH).progress is None


@pytest.mark.parametrize("change, says", [
    ({"version": 3}, "unsupported vertex file version 3"),
    ({"version": True}, "unsupported vertex file version True"),
    ({"progress": [1, 2]}, "corrupt vertex file (its practice progress is not an object)"),
])
def test_an_unknown_version_or_a_progress_that_is_no_object_is_refused(tmp_path, change, says):
    path = tmp_path / "v.json"
    save_vertices(path, HASH, sample())
    path.write_text(json.dumps(json.loads(path.read_text()) | change))
    with pytest.raises(VertexFileError) as info:
        load_vertices(path, HASH)
    assert str(info.value) == f"{path}: {says}"


def test_a_directory_or_a_binary_file_is_refused_in_plain_words(tmp_path):
    """Not Python's `[Errno 21] Is a directory: '...'` or the codec's message: what `run
    --load` and `export --vertices` print is the message itself."""
    with pytest.raises(VertexFileError) as err:
        load_vertices(tmp_path, HASH)
    assert str(err.value) == f"{tmp_path}: is a directory, not a vertex file"
    binary = tmp_path / "binary.json"
    binary.write_bytes(b'{"a": 1}\xff')
    with pytest.raises(VertexFileError) as err:
        load_vertices(binary, HASH)
    assert str(err.value) == (f"{binary}: not a skilllang vertex file (not UTF-8 text: byte "
                              "0xff at offset 8)")
