"""`skilllang inspect`: a recording read back in the terminal agrees with the run that wrote it."""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
from pathlib import Path

import pytest
from test_run_cli import TINY  # the tiny learning skill of the CLI tests

from skilllang.cli import main
from skilllang.record.read import frame_ends, load_recording

# The CLI tests' tiny learning skill, going down to contact (a guard event) before its hold.
CONTACT = TINY.replace("skill tiny", "skill touch").replace(
    "    hold bolt_hand for 0.2 s force z = -1 N using ZCtl\n",
    "    approach bolt_hand speed 5 mm/s\n"
    "        until force(bolt_hand, z) < -2 N as contact\n"
    "        fail after 10 s as no_contact\n"
    "    hold bolt_hand for 0.3 s force z = -2 N using ZCtl\n")
assert "approach" in CONTACT  # TINY's hold line was found


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[Path, dict]:
    """Two practice steps on the real cell, recorded; the run's own --json summary."""
    folder = tmp_path_factory.mktemp("inspect")
    skill = folder / "touch.skill"
    skill.write_text(CONTACT)
    rrd = folder / "touch.rrd"
    out = io.StringIO()
    import contextlib

    with contextlib.redirect_stdout(out):
        code = main(["run", str(skill), "--practice", "2", "--record", str(rrd), "--json"])
    assert code == 0
    return rrd, json.loads(out.getvalue())


def inspect(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main(["inspect", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_inspect_prints_the_table_the_run_printed(recorded, capsys) -> None:
    from skilllang.runtime import summary_table

    rrd, doc = recorded
    code, out, err = inspect([str(rrd)], capsys)
    assert code == 0, err
    assert summary_table(doc) in out  # the same rows, from the recording alone
    assert f"{rrd}: a run of " in out and "2 practice steps recorded" in out
    assert "events: 2 (contact 2)" in out


def test_inspect_json_holds_the_runs_summary_and_its_events(recorded, capsys) -> None:
    rrd, doc = recorded
    code, out, _ = inspect([str(rrd), "--json"], capsys)
    got = json.loads(out)
    assert code == 0 and got["complete"] is True and got["cut_off"] is None
    assert got["summary"]["practice"] == doc["practice"]
    assert got["params"]["skill"] == doc["skill"] or got["params"]["skill"].endswith(
        "touch.skill")
    contacts = [e for e in got["events"] if e["label"] == "contact"]
    expected = [e for p in doc["practice"] for e in p["events"] if e["label"] == "contact"]
    assert [c["time"] for c in contacts] == [e["time"] for e in expected]
    # each step: the approach, the contact that ends it, then the hold
    step0 = [(e["kind"], e["label"]) for e in got["events"] if e["practice"] == 0]
    assert step0 == [("phase", "approach"), ("event", "contact"), ("phase", "hold")]
    # every item names its phase: the contact is the approach's (phase items alone had it)
    assert [e["phase_index"] for e in got["events"] if e["practice"] == 0] == [0, 0, 1]
    assert {k for e in got["events"] for k in e} == {
        "practice", "time", "kind", "label", "phase_index", "message", "arm", "level"}


def test_the_recordings_cell_view_opens_where_the_gui_camera_looks(recorded) -> None:
    """A run's blueprint puts the 3D cell view's eye at the GUI camera's: the viewer's own
    choice opened close up on the block."""
    from skilllang.cell import PyBulletCell

    rrd, _ = recorded
    views = {v.origin: v for v in load_recording(rrd).blueprint_views}
    eye, target = PyBulletCell.view_point()
    assert views["cell"].eye is not None
    assert views["cell"].eye[0] == pytest.approx(eye, abs=1e-6)
    assert views["cell"].eye[1] == pytest.approx(target, abs=1e-6)
    # 0.9 m from the rendezvous point, above it, looking down
    assert math.dist(eye, target) == pytest.approx(0.9, abs=1e-3) and eye[2] > target[2]
    assert views["learning/surface"].eye is not None  # framed on the skill's one controller


def test_inspect_json_has_the_signals_named_by_signal_only(recorded, capsys) -> None:
    # its help said "everything ... (signals included)", but a recording's every signal would
    # be megabytes: --json carries the ones --signal names, and says so
    rrd, _ = recorded
    _, out, _ = inspect([str(rrd), "--json"], capsys)
    assert json.loads(out)["signals"] == {}
    _, out, _ = inspect([str(rrd), "--json", "--signal", "ZCtl"], capsys)
    assert list(json.loads(out)["signals"]) == ["ZCtl"]
    from skilllang.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    helps = {o: a.help for a in sub.choices["inspect"]._actions for o in a.option_strings}
    assert "--signal" in helps["--json"] and "signals included" not in helps["--json"]


def test_inspect_events_lists_phases_and_guards_of_one_step(recorded, capsys) -> None:
    rrd, doc = recorded
    code, out, _ = inspect([str(rrd), "--events", "--step", "1"], capsys)
    assert code == 0
    rows = out.split("what\n", 1)[1].splitlines()
    assert [r.split()[0] for r in rows] == ["1", "1", "1"]
    # the guard reads the bolt-hand's force: its event names the arm
    assert "phase 0: approach" in rows[0] and "contact [bolt_hand]: " in rows[1]
    assert "phase 1: hold" in rows[2]
    t_contact = next(e["time"] for e in doc["practice"][1]["events"] if e["label"] == "contact")
    assert float(rows[1].split()[1]) == pytest.approx(t_contact, abs=0.005)


def test_a_phase_its_guard_ends_before_its_first_cycle_is_in_the_phase_log(tmp_path,
                                                                          capsys) -> None:
    # the phase log came from the cycles' frames alone: a hold whose guard held at once ran
    # no cycle and was missing between the two moves, its guard event left under the first
    skill = tmp_path / "instant.skill"
    skill.write_text("skill instant\ntask t\n"
                     "    move bolt_hand by z 1 mm speed 10 mm/s\n"
                     "    hold bolt_hand for 1 s\n"
                     "        until force(bolt_hand, z) > -100 N as at_once\n"
                     "    move bolt_hand by z -1 mm speed 10 mm/s\n"
                     "main t\n")
    rrd = tmp_path / "instant.rrd"
    assert main(["run", str(skill), "--practice", "1", "--record", str(rrd)]) == 0
    capsys.readouterr()
    code, out, _ = inspect([str(rrd), "--json"], capsys)
    assert code == 0
    got = [(e["kind"], e["label"], e["time"]) for e in json.loads(out)["events"]]
    assert [(k, label) for k, label, _ in got] == [
        ("phase", "move"), ("phase", "hold"), ("event", "at_once"), ("phase", "move_2")]
    assert got[1][2] == got[2][2] == got[3][2] == pytest.approx(0.1, abs=1e-6)
    assert [p.phase_index for p in load_recording(rrd).phases()] == [0, 1, 2]


def test_inspect_signal_csv_is_the_recorded_series(recorded, capsys) -> None:
    rrd, _ = recorded
    code, out, _ = inspect([str(rrd), "--signal", "force.bolt_hand.z", "--signal", "ZCtl",
                            "--step", "0"], capsys)
    assert code == 0
    rows = list(csv.reader(io.StringIO(out)))
    assert rows[0] == ["practice", "sim_time_s", "force.bolt_hand.z", "ZCtl"]
    series = load_recording(rrd).signal("force.bolt_hand.z").in_practice(0)
    body = rows[1:]
    assert len(body) == len(series)
    assert [float(r[2]) for r in body] == pytest.approx(series.values.tolist(), rel=1e-8,
                                                        abs=1e-12)
    # ZCtl acts in the hold only: its column is empty during the approach
    active = [r for r in body if r[3] != ""]
    assert 0 < len(active) < len(body)
    assert all(float(r[1]) > 0.0 for r in active)


def test_a_signal_named_without_its_axis_gives_all_three(recorded, capsys) -> None:
    # `--signal tool_position.bolt_hand` gave x/y/z, `--signal force.bolt_hand` an error
    rrd, _ = recorded
    code, out, _ = inspect([str(rrd), "--signal", "force.bolt_hand", "--step", "0"], capsys)
    assert code == 0
    rows = list(csv.reader(io.StringIO(out)))
    assert rows[0] == ["practice", "sim_time_s", *(f"force.bolt_hand.{a}" for a in "xyz")]
    code, one, _ = inspect([str(rrd), "--signal", "force.bolt_hand.y", "--step", "0"], capsys)
    assert [r[3] for r in rows[1:]] == [r[2] for r in list(csv.reader(io.StringIO(one)))[1:]]


@pytest.mark.parametrize("argv, message", [
    (["--signal", "force.bolt_hand.w"], "did you mean force.bolt_hand.z?"),
    (["--step", "5"], "--step 5: the recording has steps 0 to 1"),
])
def test_inspect_usage_errors_exit_2(recorded, argv, message, capsys) -> None:
    rrd, _ = recorded
    code, out, err = inspect([str(rrd), *argv], capsys)
    assert code == 2 and out == ""
    assert message in err and "Traceback" not in err
    if "--signal" in argv:  # the list names the form of all three axes too
        assert "<kind>.<arm>.<x|y|z> (or <kind>.<arm> for all three)" in err


def test_a_file_that_is_no_recording_is_an_error(tmp_path, capsys) -> None:
    text = tmp_path / "notes.rrd"
    text.write_text("hello\n")
    code, _, err = inspect([str(text)], capsys)
    assert code == 1
    assert f"skilllang inspect: {text}: not a readable recording" in err
    code, _, err = inspect([str(tmp_path / "missing.rrd")], capsys)
    assert code == 1 and "no recording at" in err
    # not `cannot read /dev/null as a Rerun recording: no recording at /dev/null`
    code, _, err = inspect([os.devnull], capsys)
    assert (code, err) == (1, f"skilllang inspect: {os.devnull} is not a regular file, not a "
                              "recording\n")


def test_the_runs_other_files_given_for_a_recording_are_named(recorded, tmp_path,
                                                               capsys) -> None:
    """A vertex file or a skill file given to inspect, and a recording given to --load or
    export --vertices, got the other reader's words: Rerun's `expected FourCC header "RRF2",
    got "{\\n \\""`, and `not UTF-8 text: byte 0x94 at offset 31`."""
    rrd, _ = recorded
    skill = tmp_path / "touch.skill"
    skill.write_text(CONTACT)
    vertices = tmp_path / "v.json"
    assert main(["run", str(skill), "--practice", "1", "--record", str(tmp_path / "a.rrd"),
                 "--save", str(vertices)]) == 0
    capsys.readouterr()
    for path, what in ((vertices, "a skilllang vertex file"), (skill, "a skill file")):
        code, _, err = inspect([str(path)], capsys)
        assert (code, err) == (1, f"skilllang inspect: {path}: {what}, not a recording "
                                  "(inspect reads the .rrd a run writes)\n")
    for argv in (["run", str(skill), "--load"], ["export", str(skill), "--vertices"]):
        assert main([*argv, str(rrd)]) == 1
        assert capsys.readouterr().err == (f"skilllang {argv[0]}: {rrd}: a Rerun recording, "
                                           "not a vertex file (a run writes its vertices with "
                                           "--save)\n")
        assert main([*argv, str(skill)]) == 1
        assert capsys.readouterr().err == (f"skilllang {argv[0]}: {skill}: a skill file, not a "
                                           "vertex file (a run writes its vertices with "
                                           "--save)\n")


def test_a_recording_cut_off_mid_frame_is_read_up_to_the_cut(recorded, tmp_path,
                                                             capsys) -> None:
    """What a writer killed with SIGKILL leaves: whole frames, then half of one. The cut is
    put in the frame that brings the run's summary (found by bisection over frame ends)."""
    rrd, doc = recorded
    data = rrd.read_bytes()
    ends = frame_ends(data)
    assert ends is not None
    cut = tmp_path / "cut.rrd"

    def has_summary(n_frames: int) -> bool:
        cut.write_bytes(data[: ends[n_frames - 1]])
        try:
            return load_recording(cut).summary is not None
        except ValueError:  # the first frame only announces the recording
            return False

    lo, hi = 1, len(ends)  # has_summary(hi) holds, and the first frames hold no summary
    assert has_summary(hi) and not has_summary(lo)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if has_summary(mid) else (mid, hi)
    start, end = ends[lo - 1], ends[hi - 1]  # frame `hi` holds the summary
    size = (start + end) // 2
    cut.write_bytes(data[:size])
    code, out, err = inspect([str(cut), "--json"], capsys)
    assert code == 0, err
    got = json.loads(out)
    assert got["cut_off"] == {"bytes_read": start, "file_size": size}
    assert got["complete"] is False
    steps = got["summary"]["practice"]
    assert steps and steps == doc["practice"][: len(steps)]
    code, out, _ = inspect([str(cut)], capsys)
    assert code == 0 and f"cut off after {start} of {size} bytes" in out
    assert "the run did not finish" in out
    # the table's title names the skill as the run's own did, not by its file's path
    assert got["summary"]["skill"] == doc["skill"] == "touch"


def test_output_into_a_closed_pipe_stops_quietly_with_141(recorded) -> None:
    """`skilllang inspect x.rrd --signal ... | head -1`: the reader quits early; the command
    stops without an internal error, exiting as a shell reports a SIGPIPE (128 + 13)."""
    import os
    import subprocess
    import sys

    rrd, _ = recorded
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the first line
    try:
        proc = subprocess.run([sys.executable, "-m", "skilllang.cli", "inspect", str(rrd),
                               "--signal", "force.bolt_hand.z"], stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert proc.returncode == 141
    assert proc.stderr == ""


def test_inspect_shows_the_learning_curve_of_the_recording(recorded, capsys) -> None:
    """Fig. 4a in numbers: per key, one mean-squared force error per practice step, as the
    recording holds it (for the learning arm: its RMS of the run's summary, squared)."""
    rrd, doc = recorded
    code, out, _ = inspect([str(rrd), "--json"], capsys)
    curve = json.loads(out)["mse_force_n2"]["bolt_hand.z"]
    rms = [p["per_arm"]["bolt_hand"]["rms_force_error_n"]["z"] for p in doc["practice"]]
    assert curve == pytest.approx([r * r for r in rms], rel=1e-9)
    code, out, _ = inspect([str(rrd)], capsys)
    row = next(line for line in out.splitlines() if line.strip().startswith("bolt_hand.z"))
    assert [float(v) for v in row.split()[1:]] == pytest.approx(curve, rel=5e-3)  # 3 digits


def test_the_learning_curve_shows_the_arms_the_table_pools(recorded, capsys) -> None:
    # the nut-hand, which no controller drives, showed 4 N^2 beside the table's bolt-hand;
    # and no phase names it, so it has no desired force and no learning curve at all
    rrd, doc = recorded
    assert {a for p in doc["practice"] for a in p["arms"]} == {"bolt_hand"}
    assert {a for p in doc["practice"] for a in p["per_arm"]} == {"bolt_hand"}
    code, out, _ = inspect([str(rrd), "--json"], capsys)
    assert {k.split(".")[0] for k in json.loads(out)["mse_force_n2"]} == {"bolt_hand"}
    code, out, _ = inspect([str(rrd)], capsys)
    curve = out.split("learning curve:")[1].split("\n\n")[0].splitlines()[1:]
    assert curve[0].split() == ["step", "0", "1"]  # a column per practice step
    assert [ln.split()[0] for ln in curve[1:4]] == ["bolt_hand.x", "bolt_hand.y", "bolt_hand.z"]
    assert not any(ln.strip().startswith("nut_hand.") for ln in curve)
    assert "outside the table" not in out


def test_an_arm_a_phase_names_but_no_controller_drives_is_noted_beside_the_curve(
        tmp_path, capsys) -> None:
    # `hold both`: the nut-hand has the phase's desired force, so its error counts (per_arm,
    # the curve in --json), but the table pools the bolt-hand only, which ZCtl drives
    skill = tmp_path / "touch.skill"
    both = CONTACT.replace("    hold bolt_hand for 0.3 s", "    hold both for 0.3 s")
    assert both != CONTACT
    skill.write_text(both)
    rrd = tmp_path / "touch.rrd"
    assert main(["run", str(skill), "--practice", "2", "--record", str(rrd), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {a for p in doc["practice"] for a in p["per_arm"]} == {"bolt_hand", "nut_hand"}
    code, out, _ = inspect([str(rrd)], capsys)
    assert "(nut_hand too, outside the table: no controller drives it; --json has every arm)" \
        in out


def test_no_table_line_ends_in_spaces(recorded, capsys) -> None:
    from skilllang.cli.sweep_commands import sweep_table
    from skilllang.runtime import summary_table

    _, doc = recorded
    assert all(ln == ln.rstrip() for ln in summary_table(doc).splitlines())
    assert all(ln == ln.rstrip() for ln in sweep_table("touch", "default", []).splitlines())


def test_a_step_stopped_at_its_first_cycle_has_no_learning_curve_point(tmp_path,
                                                                       capsys) -> None:
    # a Ctrl-C before step 1's first cycle: its mean-squared error over no cycles was logged
    # as 0 N^2, the curve in the viewer and in inspect fell to 0 as if it had learned it all
    from skilllang.cell import load_scenario
    from skilllang.cli.run_commands import new_cell
    from skilllang.compile import compile_source
    from skilllang.record import Recorder
    from skilllang.runtime import RunOptions, fuzzy_laws, run_program
    from skilllang.runtime.interpreter import RunInterrupted

    class StopAfterFirstStep(Recorder):
        ended = False

        def end_practice(self, *args, **kwargs) -> None:
            super().end_practice(*args, **kwargs)
            self.ended = True

    program = compile_source(TINY, "tiny.skill")
    rrd = tmp_path / "stopped.rrd"
    cell = new_cell()
    try:
        with StopAfterFirstStep(rrd, {"skill": "tiny.skill"}) as rec:
            options = RunOptions(practice=3, stop_requested=lambda: rec.ended)
            with pytest.raises(RunInterrupted) as stopped:
                run_program(program, cell, load_scenario("default"), options,
                            fuzzy_laws(program), rec)
            rec.log_summary(stopped.value.result.to_dict())
    finally:
        cell.close()
    assert [p.cycles for p in stopped.value.result.practice][1] == 0
    code, out, _ = inspect([str(rrd), "--json"], capsys)
    curve = json.loads(out)["mse_force_n2"]["bolt_hand.z"]
    assert code == 0 and len(curve) == 2 and curve[0] > 0 and curve[1] is None
    code, out, _ = inspect([str(rrd)], capsys)
    row = next(ln for ln in out.splitlines() if ln.strip().startswith("bolt_hand.z"))
    assert row.split()[1:] == [f"{curve[0]:.3g}", "-"]


def test_the_step_under_way_when_the_writer_died_can_be_picked(tmp_path, capsys) -> None:
    # what `kill -9` leaves: the step under way has its phase lines and events (sent as they
    # happen) but no cycles or summary; --step refused it though --events listed its lines
    from skilllang.record import CycleFrame, Recorder
    from skilllang.runtime import PracticeResult

    rrd = tmp_path / "killed.rrd"
    done = PracticeResult(index=0, stage="main", task="t", success=True).to_dict()
    with Recorder(rrd, {"skill": "k.skill", "skill_name": "k"}) as rec:
        rec.log_phase(0.0, 0, 0, "hold")
        rec.log_cycle(CycleFrame(0.0, 0, 0, "hold", {}, {}))
        rec.end_practice(0, done, {})
        rec.log_phase(0.0, 1, 0, "hold")
        rec.log_event(0.5, 1, "contact", "under way", arm="bolt_hand", phase_index=0)
    code, out, err = inspect([str(rrd), "--events", "--step", "1"], capsys)
    assert code == 0, err
    rows = out.split("what\n", 1)[1].splitlines()
    assert [r.split()[:3] for r in rows] == [["1", "0.00", "phase"], ["1", "0.50", "contact"]]
    code, _, err = inspect([str(rrd), "--step", "2"], capsys)
    assert code == 2 and "the recording has steps 0 to 1" in err
