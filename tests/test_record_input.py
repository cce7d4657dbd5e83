"""Bad input to the Recorder and reader gives clear errors; the pure helpers behave."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skilllang.cell.api import BodyPose, VisualShape
from skilllang.record import ArmFrame, CycleFrame, Recorder, Surface, load_recording
from skilllang.record.recorder import markdown_table, surface_mesh, to_jsonable


def frame(time: float = 0.0, bodies: tuple[str, ...] = ("parts/bolt",), wrench_size: int = 6):
    arm = ArmFrame(
        wrench=np.zeros(wrench_size),
        desired=np.zeros(6),
        error=np.zeros(6),
        tool_position=np.zeros(3),
        wrist_angle=0.0,
        outputs={"z": 0.0},
    )
    poses = {b: BodyPose(position=np.zeros(3), quaternion=np.array([0, 0, 0, 1.0])) for b in bodies}
    return CycleFrame(time, 0, 0, "approach", {"bolt_hand": arm}, poses)


def test_a_frame_with_other_bodies_than_its_step_is_rejected(tmp_path: Path) -> None:
    with Recorder(tmp_path / "r.rrd", {}) as rec:
        rec.log_cycle(frame())
        with pytest.raises(ValueError, match="lacks 'parts/bolt'"):
            rec.log_cycle(frame(0.02, bodies=("parts/nut",)))
        with pytest.raises(ValueError, match="other arms or bodies"):
            rec.log_cycle(frame(0.02, bodies=("parts/bolt", "parts/nut")))
        with pytest.raises(ValueError, match=r"must be \(6,\)"):
            rec.log_cycle(frame(0.02, wrench_size=5))
        rec.log_cycle(frame(0.02))
    # the rejected frames left nothing behind: two cycles, two controller samples
    out = load_recording(tmp_path / "r.rrd")
    assert len(out.scalars("arms/bolt_hand/force/z")) == 2
    assert len(out.scalars("controllers/z/output")) == 2


def test_the_same_controller_name_on_two_arms_is_rejected(tmp_path: Path) -> None:
    f = frame()
    f.arms["nut_hand"] = f.arms["bolt_hand"]
    rec = Recorder(tmp_path / "r.rrd", {})
    rec.log_cycle(f)
    with pytest.raises(ValueError, match="controller 'z' reported by both"):
        rec.close()
    assert rec.closed
    out = load_recording(tmp_path / "r.rrd")  # still a complete file with the rest of the step
    assert len(out.scalars("arms/nut_hand/force/z")) == 1
    assert len(out.scalars("controllers/z/output")) == 1  # the first arm's


def test_unknown_shape_kind_and_bad_surface(tmp_path: Path) -> None:
    with Recorder(tmp_path / "r.rrd", {}) as rec:
        with pytest.raises(ValueError, match="kind 'torus'"):
            rec.log_scene([VisualShape("parts/x", "torus", (1.0,), (1, 2, 3))])
        with pytest.raises(ValueError, match="needs vertices and triangles"):
            rec.log_scene([VisualShape("parts/x", "mesh", (), (1, 2, 3))])
    with pytest.raises(ValueError, match=r"z must have shape \(ny, nx\) = \(2, 3\)"):
        Surface("c", "a", "b", np.arange(3.0), np.arange(2.0), np.zeros((3, 2)), "m")
    with pytest.raises(ValueError, match="at least 2 points"):
        Surface("c", "a", "b", np.zeros(1), np.arange(2.0), np.zeros((2, 1)), "m")
    with pytest.raises(ValueError, match="must be increasing"):
        Surface("c", "a", "b", np.array([0.0, 0.0]), np.zeros(1), np.zeros((1, 2)), "m")


def test_bad_paths(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="is a directory"):
        Recorder(tmp_path, {})
    (tmp_path / "a_file").write_text("not a directory")
    with pytest.raises(OSError):  # the parent is a file
        Recorder(tmp_path / "a_file" / "x.rrd", {})
    if Path("/sys").is_dir():  # not writable even for root: rerun's own error, as an OSError
        with pytest.raises(OSError, match="cannot write the recording"):
            Recorder("/sys/skilllang-test.rrd", {})
    with pytest.raises(FileNotFoundError, match="no recording at"):
        load_recording(tmp_path / "missing.rrd")
    with Recorder(tmp_path / "sub" / "dir" / "r.rrd", {}) as rec:  # parents are created
        rec.log_cycle(frame())
    out = load_recording(tmp_path / "sub" / "dir" / "r.rrd")
    with pytest.raises(KeyError, match="no time-varying data at 'arms/nut_hand/force/z'"):
        out.scalars("arms/nut_hand/force/z")


@settings(max_examples=40, deadline=None)
@given(
    nx=st.integers(2, 12),
    ny=st.integers(1, 12),
    scale=st.floats(0.0, 1e3, allow_nan=False),
)
def test_surface_mesh_is_a_closed_grid_in_the_unit_cube(nx: int, ny: int, scale: float) -> None:
    x = np.sort(np.random.default_rng(nx).uniform(-10, 10, nx)) + np.arange(nx)  # increasing
    y = np.linspace(-1.0, 2.0, ny) if ny > 1 else np.zeros(1)
    z = scale * np.outer(np.sin(y), np.cos(x))
    positions, triangles, colors = surface_mesh(Surface("c", "x", "y", x, y, z, "m"))
    assert positions.shape == (nx * ny, 3) and colors.shape == (nx * ny, 3)
    assert triangles.shape == (2 * (nx - 1) * (ny - 1), 3)
    if ny == 1:  # a curve: no triangles to draw
        return
    assert triangles.min() == 0 and triangles.max() == nx * ny - 1
    assert np.all((positions >= 0.0) & (positions <= 1.0))
    # every grid cell is covered by two triangles of positive area in (u, v)
    a, b, c = (positions[triangles[:, i], :2] for i in range(3))
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    assert np.all(np.abs(cross) > 0)
    if np.ptp(z) > 0:  # the output's extremes map to the cube's floor and ceiling
        assert positions[:, 2].min() == 0.0 and positions[:, 2].max() == 1.0


def test_documents_and_json() -> None:
    text = markdown_table("Run", {"expr": "a|b", "n": 3})
    assert "| expr | a\\|b |" in text and "| n | 3 |" in text
    assert to_jsonable({"a": np.arange(2), 3: (np.float64(1.5), Path("x"))}) == {
        "a": [0, 1],
        "3": [1.5, "x"],
    }


def test_a_run_summary_shows_its_practice_steps_as_a_table() -> None:
    # the viewer's Summary tab showed the steps as one cell of JSON, hundreds of characters
    steps = [{"index": i, "stage": "s", "success": i == 0, "arms": ["bolt_hand", "nut_hand"],
              "rms_force_error_n": {"x": 0.5 / (i + 1), "y": 0.25, "z": 0.125},
              "diagnostics": {f"d{k}": 0.0 for k in range(9)},
              "events": [{"time": 3.6, "label": "contact"}]} for i in range(3)]
    text = markdown_table("Run summary", {"skill": "press", "practice": steps})
    lines = text.splitlines()
    assert "| practice | 3, in the table `practice` below |" in lines
    header = lines[lines.index("## practice") + 2]
    assert header == ("| index | stage | success | arms | rms_force_error_n.x | "
                      "rms_force_error_n.y | rms_force_error_n.z |")
    rows = lines[lines.index(header) + 2:]
    assert rows == [f"| {i} | s | {'true' if i == 0 else 'false'} | bolt_hand, nut_hand | "
                    f"{0.5 / (i + 1):.4g} | 0.25 | 0.125 |" for i in range(3)]
    assert "diagnostics" not in text and "{" not in text  # the rest is in summary_json


def test_a_file_without_footer_is_still_read(tmp_path: Path) -> None:
    """A writer killed before close leaves no manifest; the reader falls back to a scan, and
    keeps rerun's warning about it to itself (`inspect` prints no noise for it)."""
    import rerun as rr

    path = tmp_path / "nofooter.rrd"
    stream = rr.RecordingStream("skilllang", recording_id="no-footer")
    stream.save(path, write_footer=False)
    stream.send_columns(
        "arms/bolt_hand/force/z",
        [
            rr.TimeColumn("sim_time", duration=[0.0, 0.02]),
            rr.TimeColumn("practice", sequence=[0, 0]),
        ],
        rr.Scalars.columns(scalars=[1.5, -2.5]),
    )
    stream.flush()
    stream.disconnect()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = load_recording(path)
    assert rec.salvaged is None  # whole frames: nothing to cut
    fz = rec.scalars("arms/bolt_hand/force/z")
    np.testing.assert_array_equal(fz.values, [1.5, -2.5])
    np.testing.assert_allclose(fz.sim_time, [0.0, 0.02])


def test_a_cell_without_bodies_or_arms_still_records_the_phases(tmp_path: Path) -> None:
    with Recorder(tmp_path / "empty.rrd", {}) as rec:
        for k in range(3):
            rec.log_cycle(CycleFrame(0.02 * k, 0, k, f"p{k}", {}, {}))
    out = load_recording(tmp_path / "empty.rrd")
    assert [p.phase for p in out.phases()] == ["p0", "p1", "p2"]
    np.testing.assert_array_equal(out.scalars("phase/index").values, [0, 1, 2])


def test_an_announced_phase_is_logged_once_and_one_without_cycles_too(tmp_path: Path) -> None:
    with Recorder(tmp_path / "p.rrd", {}) as rec:
        rec.log_phase(0.0, 0, 0, "p0")
        rec.log_cycle(CycleFrame(0.0, 0, 0, "p0", {}, {}))
        rec.log_phase(0.02, 0, 1, "p1")  # its guard held at once: no cycle
        rec.log_event(0.02, 0, "at_once", "p1 ended", phase_index=1)
        rec.log_cycle(CycleFrame(0.02, 0, 2, "p2", {}, {}))  # not announced: from its frame
    out = load_recording(tmp_path / "p.rrd")
    assert [(p.phase, p.time) for p in out.phases()] == [("p0", 0.0), ("p1", 0.02),
                                                         ("p2", 0.02)]
    assert [(e.label, e.phase_index) for e in out.events()] == [("at_once", 1)]


@pytest.mark.parametrize("content", [b"", b"garbage\n", b"RRF2" + b"\0" * 40])
def test_a_file_that_is_not_a_recording_is_a_clear_value_error(tmp_path: Path,
                                                                content: bytes) -> None:
    # rerun's reader raised a bare RuntimeError ("Failed to decode frame") from deep inside
    path = tmp_path / "junk.rrd"
    path.write_bytes(content)
    with pytest.raises(ValueError, match="junk.rrd: not a readable recording"):
        load_recording(path)
