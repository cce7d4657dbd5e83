"""Cell description, scenarios, seeded uncertainties, frames and the sensor model (no physics)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from skilllang.cell import CellConfigError, load_description, load_scenario, scenario_names
from skilllang.cell.api import Scenario
from skilllang.cell.frames import (
    apply_increment,
    matrix_to_quat,
    quat_to_matrix,
    rot_x,
    rot_y,
    rot_z,
    rot_zyx,
)
from skilllang.cell.scenario import PARAMS, RANGES, draw_uncertainties, scenario_params
from skilllang.cell.sensor import STILL_CYCLES, WristSensor, lowpass_alpha

ARMS = ("bolt_hand", "nut_hand")


def test_default_description_is_the_papers_cell() -> None:
    d = load_description()
    assert d.control_period == pytest.approx(0.02)
    assert 1 / 240 >= d.physics_dt >= 1e-3
    assert d.physics_steps_per_cycle * d.physics_dt == pytest.approx(d.control_period)
    assert [m.name for m in d.arms] == list(ARMS)
    assert d.delay_cycles == 1
    assert d.safety.max_force > 0 and d.safety.max_torque > 0
    # the monitored tool speed: well above the skills' 2-20 mm/s and 180 deg/s turn-backs
    assert d.safety.max_tool_speed == pytest.approx(0.25)
    assert d.safety.max_tool_turn_speed == pytest.approx(np.radians(360.0))
    assert d.urdf.is_file()


def test_a_toml_mistake_is_given_as_file_line_col_with_the_line_and_a_caret(
        tmp_path: Path) -> None:
    """As a skill file's mistakes are: tomllib hid the position inside its message ("... (at
    line 2, column 15)"), after the path, where an editor does not find it."""
    bad = tmp_path / "noisy.toml"
    bad.write_text('name = "noisy"\n[params\nsensor_noise_n = 1\n')
    with pytest.raises(CellConfigError) as caught:
        load_scenario(str(bad))
    assert str(caught.value).split("\n") == [
        f"{bad}:2:8: not valid TOML: Expected ']' at the end of a table declaration",
        "    [params",
        "           ^"]
    cell = tmp_path / "cell.toml"
    cell.write_text("[cell]\ncontrol_period = \n")
    with pytest.raises(CellConfigError, match=rf"^{cell}:2:18: not valid TOML: Invalid value\n"):
        load_description(cell)
    # no position (the end of the document): the path and the message as tomllib gives it
    bad.write_text('name = "noisy')
    with pytest.raises(CellConfigError, match=r": not valid TOML: Unterminated string \(at end"):
        load_scenario(str(bad))


def test_bad_description_files_give_clear_errors(tmp_path: Path) -> None:
    bad = tmp_path / "cell.toml"
    bad.write_text("[cell\n")
    with pytest.raises(CellConfigError, match="not valid TOML"):
        load_description(bad)
    with pytest.raises(CellConfigError, match="not found"):
        load_description(tmp_path / "missing.toml")
    bad.write_text("[cell]\ncontrol_period = 0.02\n")
    with pytest.raises(CellConfigError, match="missing key"):
        load_description(bad)


def test_named_scenarios_exist_and_select_their_scene() -> None:
    names = scenario_names()
    for name in ("default", "offset_2mm", "transport", "grind", "hole_search", "slot"):
        assert name in names
    tasks = {n: load_scenario(n).task for n in names}
    assert tasks["default"] == "screw" and tasks["offset_2mm"] == "screw"
    assert tasks["transport"] == "transport" and tasks["slot"] == "slot"
    assert load_scenario("offset_2mm").params["grasp_offset_mm"] == 2.0


def test_scenario_files_and_their_errors(tmp_path: Path) -> None:
    f = tmp_path / "mine.toml"
    f.write_text('task = "grind"\n[params]\nbar_friction = 0.5\n')
    sc = load_scenario(f)
    assert (sc.name, sc.task, sc.params) == ("mine", "grind", {"bar_friction": 0.5})
    f.write_text('task = "grind"\n[params]\nbar_fricton = 0.5\n')
    with pytest.raises(CellConfigError, match=r"unknown parameter\(s\) bar_fricton \(did you "
                       r"mean bar_friction\?\); known: "):
        load_scenario(f)
    f.write_text('task = "grind"\n[params]\nzzz = 0.5\n')  # nothing near it: no guess
    with pytest.raises(CellConfigError, match=r"unknown parameter\(s\) zzz; known: "):
        load_scenario(f)
    f.write_text('task = "paint"\n')
    with pytest.raises(CellConfigError, match="unknown task 'paint'"):
        load_scenario(f)
    for value in ('"two"', '"1.5"', "true"):  # TOML has numbers: nothing is coerced
        f.write_text(f'task = "screw"\n[params]\ngrasp_offset_mm = {value}\n')
        with pytest.raises(CellConfigError, match="grasp_offset_mm must be a number"):
            load_scenario(f)
    f.write_text('task = "screw"\n[params]\ngrasp_offset_mm = 1' + "0" * 400 + "\n")
    with pytest.raises(CellConfigError, match="grasp_offset_mm is too large a number"):
        load_scenario(f)  # float() of that integer raised OverflowError: an internal error
    f.write_text('task = "screw"\n[param]\ngrasp_offset_mm = 2.0\n')  # a misspelt table
    with pytest.raises(CellConfigError, match="unknown key 'param'"):
        load_scenario(f)
    f.write_bytes(b"\xff\xfe task")
    with pytest.raises(CellConfigError, match="not a text file"):
        load_scenario(f)
    with pytest.raises(CellConfigError, match="unknown scenario 'nope'.*default"):
        load_scenario("nope")
    with pytest.raises(CellConfigError, match="not found"):
        load_scenario(tmp_path / "absent.toml")
    (tmp_path / "dir.toml").mkdir()
    with pytest.raises(CellConfigError, match="dir.toml: is a directory, not a scenario file"):
        load_scenario(tmp_path / "dir.toml")


@pytest.mark.parametrize("line", ['name = ["a"]', "name = 3", 'name = ""', "task = 5",
                                  'task = ["screw"]', 'task = " "'])
def test_a_scenario_name_or_task_that_is_not_a_string_is_an_error(tmp_path: Path,
                                                                  line: str) -> None:
    # str() made `name = ["a"]` the scenario "['a']" and `task = 5` the unknown task '5'
    f = tmp_path / "mine.toml"
    key = line.split()[0]
    f.write_text(line + "\n" + ('task = "screw"\n' if key == "name" else ""))
    with pytest.raises(CellConfigError, match=f"{key} must be a non-empty string"):
        load_scenario(f)


def test_every_parameter_has_a_default_and_a_meaning() -> None:
    defaults = scenario_params(Scenario("d", "screw"))
    assert set(defaults) == set(PARAMS)
    assert all(isinstance(text, str) and text for _, text in PARAMS.values())


def test_every_parameter_has_a_range_that_holds_its_default_and_is_enforced() -> None:
    assert set(RANGES) == set(PARAMS)
    for name, (default, _) in PARAMS.items():
        lo, hi = RANGES[name]
        assert lo <= default <= hi, name
        assert scenario_params(Scenario("edge", "screw", {name: hi}))[name] == hi
        with pytest.raises(CellConfigError, match=rf"{name} = .* is outside \[{lo:g}, {hi:g}\]"):
            scenario_params(Scenario("wild", "screw", {name: hi + 1.0}))
    with pytest.raises(CellConfigError, match="grasp_offset_mm = -1 is outside"):
        scenario_params(Scenario("neg", "screw", {"grasp_offset_mm": -1.0}))
    for name in scenario_names():
        scenario_params(load_scenario(name))  # every shipped scenario is within range


@pytest.mark.parametrize(("name", "value", "shown"), [
    ("slot_clearance_mm", 20.000001, "20.000001"),
    ("grip_force_n", 1000.0001, "1000.0001"),
    ("ledge_mass_kg", 0.0099999, "0.0099999"),
    ("calibration_diff", -0.5000001, "-0.5000001"),
])
def test_a_value_just_outside_its_range_is_shown_as_written_not_rounded_onto_the_bound(
        name: str, value: float, shown: str) -> None:
    # `:g` wrote these as "20 is outside [0, 20]"
    lo, hi = RANGES[name]
    with pytest.raises(CellConfigError) as err:
        scenario_params(Scenario("edge", "slot", {name: value}))
    assert f"{name} = {shown} is outside [{lo:g}, {hi:g}]" in str(err.value)


def test_draws_are_seeded_and_scaled_by_the_scenario() -> None:
    sc = Scenario("u", "screw", {"grasp_offset_mm": 2.0, "grasp_tilt_deg": 1.0,
                                 "tracking_error_deg": 0.1, "sensor_offset_n": 0.2,
                                 "calibration_diff": 0.1, "block_position_error_mm": 1.5})
    a, b = draw_uncertainties(sc, 7, ARMS), draw_uncertainties(sc, 7, ARMS)
    c = draw_uncertainties(sc, 8, ARMS)
    assert np.array_equal(a.grasp_offset, b.grasp_offset)
    assert np.array_equal(a.joint_offsets["nut_hand"], b.joint_offsets["nut_hand"])
    assert not np.array_equal(a.grasp_offset, c.grasp_offset)
    assert np.linalg.norm(a.grasp_offset) == pytest.approx(2e-3)
    assert np.linalg.norm(a.grasp_tilt) == pytest.approx(np.radians(1.0))
    assert np.linalg.norm(a.block_offset) == pytest.approx(1.5e-3)
    assert a.sensor_gain["nut_hand"] - a.sensor_gain["bolt_hand"] == pytest.approx(0.1, rel=0.5)
    none = draw_uncertainties(Scenario("z", "screw"), 7, ARMS)
    assert not np.any(none.grasp_offset) and not np.any(none.joint_offsets["bolt_hand"])
    assert none.sensor_gain == {"bolt_hand": 1.0, "nut_hand": 1.0}


def test_rotation_helpers() -> None:
    a = np.array([0.1, -0.2, 0.3])
    assert np.allclose(rot_zyx(a), rot_z(0.3) @ rot_y(-0.2) @ rot_x(0.1))
    for r in (rot_zyx(a), rot_x(np.pi), rot_x(np.pi) @ rot_z(np.pi / 2), rot_y(3.0)):
        assert np.allclose(quat_to_matrix(matrix_to_quat(r)), r, atol=1e-12)


def test_increments_in_tool_and_world_frames() -> None:
    r = rot_x(np.pi)  # tool Z points down
    p, r1 = apply_increment(np.zeros(3), r, np.array([0.0, 0.0, 1e-3]), np.zeros(3), "tool")
    assert np.allclose(p, [0.0, 0.0, -1e-3])  # +Z in the tool frame is downwards
    p, _ = apply_increment(np.zeros(3), r, np.array([0.0, 0.0, 1e-3]), np.zeros(3), "world")
    assert np.allclose(p, [0.0, 0.0, 1e-3])
    _, r2 = apply_increment(np.zeros(3), r, np.zeros(3), np.array([0.0, 0.0, 0.1]), "tool")
    assert np.allclose(r2[:, 2], r[:, 2])  # turning about approach keeps approach
    assert np.allclose(r2, r @ rot_z(0.1))
    with pytest.raises(ValueError, match="unknown frame"):
        apply_increment(np.zeros(3), r, np.zeros(3), np.zeros(3), "sensor")


def test_sensor_delays_filters_and_tares() -> None:
    s = WristSensor(alpha=lowpass_alpha(0.02, 0.01), delay=1)
    s.reset(np.zeros(6))
    step = np.array([0.0, 0.0, -5.0, 0.0, 0.0, 0.0])
    s.update(step, 5)
    assert s.reading()[2] == 0.0  # one cycle of delay
    s.update(step, 5)
    first = s.reading()[2]
    assert -5.0 < first < -3.0  # low-passed
    for _ in range(20):
        s.update(step, 5)
    assert s.reading()[2] == pytest.approx(-5.0)
    s.tare()
    assert np.allclose(s.reading(), 0.0)
    s.update(np.full(6, np.nan), 5)
    s.update(np.zeros(6), 5)
    assert np.all(np.isnan(s.reading()))  # a non-finite raw value never silently disappears


def test_a_tare_on_still_cycles_averages_the_noise_away() -> None:
    """Tared on one noisy reading, a sensor keeps that reading's noise as a bias on every later
    one; `still_reading` averages the noise of the last STILL_CYCLES cycles (the load still),
    so over many seeds the bias left is about 1/sqrt(STILL_CYCLES) of the one-reading tare's,
    and without noise it is the reading itself, bit for bit."""
    load = np.array([0.3, -0.2, 4.0, 0.01, 0.0, 0.002])
    biases = {"one reading": [], "still cycles": []}
    for seed in range(200):
        for how, bias in biases.items():
            s = WristSensor(alpha=lowpass_alpha(0.02, 0.01), delay=1, noise=1.5,
                            rng=np.random.default_rng(seed))
            s.reset(load)
            for _ in range(15):
                s.update(load, 5)
            tare_on = s.filtered() if how == "one reading" else s.still_reading()
            s.reset(tare_on)
            s.tare()
            after = []
            for _ in range(400):  # the mean of the readings after: the bias the tare left
                s.update(load, 5)
                after.append(s.reading()[2])
            bias.append(float(np.mean(after)))
    one, still = (float(np.std(biases[k])) for k in ("one reading", "still cycles"))
    assert 0.45 < one < 0.7  # 1.5 N / sqrt(5 samples), low-passed
    assert still < one / np.sqrt(STILL_CYCLES) * 1.4
    quiet = WristSensor(alpha=lowpass_alpha(0.02, 0.01), delay=1)
    quiet.reset(load)
    for i in range(15):
        quiet.update(load * (1.0 + 0.01 * i), 5)  # still settling: no average of the load
    assert np.array_equal(quiet.still_reading(), quiet.filtered())


def test_sensor_gravity_model_removes_the_weight_turned_since_the_tare() -> None:
    # 0.5 kg hanging 0.1 m along the sensor's z, the sensor's z pointing down at the tare
    mass, com, g = 0.5, np.array([0.0, 0.0, 0.1]), -9.81
    down = np.diag([1.0, -1.0, -1.0])  # world from sensor: z down

    def weight(rot: np.ndarray) -> np.ndarray:  # what the load exerts, in the sensor frame
        f = rot.T @ np.array([0.0, 0.0, mass * g])
        return np.concatenate([f, np.cross(com, f)])

    for model in (False, True):
        s = WristSensor(alpha=1.0, delay=0, gravity_model=model, gravity=g, load_mass=mass,
                        load_com=com, rotation=down)
        s.reset(weight(down))
        s.tare()
        assert np.allclose(s.reading(), 0.0)
        # the tool turns 90 deg about world x: the sensor's z is now horizontal
        turned = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]) @ down
        s.rotation = turned
        s.update(weight(turned), 5)
        if model:
            assert np.allclose(s.reading(), 0.0, atol=1e-12)
        else:  # the tare alone leaves the turned weight: 4.9 N along y and its moment
            assert np.linalg.norm(s.reading()[:3]) == pytest.approx(mass * 9.81 * np.sqrt(2))
        # a contact force still reads in full
        s.update(weight(turned) + np.array([0.0, 0.0, -3.0, 0.0, 0.0, 0.0]), 5)
        if model:
            assert np.allclose(s.reading(), [0.0, 0.0, -3.0, 0.0, 0.0, 0.0], atol=1e-12)


def test_sensor_noise_is_seeded() -> None:
    def trace(seed: int) -> np.ndarray:
        s = WristSensor(alpha=1.0, delay=0, noise=0.1, rng=np.random.default_rng(seed))
        s.reset(np.zeros(6))
        out = []
        for _ in range(400):
            s.update(np.zeros(6), 5)
            out.append(s.reading())
        return np.array(out)

    one = trace(1)
    assert np.array_equal(one, trace(1))
    assert not np.array_equal(one, trace(2))
    # a cycle's reading is the mean of its 5 samples: std 0.1 / sqrt(5) = 0.045 N, and the
    # torque axes get 0.02 m times the force's
    force_std, torque_std = one[:, :3].std(), one[:, 3:].std()
    assert force_std == pytest.approx(0.1 / np.sqrt(5), rel=0.1)
    assert torque_std == pytest.approx(0.02 * force_std, rel=0.1)


@pytest.mark.skipif(not Path("/dev/fd").is_dir(), reason="needs /dev/fd")
def test_a_scenario_from_a_pipe_is_read(tmp_path: Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """bash's `--scenario <(make_scene)` passes /dev/fd/63, a pipe: it was taken for the name
    of a shipped scenario (unknown scenario '/dev/fd/63'), being no regular file."""
    import os

    read_end, write_end = os.pipe()
    try:
        os.write(write_end, b'task = "grind"\n[params]\nbar_friction = 0.5\n')
        os.close(write_end)
        sc = load_scenario(f"/dev/fd/{read_end}")
    finally:
        os.close(read_end)
    assert (sc.task, sc.params) == ("grind", {"bar_friction": 0.5})
    (tmp_path / "default").mkdir()  # a directory is not a file: the name is still the name
    monkeypatch.chdir(tmp_path)
    assert load_scenario("default").name == "default"


def test_a_scenario_file_with_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    # a Windows editor's BOM: skill files drop it; scenario files were "not valid TOML"
    f = tmp_path / "bom.toml"
    f.write_bytes(b'\xef\xbb\xbftask = "grind"\n')
    assert load_scenario(f).task == "grind"


def test_a_set_parameter_names_the_scenario_with_its_exact_value() -> None:
    """`--set sensor_noise_n=0.1234567` and `=0.123457` are other runs: not one name."""
    from skilllang.cell import with_params

    default = load_scenario("default")
    assert with_params(default, {"grasp_tilt_deg": 3.0}).name == "default+grasp_tilt_deg=3"
    assert with_params(default, {"sensor_noise_n": 1e-7}).name == "default+sensor_noise_n=1e-07"
    names = {with_params(default, {"sensor_noise_n": v}).name for v in (0.1234567, 0.123457)}
    assert names == {"default+sensor_noise_n=0.1234567", "default+sensor_noise_n=0.123457"}
    many = with_params(default, {"grasp_tilt_deg": 3.000001, "sensor_noise_n": 0.2})
    assert many.name == "default+grasp_tilt_deg=3.000001,sensor_noise_n=0.2"
