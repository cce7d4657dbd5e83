"""`skilllang run` / `compare` on bad input: clear messages and exit codes, never a traceback."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

from skilllang.cli import main

BAD = """skill bad
input Err: force_error(bolt_hand, z) in [-10 N 10 N] granularity 3
"""


@pytest.fixture
def bad_skill(tmp_path):
    path = tmp_path / "bad.skill"
    path.write_text(BAD)
    return path


@pytest.mark.parametrize("command", ["run", "compare"])
def test_malformed_skill_prints_diagnostics_and_exits_1(command, bad_skill, capsys) -> None:
    code = main([command, str(bad_skill)])
    err = capsys.readouterr().err
    assert code == 1
    assert err.startswith(f"{bad_skill}:2:")  # the documented format, no prefix before it
    assert "^" in err
    assert "Traceback" not in err


def test_trials_without_the_pid_baseline_is_a_usage_error(capsys) -> None:
    # `--baseline none --trials 3` was taken without a word: nothing is tuned for none
    code = main(["compare", "skills/screw.skill", "--baseline", "none", "--trials", "3"])
    assert code == 2
    assert "--trials is the PID search's budget: it needs --baseline pid" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["run", "compare", "sweep"])
def test_a_missing_skill_file_is_reported_as_check_reports_it(command, tmp_path, capsys) -> None:
    """run said `skilllang run: x: no such skill file`, check `x:1:1: cannot read the file:
    ...`: one message in the compiler's format, exit 1, for every command."""
    missing = str(tmp_path / "nope.skill")
    assert main(["check", missing]) == 1
    checked = capsys.readouterr().err
    assert checked == f"{missing}:1:1: cannot read the file: No such file or directory\n"
    assert main([command, missing]) == 1
    assert capsys.readouterr().err == checked
    assert main([command, str(tmp_path)]) == 1  # a directory: the compiler's message too
    assert capsys.readouterr().err == f"{tmp_path}:1:1: cannot read the file: Is a directory\n"


def test_a_skill_read_through_a_pipe_runs(tmp_path, capsys) -> None:
    """`run <(make_skill)` was refused, `no such skill file`, as the pipe is not a regular file;
    check read it. A sweep's workers read the file again: --jobs refuses a pipe up front."""
    import threading

    pipe = tmp_path / "skill.pipe"
    os.mkfifo(pipe)
    text = "skill piped\ntask t\n    wait for 0.04 s\nmain t\n"

    def feed() -> None:
        with pipe.open("w") as fh:
            fh.write(text)

    writer = threading.Thread(target=feed, daemon=True)
    writer.start()
    code = main(["run", str(pipe), "--record", str(tmp_path / "p.rrd")])
    if writer.is_alive():  # the run never opened the pipe: let the writer's open return
        os.close(os.open(pipe, os.O_RDONLY | os.O_NONBLOCK))
    writer.join(timeout=10)
    out, err = capsys.readouterr()
    assert code == 0, err
    assert out.startswith("piped on default")
    code = main(["sweep", str(pipe), "--seeds", "0-1", "--jobs", "2"])  # nothing reads it
    assert code == 2
    assert "--jobs 2: each worker reads" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["run", "-"], ["compare", "-"], ["sweep", "-"],
                                  ["export", "-", "--vertices", "v.json"]])
def test_standard_input_as_the_skill_of_a_run_is_a_usage_error(argv, capsys) -> None:
    """It read a file named '-': `-:1:1: cannot read the file: No such file or directory`."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"skilllang {argv[0]}: - (standard input) cannot be ")
    assert "check, show and fmt read standard input" in err


@pytest.mark.parametrize("argv", [["run"], ["run", "x.skill", "--practice", "0"],
                                  ["run", "x.skill", "--practice", "two"],
                                  ["run", "x.skill", "--practice", "99999999999999999999"],
                                  ["run", "x.skill", "--seed", "-1"],
                                  ["compare", "x.skill", "--seed", "-1"],
                                  ["compare", "x.skill", "--baseline", "lqr"]])
def test_usage_errors_exit_2(argv, capsys) -> None:
    assert main(argv) == 2
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["run", "x.skill", "--seed", "1_0"],
                                  ["run", "x.skill", "--practice", "1_0"],
                                  ["sweep", "x.skill", "--seeds", "0-1_0"],
                                  ["sweep", "x.skill", "--jobs", "1_0"],
                                  ["export", "x.skill", "--vertices", "v.json",
                                   "--tolerance", "1_0"],
                                  ["inspect", "x.rrd", "--step", "1_0"]])
def test_numbers_with_a_digit_separator_are_refused(argv, capsys) -> None:
    # Python reads `1_0` as 10: a typo for 1.0 or 10 must not run as either
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "'1_0'" in err or "'0-1_0'" in err


def test_unknown_scenario_is_a_usage_error(capsys) -> None:
    code = main(["run", "skills/screw.skill", "--scenario", "no_such_scenario_xyz"])
    err = capsys.readouterr().err
    assert code == 2
    assert "no_such_scenario_xyz" in err and "Traceback" not in err


def test_a_mistyped_scenario_gets_a_guess_and_is_named_once(tmp_path, capsys) -> None:
    """As a skill's `scenario offset_2m` gets one; not `scenario 'offset_2m': unknown scenario
    'offset_2m'`, nor `scenario 'x.toml': scenario file not found: x.toml`."""
    for command in (["run", "skills/screw.skill"], ["scenarios"]):
        assert main([*command, "--scenario", "offset_2m"] if command[0] == "run"
                    else [*command, "offset_2m"]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"skilllang {command[0]}: unknown scenario 'offset_2m' (did you "
                              "mean 'offset_2mm'?); known: both_hands, "), err
    missing = tmp_path / "x.toml"
    assert main(["run", "skills/screw.skill", "--scenario", str(missing)]) == 2
    assert capsys.readouterr().err == f"skilllang run: scenario file not found: {missing}\n"


def test_vertices_of_another_skill_are_refused(tmp_path, capsys) -> None:
    from skilllang.fuzzy import save_vertices

    other = tmp_path / "other.json"
    save_vertices(other, "f" * 64, {"ZCtl": [[0.0]]}, meta={"skill": "skills/grind.skill"})
    code = main(["run", "skills/screw.skill", "--load", str(other),
                 "--record", str(tmp_path / "r.rrd")])
    err = capsys.readouterr().err
    assert code == 1
    assert "another version of the skill or another skill (saved from skills/grind.skill)" in err


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is Linux's")
def test_gui_without_a_display_is_a_usage_error(monkeypatch, tmp_path, capsys) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    rrd = tmp_path / "gui.rrd"
    code = main(["run", "skills/screw.skill", "--gui", "--record", str(rrd)])
    err = capsys.readouterr().err
    assert code == 2
    assert "skilllang run: --gui: the PyBullet GUI needs a display" in err
    assert "internal error" not in err and "Traceback" not in err


TINY = """skill tiny
input FzErr: force_error(bolt_hand, z) in [-10 N, 10 N] granularity 3
    terms Neg, Zero, Pos
output MoveZ: translate(bolt_hand, z) in mm
    singletons Down = -0.1 mm, Stay = 0 mm, Up = 0.1 mm
controller ZCtl: MoveZ from FzErr
    IF FzErr IS Neg THEN MoveZ Down
    IF FzErr IS Zero THEN MoveZ Stay
    IF FzErr IS Pos THEN MoveZ Up
    learn rule a rate 0.01 mm/N
task t
    hold bolt_hand for 0.2 s force z = -1 N using ZCtl
main t
"""


def test_save_to_a_directory_is_refused_before_the_run(tmp_path, capsys) -> None:
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    rrd = tmp_path / "t.rrd"
    code = main(["run", str(skill), "--save", str(tmp_path), "--record", str(rrd)])
    assert code == 2
    assert f"skilllang run: --save {tmp_path} is a directory" in capsys.readouterr().err
    assert not rrd.exists()  # refused before anything ran


@pytest.mark.parametrize("command", ["run", "compare"])
def test_a_recording_path_that_cannot_be_written_is_refused_before_the_run(
        command, tmp_path, capsys) -> None:
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    code = main([command, str(skill), "--record", str(tmp_path)])
    assert code == 2
    assert f"skilllang {command}: --record {tmp_path} is a directory" in capsys.readouterr().err
    blocked = tmp_path / "file"
    blocked.write_text("x")  # a file where the recording's directory should be
    code = main([command, str(skill), "--record", str(blocked / "t.rrd")])
    assert code == 2
    err = capsys.readouterr().err
    assert f"--record {blocked / 't.rrd'}: cannot write there" in err and "Traceback" not in err


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs Linux's /dev/full")
def test_a_full_disk_for_the_recording_gets_our_message_and_no_log_line_of_rerun(
        tmp_path) -> None:
    """Writing the recording's header to a full disk: the one line saying so, exit 1. Rerun's
    Rust side also logged `WARN re_sdk::log_sink: Dropping data in MemorySink` after it, with
    colour codes in a pipe (the CLI now sets RUST_LOG=error unless one is given)."""
    import os
    import subprocess

    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    env = {k: v for k, v in os.environ.items() if k != "RUST_LOG"}
    done = subprocess.run([sys.executable, "-m", "skilllang", "run", str(skill), "--record",
                           "/dev/full"], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 1, done.stderr
    assert done.stderr.startswith("skilllang run: cannot write the recording /dev/full:")
    assert "No space left on device" in done.stderr
    assert len(done.stderr.splitlines()) == 1, done.stderr  # no WARN line, no colour codes


def test_an_existing_writable_recording_target_is_accepted(tmp_path) -> None:
    from skilllang.cli.run_commands import writable_file

    existing = tmp_path / "old.rrd"
    existing.write_bytes(b"keep")
    writable_file(existing, "--record", "run.rrd")  # opened for appending: nothing raised
    assert existing.read_bytes() == b"keep"  # and nothing written or truncated
    writable_file(Path("/dev/null"), "--record", "run.rrd")


def test_a_save_that_fails_after_the_run_still_prints_the_summary(tmp_path, capsys,
                                                                 monkeypatch) -> None:
    from skilllang import fuzzy

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(fuzzy, "save_vertices", full_disk)
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    nested = tmp_path / "new" / "dir" / "v.json"  # the parent is made before the run
    code = main(["run", str(skill), "--practice", "1", "--save", str(nested),
                 "--record", str(tmp_path / "t.rrd")])
    out, err = capsys.readouterr()
    assert code == 1
    assert nested.parent.is_dir()
    assert "   0 main               yes" in out  # the summary table
    assert "note: cannot save the vertices" in out
    assert "skilllang run: cannot save the vertices" in err and "No space left" in err


def test_a_scenario_of_another_scene_than_the_skills_own_is_noted(tmp_path, capsys) -> None:
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY.replace("skill tiny\n", "skill tiny\nscenario default\n"))
    code = main(["run", str(skill), "--practice", "1", "--scenario", "transport",
                 "--record", str(tmp_path / "t.rrd")])
    err = capsys.readouterr().err
    assert code == 0
    assert ("note: scenario 'transport' builds the transport scene; the skill's own scenario "
            "'default' builds the screw scene") in err
    # a variant of the skill's own scene is not worth a note
    code = main(["run", str(skill), "--practice", "1", "--scenario", "offset_2mm",
                 "--record", str(tmp_path / "t.rrd")])
    assert code == 0 and "note:" not in capsys.readouterr().err


def test_a_parameter_the_scene_does_not_use_is_noted(tmp_path, capsys) -> None:
    # `--set ledge_mass_kg=2` on a screw scene was taken without a word and changed nothing
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    toml = tmp_path / "heavy.toml"
    toml.write_text('task = "screw"\n[params]\nledge_mass_kg = 2.0\n')
    code = main(["run", str(skill), "--practice", "1", "--scenario", str(toml),
                 "--set", "bar_friction=1", "--record", str(tmp_path / "t.rrd")])
    err = capsys.readouterr().err
    assert code == 0
    assert ("note: the screw scene does not use ledge_mass_kg, bar_friction: they have no "
            "effect") in err
    code = main(["run", str(skill), "--practice", "1", "--set", "grasp_tilt_deg=1",
                 "--record", str(tmp_path / "t.rrd")])
    assert code == 0 and "note:" not in capsys.readouterr().err


def test_default_recordings_of_one_second_get_their_own_files(tmp_path) -> None:
    from skilllang.cli.run_commands import default_recording

    skill = Path("skills/screw.skill")
    names = [default_recording(skill, tmp_path) for _ in range(3)]
    assert len(set(names)) == 3 and all(n.exists() for n in names)  # reserved on the spot
    assert all(n.name.startswith("screw-") and n.suffix == ".rrd" for n in names)


@pytest.mark.parametrize("outputs, message", [
    (["--record", "{skill}"], "a recording's name must end in .rrd"),
    (["--record", "{tmp}/run.txt"], "a recording's name must end in .rrd"),
    (["--save", "{skill}"], "is the skill file itself"),
    (["--record", "{tmp}/same.rrd", "--save", "{tmp}/same.rrd"], "name the same file"),
])
def test_outputs_that_would_overwrite_the_skill_or_each_other_are_refused(
        outputs, message, tmp_path, capsys) -> None:
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    argv = [a.format(skill=skill, tmp=tmp_path) for a in outputs]
    code = main(["run", str(skill), *argv])
    assert code == 2
    assert message in capsys.readouterr().err
    assert skill.read_text() == TINY  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.skill"]  # nothing written


def default_signals() -> None:
    """A child's SIGINT and SIGTERM as a terminal's command gets them: pytest started in the
    background of a script (`pytest ... &`) passes SIGINT on ignored, and the run keeps an
    ignored signal ignored (on purpose: see the test below), so a Ctrl-C test would wait
    for a run that never stops. For Popen's preexec_fn."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def test_sigterm_closes_the_run_like_ctrl_c_and_exits_143(tmp_path) -> None:
    """A `kill` (or a CI's cancel) during a run on the real cell: the step is closed out, the
    recording is complete and readable, the exit code is 128 + SIGTERM. The signal is sent
    once the progress line (shown on a terminal only: stderr is a pseudo-terminal here) says
    the hold is a simulated second in, not after a fixed time: on a loaded machine that
    could still be the imports, where a SIGTERM kills the process outright."""
    import os
    import pty
    import re
    import signal
    import subprocess
    import threading
    import time

    from skilllang.record import load_recording

    skill = tmp_path / "long.skill"
    skill.write_text(TINY.replace("for 0.2 s", "for 60 s"))
    rrd = tmp_path / "long.rrd"
    terminal, child_end = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "skilllang.cli", "run", str(skill),
                             "--record", str(rrd)], stdout=subprocess.PIPE,
                            stderr=child_end, text=True, preexec_fn=default_signals)
    os.close(child_end)
    chunks: list[bytes] = []

    def read_terminal() -> None:
        while True:
            try:
                data = os.read(terminal, 4096)
            except OSError:  # EIO: the child's side closed
                return
            if not data:
                return
            chunks.append(data)

    reader = threading.Thread(target=read_terminal, daemon=True)
    reader.start()

    def stderr_text() -> str:
        return b"".join(chunks).decode(errors="replace")

    def sim_time() -> float:
        times = re.findall(r"t = +([0-9.]+) s", stderr_text())
        return float(times[-1]) if times else -1.0

    try:
        deadline = time.monotonic() + 300.0  # generous: a loaded machine, a cold cache
        while sim_time() < 1.0 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert sim_time() >= 1.0, f"the hold never got under way: {stderr_text()!r}"
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=300)
        reader.join(timeout=30)
    finally:
        proc.kill()
        os.close(terminal)
    err = stderr_text()
    assert proc.returncode == 143, err
    assert "interrupted" in err and "Traceback" not in err
    assert f"recording: {rrd}" in out
    events = load_recording(rrd).events()  # a truncated file would not load
    assert "abort" in [e.label for e in events]


# Runs the command as `python -m skilllang.cli ARGS` does, but holds it inside the import of
# the module named first (sys.argv[1]) after saying so on stderr, until a signal ends the wait.
PAUSED_AT_IMPORT = """
import importlib.abc, runpy, sys, time

name = sys.argv.pop(1)


class PauseAt(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):
        if fullname == name:
            sys.meta_path.remove(self)
            sys.stderr.write(f"paused at import {name}\\n")
            sys.stderr.flush()
            time.sleep(120)  # the test's SIGINT ends this with a KeyboardInterrupt
        return None


sys.meta_path.insert(0, PauseAt())
sys.argv[0] = "skilllang"
runpy.run_module("skilllang.cli", run_name="__main__", alter_sys=True)
"""


@pytest.mark.parametrize("module", ["numpy", "lark"])
def test_ctrl_c_while_the_command_is_still_loading_prints_no_traceback(module, tmp_path) -> None:
    """Interrupted during its imports (numpy for the controllers, lark for the compiler: the
    first second or so), the command says so in one line and exits 130. The command is held
    inside that import until the signal comes: a SIGINT sent after a fixed time landed, on a
    loaded machine, in Python's own start-up (site, runpy), before the command's first line,
    where no program can catch it."""
    import signal
    import subprocess

    proc = subprocess.Popen([sys.executable, "-c", PAUSED_AT_IMPORT, module, "run",
                             "skills/screw.skill", "--record", str(tmp_path / "r.rrd")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_signals)
    try:
        first = proc.stderr.readline()  # blocks until the command is held in the import
        assert first == f"paused at import {module}\n", first + proc.stderr.read()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert "Traceback" not in err, err
    assert proc.returncode == 130, (proc.returncode, err)
    assert err == "skilllang: interrupted\n"  # main's own line: nothing else was printed
    assert not (tmp_path / "r.rrd").exists()  # stopped before the run was set up


def test_a_run_refused_after_its_default_recording_was_reserved_leaves_no_empty_file(
        tmp_path, monkeypatch, capsys) -> None:
    from skilllang.cli import run_commands

    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    monkeypatch.chdir(tmp_path)

    def no_display(gui: bool = False):
        raise run_commands.CommandError("--gui: no display", run_commands.EXIT_USAGE)

    monkeypatch.setattr(run_commands, "new_cell", no_display)
    assert main(["run", str(skill), "--gui"]) == 2
    assert "no display" in capsys.readouterr().err
    assert list((tmp_path / "runs").glob("*.rrd")) == []  # reserved, then dropped


def test_a_save_that_is_not_a_regular_file_is_refused_before_the_run(tmp_path, capsys) -> None:
    """The vertex file is written by renaming a new file over it: over a device or a pipe that
    would put a regular file where the device was (as root, `--save /dev/null` replaced
    /dev/null); a pipe also blocked the check, waiting for a reader. (A pipe stands in for
    /dev/null here, which the test must not risk.)"""
    import os
    import threading

    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    pipe = tmp_path / "vertices.json"
    os.mkfifo(pipe)
    codes: list[int] = []
    command = threading.Thread(daemon=True, target=lambda: codes.append(main(
        ["run", str(skill), "--save", str(pipe), "--record", str(tmp_path / "t.rrd")])))
    command.start()
    command.join(timeout=30)
    assert codes == [2], "the command blocked on the pipe or ran"
    err = capsys.readouterr().err
    assert f"skilllang run: --save {pipe} is not a regular file" in err
    assert pipe.is_fifo() and not (tmp_path / "t.rrd").exists()


def test_a_save_through_a_symlink_writes_the_file_it_names(tmp_path, capsys) -> None:
    import json

    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    real = tmp_path / "real.json"
    link = tmp_path / "link.json"
    link.symlink_to(real.name)  # dangling until the save makes the file it names
    code = main(["run", str(skill), "--practice", "1", "--save", str(link),
                 "--record", str(tmp_path / "t.rrd")])
    assert code == 0
    assert f"vertices saved: {link}" in capsys.readouterr().out
    assert link.is_symlink() and real.is_file()  # the link kept, its file written
    assert "ZCtl" in json.loads(real.read_text())["controllers"]


def test_an_unknown_scenario_in_the_skill_is_an_error_of_the_file(tmp_path, capsys) -> None:
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY.replace("skill tiny\n", "skill tiny\nscenario defualt\n"))
    code = main(["run", str(skill), "--record", str(tmp_path / "t.rrd")])
    err = capsys.readouterr().err
    assert code == 1  # the file's mistake, at its line; a --scenario typo is a usage error
    assert err.startswith(f"{skill}:2:10: unknown scenario 'defualt' (did you mean 'default'?)")
    assert "^" in err and "Traceback" not in err
    # --scenario chooses another scene: the skill's own name is not needed then
    code = main(["run", str(skill), "--practice", "1", "--scenario", "default",
                 "--record", str(tmp_path / "t.rrd")])
    assert code == 0


def test_compare_with_pid_on_a_skill_without_controllers_tunes_nothing(tmp_path, capsys) -> None:
    # each trial would run the same task: no trials, and the output says why there are no gains
    skill = tmp_path / "idle.skill"
    skill.write_text("skill idle\ntask t\n    wait for 0.1 s\nmain t\n")
    argv = ["compare", str(skill), "--baseline", "pid", "--record", str(tmp_path / "i.rrd")]
    assert main(argv) == 0
    assert "no gains to tune" in capsys.readouterr().out
    assert main([*argv, "--json"]) == 0
    tuning = json.loads(capsys.readouterr().out)["pid_tuning"]
    assert tuning["trials"] == 0 and tuning["gains"] == {}


def test_a_scenario_file_with_a_misspelt_parameter_is_named_once_with_a_guess(tmp_path,
                                                                              capsys) -> None:
    toml = tmp_path / "s_typo.toml"
    toml.write_text('name = "s_typo"\ntask = "screw"\n\n[params]\nsensor_noise_nn = 0.1\n')
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    assert main(["run", str(skill), "--scenario", str(toml)]) == 2
    err = capsys.readouterr().err
    assert f"skilllang run: scenario '{toml}': unknown parameter(s) sensor_noise_nn (did you " \
           "mean sensor_noise_n?)" in err
    assert "s_typo':" not in err.replace(f"{toml}'", "")  # not also by the name inside it


def test_outputs_that_would_overwrite_the_scenario_file_are_refused(tmp_path, capsys) -> None:
    """`--save my.toml --scenario my.toml` wrote the vertices over the scenario."""
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    scene = 'task = "screw"\n[params]\ngrasp_offset_mm = 0.5\n'
    toml = tmp_path / "mine.toml"
    toml.write_text(scene)
    code = main(["run", str(skill), "--scenario", str(toml), "--save", str(toml),
                 "--record", str(tmp_path / "t.rrd")])
    assert code == 2
    assert f"skilllang run: --save {toml} is the --scenario file" in capsys.readouterr().err
    rrd_named = tmp_path / "mine.rrd"  # a scenario file need not end in .toml
    rrd_named.write_text(scene)
    for command in ("run", "compare"):
        code = main([command, str(skill), "--scenario", str(rrd_named),
                     "--record", str(rrd_named)])
        assert code == 2
        assert "is the --scenario file" in capsys.readouterr().err
    assert toml.read_text() == scene and rrd_named.read_text() == scene
    assert not (tmp_path / "t.rrd").exists()  # refused before the run


@pytest.mark.parametrize("command", ["run", "compare"])
def test_a_recording_that_is_a_pipe_is_refused_before_the_run(command, tmp_path,
                                                              capsys) -> None:
    """The check opened an existing --record for appending: on a pipe that nothing reads the
    open waited for ever, and a SIGTERM (`timeout`) was only noted for a run that never
    began."""
    import os
    import threading

    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    pipe = tmp_path / "live.rrd"
    os.mkfifo(pipe)
    codes: list[int] = []
    thread = threading.Thread(daemon=True, target=lambda: codes.append(main(
        [command, str(skill), "--record", str(pipe)])))
    thread.start()
    thread.join(timeout=30)
    assert codes == [2], "the command blocked on the pipe or ran"
    assert f"skilllang {command}: --record {pipe} is a pipe" in capsys.readouterr().err
    assert pipe.is_fifo()


def test_a_signal_the_caller_ignores_stays_ignored_during_a_run() -> None:
    """A shell runs `skilllang run ... &` with SIGINT ignored, so that a Ctrl-C meant for the
    script's foreground job leaves it running; the run's handler took SIGINT back and stopped
    the background run at its next control cycle."""
    import signal

    from skilllang.cli.run_commands import deferred_interrupts

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        received: list[int] = []
        with deferred_interrupts(received):
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            signal.raise_signal(signal.SIGINT)
            assert callable(signal.getsignal(signal.SIGTERM))  # the other one is handled
        assert received == []
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


def test_compare_whose_skill_run_fails_says_why_on_stderr(tmp_path, capsys) -> None:
    """`compare` exited 1 with nothing on stderr (`run` says `failed: <cause>`), so with
    --json a script saw an exit code and no reason outside the JSON."""
    skill = tmp_path / "tiny.skill"
    failing = TINY.replace("using ZCtl\n", "using ZCtl\n        fail after 0.1 s as too_slow\n")
    assert failing != TINY
    skill.write_text(failing)
    code = main(["compare", str(skill), "--baseline", "none", "--json"])
    out, err = capsys.readouterr()
    assert code == 1
    doc = json.loads(out)  # still the one JSON object on stdout
    assert doc["skill"]["success"] is False
    assert "skilllang compare: the skill's run failed: phase 'hold'" in err
    assert "fail guard 'too_slow' fired" in err


def test_a_closed_stdout_after_a_run_is_not_an_internal_error(tmp_path, monkeypatch,
                                                               capsys) -> None:
    """`skilllang run ... | head -1` reported `internal error: BrokenPipeError` (exit 1) once
    the reader had gone; it stops quietly with 141 (128 + SIGPIPE), the run's outputs kept."""
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)

    class ClosedPipe:
        def write(self, text: str) -> int:
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self) -> None:
            pass

    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    rrd = tmp_path / "t.rrd"
    code = main(["run", str(skill), "--save", str(tmp_path / "v.json"), "--record", str(rrd)])
    assert code == 141
    assert "internal error" not in capsys.readouterr().err
    assert rrd.stat().st_size > 0 and (tmp_path / "v.json").is_file()


def test_a_file_named_like_the_skills_scenario_in_the_current_directory_is_not_read(
        tmp_path, monkeypatch, capsys) -> None:
    """A skill's `scenario default` (or none, so `default`) is the shipped scenario: a file
    `./default` (notes, anything) was read as its TOML and ended the run (exit 2)."""
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "default").write_text("my notes\n")
    code = main(["run", str(skill), "--practice", "1", "--record", str(tmp_path / "t.rrd")])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "tiny on default (seed 0, fuzzy)" in out
    # an explicit --scenario may still name a file, whatever its name
    assert main(["run", str(skill), "--scenario", "default",
                 "--record", str(tmp_path / "t.rrd")]) == 2
    assert "default:1:4: not valid TOML" in capsys.readouterr().err


def test_save_of_a_skill_without_controllers_writes_an_empty_vertex_file(tmp_path,
                                                                        capsys) -> None:
    """Its step completed, yet the note said `no practice step completed: vertices not saved`
    and no file came, so a later `--load` or `export --vertices` of it failed."""
    skill = tmp_path / "still.skill"
    skill.write_text("skill still\ntask t\n    hold bolt_hand for 0.1 s\nmain t\n")
    saved = tmp_path / "v.json"
    rrd = str(tmp_path / "t.rrd")
    assert main(["run", str(skill), "--save", str(saved), "--record", rrd]) == 0
    out = capsys.readouterr().out
    assert f"vertices saved: {saved}" in out and "not saved" not in out
    assert json.loads(saved.read_text())["controllers"] == {}
    # the recording's run summary says where they went: it was written before the save
    from skilllang.record import load_recording

    assert load_recording(rrd).summary["vertices_saved"] == str(saved)
    assert main(["run", str(skill), "--load", str(saved), "--record", rrd]) == 0


def test_a_compare_recording_has_the_run_parameters_a_run_recording_has(tmp_path) -> None:
    """compare's run/params lacked source_hash and practice, which run's have."""
    from skilllang.record import load_recording

    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    recordings = {}
    for command, extra in (("run", []), ("compare", ["--baseline", "none"])):
        rrd = tmp_path / f"{command}.rrd"
        assert main([command, str(skill), "--practice", "2", "--record", str(rrd), *extra]) == 0
        recordings[command] = load_recording(rrd).params
    assert recordings["compare"]["practice"] == 2
    assert recordings["compare"]["source_hash"] == recordings["run"]["source_hash"]
    assert set(recordings["run"]) - set(recordings["compare"]) == {"load"}  # compare has none


def test_a_default_recording_that_cannot_be_written_is_not_blamed_on_record(
        tmp_path, monkeypatch, capsys) -> None:
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs").write_text("x")  # a file where the runs/ directory should be
    assert main(["run", str(skill)]) == 2
    err = capsys.readouterr().err
    assert "skilllang run: the default recording runs/tiny-" in err
    assert "runs is a file, not a directory" in err and "--record" not in err


def test_set_changes_a_scenario_parameter_as_a_scenario_file_would(tmp_path, capsys) -> None:
    """`--set sensor_offset_n=0.3` on default: the same run as a TOML file with that value,
    under the name default+sensor_offset_n=0.3."""
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    scenario = tmp_path / "offset.toml"
    scenario.write_text('name = "offset"\ntask = "screw"\n\n[params]\nsensor_offset_n = 0.3\n')
    docs = []
    for extra in (["--set", "sensor_offset_n=0.3"], ["--scenario", str(scenario)],
                  ["--set", "sensor_offset_n=0.0"]):
        assert main(["run", str(skill), "--practice", "1", "--json", "--record",
                     str(tmp_path / "t.rrd"), *extra]) == 0
        docs.append(json.loads(capsys.readouterr().out))
    assert docs[0]["scenario"] == "default+sensor_offset_n=0.3"
    assert docs[0]["practice"] == docs[1]["practice"]
    assert docs[0]["practice"] != docs[2]["practice"]  # the offset changes the run


@pytest.mark.parametrize(("setting", "message"), [
    ("grasp_tilt=3", "--set: scenario 'default': unknown parameter(s) grasp_tilt (did you mean "
                     "grasp_tilt_deg?)"),
    ("GRASP_TILT_DEG=3", "unknown parameter(s) GRASP_TILT_DEG (did you mean grasp_tilt_deg?)"),
    ("grasp_tilt_deg=90", "grasp_tilt_deg = 90 is outside [0, 30]"),
    ("grasp_tilt_deg=nan", "grasp_tilt_deg = nan is not finite"),
    ("grasp_tilt_deg", "argument --set: expected key=value"),
    ("grasp_tilt_deg=abc", "argument --set: grasp_tilt_deg: expected a number, got 'abc'"),
    ("grasp_tilt_deg=1_0", "argument --set: grasp_tilt_deg: expected a number, got '1_0'"),
])
def test_bad_settings_are_usage_errors(setting, message, tmp_path, capsys) -> None:
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    rrd = tmp_path / "t.rrd"
    assert main(["run", str(skill), "--set", setting, "--record", str(rrd)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not rrd.exists()  # refused before the run


@pytest.fixture
def read_only_dir(tmp_path):
    """A directory no file can be created in, even by root (chattr +i), with `old.json` in it."""
    import os
    import subprocess

    folder = tmp_path / "ro"
    folder.mkdir()
    (folder / "old.json").write_text("old vertices")
    folder.chmod(0o555)
    if os.access(folder, os.W_OK):  # root: the mode does not stop it
        done = subprocess.run(["chattr", "+i", str(folder)], capture_output=True)
        if done.returncode != 0:
            folder.chmod(0o755)
            pytest.skip("cannot make a directory read-only here")
    try:
        yield folder
    finally:
        subprocess.run(["chattr", "-i", str(folder)], capture_output=True)
        folder.chmod(0o755)


def test_a_save_into_a_read_only_directory_is_refused_before_the_run(read_only_dir, tmp_path,
                                                                      capsys) -> None:
    """The file exists and is writable, so the check (open it for appending) passed; the run
    went on, and only the save at its end found that no temp file could be made beside it."""
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    old = read_only_dir / "old.json"
    rrd = tmp_path / "t.rrd"
    code = main(["run", str(skill), "--practice", "1", "--save", str(old), "--record", str(rrd)])
    err = capsys.readouterr().err
    assert code == 2
    assert f"skilllang run: --save {old}: cannot write there: " in err
    assert f"(the file is written anew in {read_only_dir} and renamed into place)" in err
    assert not rrd.exists()  # refused before the run
    assert old.read_text() == "old vertices"
    link = tmp_path / "link.json"  # through a link: the directory of the file it names
    link.symlink_to(old)
    assert main(["run", str(skill), "--save", str(link), "--record", str(rrd)]) == 2
    assert f"written anew in {read_only_dir} and" in capsys.readouterr().err


def test_a_save_that_fails_after_the_run_says_the_old_file_is_kept(tmp_path, capsys,
                                                                  monkeypatch) -> None:
    from skilllang import fuzzy
    from skilllang.fuzzy import store

    def read_only_now(path, *args, **kwargs):  # the directory turned read-only during the run
        def refuse(*a, **k):
            raise PermissionError(13, "Permission denied", str(path) + ".tmp123")
        monkeypatch.setattr(store.tempfile, "mkstemp", refuse)
        return store.save_vertices(path, *args, **kwargs)

    monkeypatch.setattr(fuzzy, "save_vertices", read_only_now)
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    old = tmp_path / "v.json"
    old.write_text("old vertices")
    code = main(["run", str(skill), "--practice", "1", "--save", str(old),
                 "--record", str(tmp_path / "t.rrd")])
    out, err = capsys.readouterr()
    assert code == 1
    message = (f"cannot save the vertices to {old}: Permission denied; the vertex file there is "
               "left as it was")
    assert f"note: {message}" in out and f"skilllang run: {message}" in err
    assert ".tmp123" not in err  # not the temp file's name
    assert old.read_text() == "old vertices"


def test_compare_json_has_the_pid_search_as_docs_running_describes_it(tmp_path, capsys) -> None:
    """The tuning's trials in --json: the start (multipliers 1, 1, 0) first, then kp doubled;
    the budget holds, the cost is the best trial's and the baseline's run reproduces it."""
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    code = main(["compare", str(skill), "--baseline", "pid", "--trials", "3", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0
    tuning = doc["pid_tuning"]
    history = tuning["history"]
    assert len(history) == tuning["trials"] <= 3
    assert history[0]["multipliers"] == [1.0, 1.0, 0.0]
    assert history[1]["multipliers"] == [2.0, 1.0, 0.0]
    assert tuning["cost"] == min(t["cost"] for t in history)
    assert tuning["all_failed"] is False
    base = doc["baseline"]["practice"][0]
    assert sum(base["mse_force_n2"].values()) == pytest.approx(tuning["cost"], rel=1e-12)


def test_compare_says_when_every_pid_trial_failed(tmp_path, capsys) -> None:
    """The cost of a failed trial is 1000-2000 N^2 of penalty; it was printed as 'the best
    trial's mean-squared force error ... 1195.590 N^2'."""
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY.replace("using ZCtl\n", "using ZCtl\n        fail after 0.1 s as slow\n"))
    code = main(["compare", str(skill), "--baseline", "pid", "--trials", "2"])
    out = capsys.readouterr().out
    assert code == 1  # the skill's own run failed too
    assert "PID gains tuned in 2 trials (every trial failed; the best one's cost, 1" in out
    assert "mean-squared force error" not in out


def test_a_save_over_a_read_only_file_is_refused_before_the_run(tmp_path, capsys) -> None:
    """The file is replaced by a rename, which a read-only file does not stop (nor, as root,
    did the check that opened it for appending)."""
    skill = tmp_path / "tiny.skill"
    skill.write_text(TINY)
    old = tmp_path / "v.json"
    old.write_text("old vertices")
    old.chmod(0o444)
    rrd = tmp_path / "t.rrd"
    code = main(["run", str(skill), "--save", str(old), "--record", str(rrd)])
    assert code == 2
    assert f"skilllang run: --save {old}: the file is read-only" in capsys.readouterr().err
    assert old.read_text() == "old vertices" and not rrd.exists()


def test_the_progress_line_fits_the_terminal_so_updates_do_not_scroll(capsys) -> None:
    """The line was 85-100 characters: on an 80-column terminal it wrapped, and each `\\r`
    went back to the start of its last row only, so every update left a row behind."""
    from types import SimpleNamespace

    from skilllang.cli.run_commands import ProgressLine

    at = SimpleNamespace(practice=3, stage="learn_z", phase="screw_in", time=41.2,
                         force_error=(0.48, 0.19, 0.31))
    for columns, prefix in ((80, ""), (80, "seed 3 (4/8): "), (40, ""), (200, "")):
        line = ProgressLine(total=4, enabled=True, prefix=prefix, columns=columns)
        line(at)
        line(at)
        line.done()
        err = capsys.readouterr().err
        rows = err.split("\r")
        assert all(len(r) < columns for r in rows), (columns, rows)
        if columns == 80 and not prefix:  # all of it still fits, the z error too
            assert "step 3 (4 of 4) [learn_z] screw_in" in err and "0.48/0.19/0.31 N" in err
        if columns == 200:  # a wide one gets the padded line docs/running.md shows
            assert "F err x/y/z =  0.48/ 0.19/ 0.31 N" in err


@pytest.mark.parametrize("argv", [
    ["check", ""], ["check", "skills/screw.skill", ""], ["fmt", "--check", ""], ["show", ""],
    ["run", ""], ["run", "skills/screw.skill", "--scenario", ""],
    ["run", "skills/screw.skill", "--record", ""], ["run", "skills/screw.skill", "--save", ""],
    ["run", "skills/screw.skill", "--load", ""],
    ["compare", "skills/screw.skill", "--scenario", ""],
    ["sweep", "skills/screw.skill", "--record-dir", ""], ["inspect", ""], ["scenarios", ""],
    ["export", "skills/screw.skill", "--vertices", ""],
    ["export", "skills/screw.skill", "--vertices", "v.json", "-o", ""]])
def test_an_empty_name_is_a_usage_error(argv, capsys) -> None:
    """Path('') is '.': `check ""` (an unset shell variable) checked every skill below the
    current directory, `--record ""` was 'a directory', and `--scenario ""` ran the skill's
    own scene as if no --scenario had been given."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"usage: skilllang {argv[0]}")
    assert err.endswith(": an empty name (an unset shell variable?)\n")
