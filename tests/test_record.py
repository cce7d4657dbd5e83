"""Recorder -> .rrd -> load_recording round trips on synthetic runs (no simulator needed)."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pytest

from skilllang.cell.api import BodyPose, VisualShape
from skilllang.record import ArmFrame, CycleFrame, Recorder, Surface, load_recording, paths

ARMS = ("bolt_hand", "nut_hand")
BODIES = ("bolt_hand/link1", "bolt_hand/link2", "nut_hand/link1", "parts/bolt", "parts/block")
PHASES = ("approach", "spiral_search", "screw_in")
NS = 1e-9  # the timelines store integer nanoseconds


@dataclass
class SyntheticRun:
    """What a run produced, kept to compare against what the recording holds."""

    frames: list[CycleFrame] = field(default_factory=list)
    events: list[tuple[float, int, str, str, str | None]] = field(default_factory=list)
    mse: dict[int, dict[str, float]] = field(default_factory=dict)
    surfaces: dict[int, Surface] = field(default_factory=dict)
    summaries: dict[int, dict[str, object]] = field(default_factory=dict)


def make_frame(rng: np.random.Generator, practice: int, k: int, n: int) -> CycleFrame:
    phase_index = min(3 * k // n, len(PHASES) - 1)
    arms = {}
    for a, arm in enumerate(ARMS):
        wrench = rng.normal(size=6)
        desired = np.array([0.0, 0.0, -5.0 * (phase_index > 0), 0.0, 0.0, 0.0])
        outputs = {f"{arm}_z": float(rng.normal())}
        if phase_index == 2 and a == 0:  # a controller active in one phase only
            outputs["bolt_hand_rot"] = float(rng.normal())
        arms[arm] = ArmFrame(
            wrench=wrench,
            desired=desired,
            error=wrench - desired,
            tool_position=rng.normal(size=3),
            wrist_angle=float(rng.uniform(-3, 3)),
            outputs=outputs,
        )
    poses = {}
    for b in BODIES:
        q = rng.normal(size=4)
        poses[b] = BodyPose(position=rng.normal(size=3), quaternion=q / np.linalg.norm(q))
    return CycleFrame(
        time=0.02 * k,
        practice=practice,
        phase_index=phase_index,
        phase=PHASES[phase_index],
        arms=arms,
        poses=poses,
    )


def make_surface(rng: np.random.Generator) -> Surface:
    x = np.linspace(-10.0, 10.0, 9)
    y = np.linspace(-3.0, 3.0, 5)
    return Surface("bolt_hand_z", "ForceErr", "Drift", x, y, rng.normal(size=(5, 9)) * 1e-3, "m")


def scene() -> list[VisualShape]:
    return [
        VisualShape("bolt_hand/link1", "box", (0.02, 0.03, 0.1), (200, 50, 50)),
        VisualShape("bolt_hand/link2", "cylinder", (0.02, 0.2), (50, 200, 50)),
        VisualShape("nut_hand/link1", "sphere", (0.03,), (50, 50, 200), np.array([0, 0, 0.1])),
        VisualShape(
            "parts/bolt",
            "mesh",
            (),
            (90, 90, 90),
            vertices=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float),
            triangles=np.array([[0, 1, 2]]),
        ),
        VisualShape("parts/block", "box", (0.1, 0.1, 0.05), (120, 120, 0)),
    ]


def record_run(path: Path, steps: tuple[int, ...] = (40, 30), seed: int = 1) -> SyntheticRun:
    rng = np.random.default_rng(seed)
    run = SyntheticRun()
    with Recorder(
        path, {"skill": "screw.skill", "seed": seed, "gains": np.array([1.0, 2.0])}
    ) as rec:
        rec.log_scene(scene())
        for p, n in enumerate(steps):
            for k in range(n):
                frame = make_frame(rng, p, k, n)
                run.frames.append(frame)
                rec.log_cycle(frame)
                if k == n // 2:
                    ev = (frame.time, p, "contact", f"force below -2 N in step {p}", "bolt_hand")
                    run.events.append(ev)
                    rec.log_event(*ev)
                if k == n - 1:  # an event of no particular arm, with no message
                    ev = (frame.time, p, "seated", "", None)
                    run.events.append(ev)
                    rec.log_event(*ev)
            run.mse[p] = {"bolt_hand.z": float(rng.uniform()), "nut_hand.z": float(rng.uniform())}
            run.surfaces[p] = make_surface(rng)
            run.summaries[p] = {"success": True, "cycles": n, "rms_force": float(rng.uniform())}
            rec.end_practice(p, run.summaries[p], run.mse[p], [run.surfaces[p]])
        rec.log_summary({"success": True, "practice_steps": len(steps)})
    return run


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[SyntheticRun, Path]:
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    return record_run(path), path


def test_entities_and_timelines_exist(recorded: tuple[SyntheticRun, Path]) -> None:
    _, path = recorded
    rec = load_recording(path)
    assert rec.timelines == {"sim_time", "run_time", "practice"}
    expected = {
        "arms/bolt_hand/force/z",
        "arms/nut_hand/torque/x",
        "arms/bolt_hand/desired_force/z",
        "arms/nut_hand/desired_torque/y",
        "arms/bolt_hand/force_error/x",
        "arms/nut_hand/torque_error/z",
        "arms/bolt_hand/tool_position",
        "arms/nut_hand/wrist_angle",
        "controllers/bolt_hand_z/output",
        "controllers/nut_hand_z/output",
        "controllers/bolt_hand_rot/output",
        "phase",
        "phase/index",
        "events",
        "learning/mse_force/bolt_hand.z",
        "learning/mse_force/nut_hand.z",
        "learning/surface/bolt_hand_z",
        "learning/surface/bolt_hand_z/values",
        "learning/practice_summary",
        "learning/summary/rms_force",
        "run/params",
        "run/summary",
        "cell",
    } | {paths.body(b).lstrip("/") for b in BODIES}
    missing = expected - rec.entity_paths()
    assert not missing, f"missing entities: {sorted(missing)}"


@pytest.mark.parametrize("arm", ARMS)
def test_wrench_desired_error_hold_the_logged_values(
    recorded: tuple[SyntheticRun, Path], arm: str
) -> None:
    run, path = recorded
    rec = load_recording(path)
    frames = run.frames
    for j, (quantity, axis) in enumerate(paths.WRENCH_PARTS):
        measured, desired, error = paths.signal_kinds(quantity)
        for kind, field_name in ((measured, "wrench"), (desired, "desired"), (error, "error")):
            series = rec.scalars(f"arms/{arm}/{kind}/{axis}")
            logged = np.array([getattr(f.arms[arm], field_name)[j] for f in frames])
            np.testing.assert_array_equal(series.values, logged)
            np.testing.assert_allclose(series.sim_time, [f.time for f in frames], atol=NS)
            np.testing.assert_array_equal(series.practice, [f.practice for f in frames])
    pos = rec.scalars(f"arms/{arm}/tool_position")
    np.testing.assert_array_equal(pos.values, [f.arms[arm].tool_position for f in frames])
    wrist = rec.scalars(f"arms/{arm}/wrist_angle")
    np.testing.assert_array_equal(wrist.values, [f.arms[arm].wrist_angle for f in frames])


def test_run_time_is_monotonic_across_practice_steps(recorded: tuple[SyntheticRun, Path]) -> None:
    run, path = recorded
    fz = load_recording(path).scalars("arms/bolt_hand/force/z")
    assert np.all(np.diff(fz.run_time) > 0)
    step0, step1 = fz.in_practice(0), fz.in_practice(1)
    # step 1 starts one control period after step 0 ends; sim_time restarts at 0
    assert step1.run_time[0] == pytest.approx(step0.run_time[-1] + 0.02, abs=NS)
    assert step1.sim_time[0] == 0.0
    np.testing.assert_allclose(step1.run_time - step1.sim_time, step1.run_time[0], atol=NS)


def test_controller_outputs_only_where_active(recorded: tuple[SyntheticRun, Path]) -> None:
    run, path = recorded
    rec = load_recording(path)
    active = [f for f in run.frames if "bolt_hand_rot" in f.arms["bolt_hand"].outputs]
    assert 0 < len(active) < len(run.frames)
    rot = rec.scalars("controllers/bolt_hand_rot/output")
    np.testing.assert_array_equal(
        rot.values, [f.arms["bolt_hand"].outputs["bolt_hand_rot"] for f in active]
    )
    np.testing.assert_allclose(rot.sim_time, [f.time for f in active], atol=NS)
    np.testing.assert_array_equal(rot.practice, [f.practice for f in active])
    z = rec.scalars("controllers/nut_hand_z/output")
    np.testing.assert_array_equal(
        z.values, [f.arms["nut_hand"].outputs["nut_hand_z"] for f in run.frames]
    )


def test_phase_index_and_phase_changes(recorded: tuple[SyntheticRun, Path]) -> None:
    run, path = recorded
    rec = load_recording(path)
    index = rec.scalars("phase/index")
    np.testing.assert_array_equal(index.values, [f.phase_index for f in run.frames])
    changes = [
        (f.time, f.practice, f.phase_index, f.phase)
        for prev, f in zip([None, *run.frames], run.frames, strict=False)
        if prev is None or prev.practice != f.practice or prev.phase_index != f.phase_index
    ]
    got = [(c.time, c.practice, c.phase_index, c.phase) for c in rec.phases()]
    assert len(got) == len(changes) == 2 * len(PHASES)
    for (t, p, i, name), (gt, gp, gi, gname) in zip(changes, got, strict=True):
        assert (gp, gi, gname) == (p, i, name)
        assert gt == pytest.approx(t, abs=NS)


def test_events_with_their_times(recorded: tuple[SyntheticRun, Path]) -> None:
    run, path = recorded
    events = load_recording(path).events()
    assert len(events) == len(run.events)
    for ev, (t, p, label, message, arm) in zip(events, run.events, strict=True):
        assert (ev.practice, ev.label, ev.message, ev.arm, ev.level) == (
            p,
            label,
            message,
            arm,
            "INFO",
        )
        assert ev.time == pytest.approx(t, abs=NS)
    fz = load_recording(path).scalars("arms/bolt_hand/force/z")
    # an event's run_time is the run_time of the cycle it happened in
    for ev in events:
        row = np.flatnonzero((fz.practice == ev.practice) & (np.abs(fz.sim_time - ev.time) < NS))
        assert ev.run_time == pytest.approx(fz.run_time[row[0]], abs=NS)


def test_learning_curve_and_surfaces(recorded: tuple[SyntheticRun, Path]) -> None:
    run, path = recorded
    rec = load_recording(path)
    mse = rec.mse_force()
    assert mse == {
        key: {p: run.mse[p][key] for p in run.mse} for key in ("bolt_hand.z", "nut_hand.z")
    }
    surfaces = rec.surfaces("bolt_hand_z")
    assert sorted(surfaces) == sorted(run.surfaces)
    for p, s in run.surfaces.items():
        got = surfaces[p]
        np.testing.assert_array_equal(got.z, s.z)
        np.testing.assert_array_equal(got.x, s.x)
        np.testing.assert_array_equal(got.y, s.y)
        assert (got.x_name, got.y_name, got.unit) == (s.x_name, s.y_name, s.unit)
    assert "Mesh3D:vertex_positions" in rec.components("learning/surface/bolt_hand_z")
    rms = rec.scalars("learning/summary/rms_force")
    np.testing.assert_array_equal(rms.practice, [0, 1])
    np.testing.assert_array_equal(rms.values, [run.summaries[p]["rms_force"] for p in (0, 1)])


def test_params_summaries_and_documents(recorded: tuple[SyntheticRun, Path]) -> None:
    run, path = recorded
    rec = load_recording(path)
    assert rec.params == {"skill": "screw.skill", "seed": 1, "gains": [1.0, 2.0]}
    assert rec.summary == {"success": True, "practice_steps": 2}
    assert "| seed | 1 |" in rec.document("run/params")
    steps = rec.practice_summaries()
    assert sorted(steps) == [0, 1]
    for p, summary in run.summaries.items():
        assert steps[p] == {"practice": p, **summary, "mse_force": run.mse[p]}


def test_scene_geometry_and_body_poses(recorded: tuple[SyntheticRun, Path]) -> None:
    run, path = recorded
    rec = load_recording(path)
    box = rec.body_geometry("bolt_hand/link1")
    np.testing.assert_allclose(box["Boxes3D:half_sizes"], [[0.02, 0.03, 0.1]], rtol=1e-6)
    cyl = rec.static_components(paths.body("bolt_hand/link2"))
    assert cyl["Cylinders3D:radii"] == pytest.approx([0.02])
    assert cyl["Cylinders3D:lengths"] == pytest.approx([0.2])
    ball = rec.static_components(paths.body("nut_hand/link1"))
    np.testing.assert_allclose(ball["Ellipsoids3D:centers"], [[0, 0, 0.1]], rtol=1e-6)
    mesh = rec.static_components(paths.body("parts/bolt"))
    assert len(mesh["Mesh3D:vertex_positions"]) == 3
    for name in BODIES:
        translation, quaternion = rec.transforms(name)
        logged = [f.poses[name] for f in run.frames]
        np.testing.assert_allclose(translation.values, [p.position for p in logged], rtol=1e-6)
        np.testing.assert_allclose(quaternion, [p.quaternion for p in logged], rtol=1e-5, atol=1e-7)


def test_blueprint_is_in_the_file(recorded: tuple[SyntheticRun, Path]) -> None:
    _, path = recorded
    rec = load_recording(path)
    assert rec.has_blueprint
    views = {(v.kind, v.origin) for v in rec.blueprint_views}
    assert ("3D", "cell") in views
    assert ("3D", "learning/surface") in views
    assert ("TextLog", "events") in views
    assert ("TimeSeries", "learning/mse_force") in views
    assert ("TimeSeries", "controllers") in views
    # a tab per practice-step figure: success (0/1) and cycles (~1000) share no axis
    assert {("TimeSeries", f"learning/summary/{k}")
            for k in ("success", "sim_time_s", "regrasps", "cycles")} <= views
    assert ("TimeSeries", "learning/summary") not in views
    for arm in ARMS:
        assert ("TimeSeries", f"arms/{arm}") in views
        assert ("TimeSeries", f"arms/{arm}/force_error") in views


def test_series_are_told_apart_by_colour(recorded: tuple[SyntheticRun, Path]) -> None:
    """The viewer colours a series with no colour of its own by a hash of its path: the
    controllers' outputs all came out the same grey, two learning curves the same tan."""
    _, path = recorded
    rec = load_recording(path)

    def colour(entity: str) -> int:
        return rec.static_components(entity)["SeriesLines:colors"][0]

    outputs = [paths.controller_output(n) for n in ("bolt_hand_z", "nut_hand_z", "bolt_hand_rot")]
    assert len({colour(e) for e in outputs}) == 3
    curves = [paths.mse_force(k) for k in ("bolt_hand.z", "nut_hand.z")]
    assert colour(curves[0]) != colour(curves[1])
    # the first arm's curve in the z colour of the force plots, the second paler
    assert colour(curves[0]) == colour(paths.arm_signal("bolt_hand", "force", "z"))


def test_blueprint_camera(tmp_path: Path) -> None:
    """The cell view opens on the given eye; without one the viewer picks its own."""
    eye = ((0.9, -0.4, 0.6), (0.22, 0.0, 0.25))
    with Recorder(tmp_path / "eye.rrd", {}, eye=eye):
        pass
    with Recorder(tmp_path / "free.rrd", {}):
        pass
    cell = {v.origin: v for v in load_recording(tmp_path / "eye.rrd").blueprint_views}["cell"]
    assert cell.kind == "3D"
    np.testing.assert_allclose(cell.eye[0], eye[0], rtol=1e-6)
    np.testing.assert_allclose(cell.eye[1], eye[1], rtol=1e-6)
    assert all(v.eye is None for v in load_recording(tmp_path / "free.rrd").blueprint_views)


@pytest.mark.parametrize("count", [1, 2, 4, 7])
def test_the_surface_view_frames_every_surface(tmp_path: Path, count: int) -> None:
    """Every corner of every surface's unit cube, where the recording puts it, is within 20
    degrees of the camera's axis (the viewer's own camera left the third and fourth surfaces
    of a run out of view)."""
    rng = np.random.default_rng(3)
    with Recorder(tmp_path / "s.rrd", {}, surfaces=count) as rec:
        rec.log_cycle(make_frame(rng, 0, 0, 1))
        rec.end_practice(0, {}, {}, [replace(make_surface(rng), controller=f"C{k}")
                                      for k in range(count)])
    recording = load_recording(tmp_path / "s.rrd")
    view = {v.origin: v for v in recording.blueprint_views}
    eye, target = (np.array(p) for p in view["learning/surface"].eye)
    axis = (target - eye) / np.linalg.norm(target - eye)
    corners = []
    for k in range(count):
        table = recording._table(paths.surface(f"C{k}"))
        positions = np.asarray(table.last("Mesh3D:vertex_positions"), dtype=float)
        corners += [positions.min(axis=0), positions.max(axis=0)]
    assert len({tuple(np.round(c, 6)) for c in corners[::2]}) == count  # no two in one place
    for corner in corners:
        ray = corner - eye
        angle = np.degrees(np.arccos(ray @ axis / np.linalg.norm(ray)))
        assert angle < 20.0, (corner, angle)


def test_dataframe_view_matches(recorded: tuple[SyntheticRun, Path]) -> None:
    run, path = recorded
    df = load_recording(path).dataframe("run_time", "/arms/bolt_hand/force/z").to_pandas()
    values = [v[0] for v in df["/arms/bolt_hand/force/z:Scalars:scalars"]]
    np.testing.assert_array_equal(values, [f.arms["bolt_hand"].wrench[2] for f in run.frames])


def test_abort_mid_practice_step_leaves_a_complete_file(tmp_path: Path) -> None:
    path = tmp_path / "aborted.rrd"
    rng = np.random.default_rng(5)
    logged: list[CycleFrame] = []
    with pytest.raises(RuntimeError, match="safety"), Recorder(path, {"seed": 5}) as rec:
        rec.log_scene(scene())
        for k in range(25):
            logged.append(make_frame(rng, 0, k, 25))
            rec.log_cycle(logged[-1])
        rec.end_practice(0, {"success": True}, {"bolt_hand.z": 0.5}, [])
        for k in range(13):  # step 1 dies after 13 cycles, before end_practice
            logged.append(make_frame(rng, 1, k, 40))
            rec.log_cycle(logged[-1])
        rec.log_event(logged[-1].time, 1, "abort", "force limit exceeded", arm="nut_hand")
        raise RuntimeError("safety stop")
    assert rec.closed
    rec.close()  # a second close is harmless
    out = load_recording(path)
    fx = out.scalars("arms/nut_hand/force/x")
    np.testing.assert_array_equal(fx.values, [f.arms["nut_hand"].wrench[0] for f in logged])
    np.testing.assert_array_equal(fx.practice, [0] * 25 + [1] * 13)
    (abort,) = out.events()
    assert (abort.label, abort.level, abort.arm, abort.practice) == (
        "abort",
        "ERROR",
        "nut_hand",
        1,
    )
    assert out.summary is None
    assert out.mse_force() == {"bolt_hand.z": {0: 0.5}}
    with pytest.raises(RuntimeError, match="closed"):
        rec.log_event(0.0, 1, "late", "after close")


def test_two_recorders_in_one_process_do_not_mix(tmp_path: Path) -> None:
    rng = np.random.default_rng(9)
    a, b = Recorder(tmp_path / "a.rrd", {"run": "a"}), Recorder(tmp_path / "b.rrd", {"run": "b"})
    fa, fb = [], []
    for k in range(20):  # interleaved cycle by cycle
        fa.append(make_frame(rng, 0, k, 20))
        fb.append(make_frame(rng, 0, k, 20))
        a.log_cycle(fa[-1])
        b.log_cycle(fb[-1])
    a.log_event(0.1, 0, "contact", "a only")
    a.close()
    b.end_practice(0, {}, {"bolt_hand.z": 2.0}, [])
    b.close()
    ra, rb = load_recording(tmp_path / "a.rrd"), load_recording(tmp_path / "b.rrd")
    assert ra.recording_id != rb.recording_id
    assert (ra.params, rb.params) == ({"run": "a"}, {"run": "b"})
    for rec, frames in ((ra, fa), (rb, fb)):
        fz = rec.scalars("arms/bolt_hand/force/z")
        np.testing.assert_array_equal(fz.values, [f.arms["bolt_hand"].wrench[2] for f in frames])
    assert [e.message for e in ra.events()] == ["a only"] and rb.events() == []
    assert ra.mse_force() == {} and rb.mse_force() == {"bolt_hand.z": {0: 2.0}}


def test_arrays_changed_after_logging_do_not_change_the_recording(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    frame = make_frame(rng, 0, 0, 10)
    wrench = frame.arms["bolt_hand"].wrench
    first = float(wrench[2])
    with Recorder(tmp_path / "m.rrd", {}) as rec:
        rec.log_cycle(frame)
        wrench[2] += 100.0  # the caller reuses its array in place
        frame.time = 0.02
        rec.log_cycle(frame)
    fz = load_recording(tmp_path / "m.rrd").scalars("arms/bolt_hand/force/z")
    np.testing.assert_array_equal(fz.values, [first, first + 100.0])


def test_decimated_poses_keep_every_nth_cycle_and_all_signals(tmp_path: Path) -> None:
    rng = np.random.default_rng(11)
    frames = [make_frame(rng, 0, k, 10) for k in range(10)]
    with Recorder(tmp_path / "d.rrd", {}, pose_every=3) as rec:
        for f in frames:
            rec.log_cycle(f)
    out = load_recording(tmp_path / "d.rrd")
    translation, _ = out.transforms("parts/bolt")
    kept = frames[::3]
    np.testing.assert_allclose(translation.sim_time, [f.time for f in kept], atol=NS)
    np.testing.assert_allclose(
        translation.values, [f.poses["parts/bolt"].position for f in kept], rtol=1e-6
    )
    assert len(out.scalars("arms/bolt_hand/force/x")) == len(frames)
    with pytest.raises(ValueError, match="pose_every must be a positive"):
        Recorder(tmp_path / "e.rrd", {}, pose_every=0)


def test_series_carry_legend_names(recorded: tuple[SyntheticRun, Path]) -> None:
    _, path = recorded
    rec = load_recording(path)
    assert rec.static_components("arms/bolt_hand/force/z")["SeriesLines:names"] == ["force z"]
    desired = rec.static_components("arms/nut_hand/desired_torque/x")
    assert desired["SeriesLines:names"] == ["desired torque x"]
    assert rec.static_components("controllers/bolt_hand_rot/output")["SeriesLines:names"] == [
        "bolt_hand_rot"
    ]
    assert "SeriesPoints:markers" in rec.static_components("learning/mse_force/bolt_hand.z")


def test_rerun_cli_verifies_the_file(recorded: tuple[SyntheticRun, Path]) -> None:
    """The viewer's own loader accepts the file (`rerun rrd verify`, shipped with rerun-sdk)."""
    _, path = recorded
    cli = Path(sys.executable).parent / "rerun"
    if not cli.is_file():
        pytest.skip("the rerun CLI is not installed next to this Python")
    done = subprocess.run(
        [str(cli), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "verified without error" in done.stdout + done.stderr


def test_signals_by_their_language_label(recorded: tuple[SyntheticRun, Path]) -> None:
    run, path = recorded
    rec = load_recording(path)
    err = rec.signal("force_error.nut_hand.y")
    np.testing.assert_array_equal(err.values, [f.arms["nut_hand"].error[1] for f in run.frames])
    wrist = rec.signal("wrist_angle.bolt_hand")
    np.testing.assert_array_equal(
        wrist.values, [f.arms["bolt_hand"].wrist_angle for f in run.frames]
    )
    with pytest.raises(ValueError, match="'drift.bolt_hand.x' is not recorded"):
        rec.signal("drift.bolt_hand.x")


def test_a_one_input_controller_is_recorded_as_a_curve(tmp_path: Path) -> None:
    x = np.linspace(-10.0, 10.0, 21)
    curve = Surface("ZCtl", "ForceErr", "", x, np.zeros(1), (1e-4 * x**3)[None, :], "m")
    with Recorder(tmp_path / "c.rrd", {}) as rec:
        rec.end_practice(0, {}, {}, [curve])
    out = load_recording(tmp_path / "c.rrd")
    got = out.surfaces("ZCtl")[0]
    np.testing.assert_array_equal(got.z, curve.z)
    np.testing.assert_array_equal(got.x, x)
    assert "LineStrips3D:strips" in out.components("learning/surface/ZCtl")
    # read back as it was logged: the curve's y has no name, "" (it came back None)
    assert (got.x_name, got.y_name, got.unit) == ("ForceErr", "", "m")


def test_the_guard_that_ends_a_step_is_before_the_next_step_on_run_time(tmp_path: Path) -> None:
    # a step's last guard fires after its last cycle (at the next cycle's time): step 1 began
    # on that very run_time, and the step's learning-curve point came before its guard event
    rng = np.random.default_rng(3)
    path = tmp_path / "end.rrd"
    with Recorder(path, {}) as rec:
        for p in (0, 1):
            rec.log_phase(0.0, p, 0, PHASES[0])
            for k in range(10):
                rec.log_cycle(make_frame(rng, p, k, 10))
            rec.log_event(0.2, p, "seated", "the guard that ends the step", phase_index=0)
            rec.end_practice(p, {}, {"bolt_hand.z": 0.5})
    out = load_recording(path)
    fz = out.scalars("arms/bolt_hand/force/z")
    seated = [e.run_time for e in out.events()]
    assert fz.in_practice(0).run_time[-1] == pytest.approx(0.18, abs=NS)
    assert seated[0] == pytest.approx(0.2, abs=NS)
    # step 1 starts one control period after step 0's guard, not on it
    assert fz.in_practice(1).run_time[0] == pytest.approx(0.22, abs=NS)
    mse = out.scalars("learning/mse_force/bolt_hand.z")
    np.testing.assert_allclose(mse.run_time, seated, atol=NS)


def test_a_step_that_ran_no_cycle_has_no_learning_curve_point(tmp_path: Path) -> None:
    # a run stopped at the first cycle of step 1 (Ctrl-C) ends that step with an MSE of 0 N^2
    # over no cycles: the curve fell to 0, as if the step had learned everything
    rng = np.random.default_rng(4)
    path = tmp_path / "stopped.rrd"
    with Recorder(path, {}) as rec:
        for k in range(5):
            rec.log_cycle(make_frame(rng, 0, k, 5))
        rec.end_practice(0, {"cycles": 5}, {"bolt_hand.z": 0.5})
        rec.log_phase(0.0, 1, 0, PHASES[0])
        rec.log_event(0.0, 1, "abort", "interrupted", phase_index=0)
        rec.end_practice(1, {"cycles": 0}, {"bolt_hand.z": 0.0})
    out = load_recording(path)
    assert out.mse_force() == {"bolt_hand.z": {0: 0.5}}
    assert out.practice_summaries()[1]["mse_force"] == {}
    np.testing.assert_array_equal(out.scalars("learning/summary/cycles").values, [5, 0])


def test_every_signal_inspect_names_is_read_by_signal(recorded: tuple[SyntheticRun, Path]) -> None:
    # `inspect --signal` took desired_force.<arm>.z, tool_position.<arm>, phase and a
    # controller's name; `Recording.signal` refused them all as "not recorded"
    run, path = recorded
    rec = load_recording(path)
    desired = rec.signal("desired_force.bolt_hand.z")
    np.testing.assert_array_equal(desired.values, [f.arms["bolt_hand"].desired[2]
                                                   for f in run.frames])
    tool = rec.signal("tool_position.nut_hand")
    np.testing.assert_array_equal(tool.values, [f.arms["nut_hand"].tool_position
                                                for f in run.frames])
    np.testing.assert_array_equal(rec.signal("phase").values, [f.phase_index
                                                                for f in run.frames])
    z = rec.signal("nut_hand_z")
    np.testing.assert_array_equal(z.values, [f.arms["nut_hand"].outputs["nut_hand_z"]
                                             for f in run.frames])
    assert set(rec.signal_names()) >= {"desired_torque.nut_hand.x", "wrist_angle.bolt_hand",
                                       "bolt_hand_rot", "force.bolt_hand.y"}
    with pytest.raises(ValueError, match=r"did you mean force_error\.bolt_hand\.z\?"):
        rec.signal("force_eror.bolt_hand.z")
