"""`skilllang sweep`: one run per seed on the real cell, the same runs `run --seed` makes."""

from __future__ import annotations

import pytest
from test_e2e_screw import cli_json  # the CLI's one JSON object, parsed
from test_run_cli import TINY, default_signals  # the CLI tests' tiny learning skill

from skilllang.cli import main
from skilllang.cli.sweep_commands import seed_list
from skilllang.record import load_recording

# Holds still and fails if the x force reads over 0.07 N for 0.1 s: on `uncertain` that
# depends on the seed's sensor offset (seeds 2 and 3 draw 0.10 N along the bolt-hand's x, 0
# and 1 below zero). Until the tracking error was in place before the tare, its step at the
# start fired a guard at 0.2 N without the `for` on seeds 2, 6 and 9.
OFFSET = """skill offset
task t
    hold bolt_hand for 0.3 s
        fail if force(bolt_hand, x) > 0.07 N for 0.1 s as offset
main t
"""


@pytest.fixture(scope="module")
def offset_skill(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "offset.skill"
    path.write_text(OFFSET)
    return path


@pytest.fixture(scope="module")
def swept(offset_skill) -> tuple[int, dict]:
    return cli_json(["sweep", str(offset_skill), "--seeds", "0-2", "--scenario", "uncertain",
                     "--json"])


def test_each_seed_is_the_run_that_run_makes_with_that_seed(swept, offset_skill, tmp_path):
    code, doc = swept
    assert doc["seeds"] == [0, 1, 2] and len(doc["runs"]) == 3
    for seed, run in zip(doc["seeds"], doc["runs"], strict=True):
        _, alone = cli_json(["run", str(offset_skill), "--seed", str(seed), "--scenario",
                             "uncertain", "--json", "--record", str(tmp_path / "r.rrd")])
        assert run["seed"] == seed
        assert run["success"] == alone["success"] and run["cause"] == alone["cause"]
        assert run["practice"] == alone["practice"]


def test_a_failing_seed_makes_the_sweep_fail_and_is_counted(swept) -> None:
    code, doc = swept
    outcomes = [r["success"] for r in doc["runs"]]
    assert any(outcomes) and not all(outcomes)  # the skill is seed-dependent here
    assert doc["succeeded"] == sum(outcomes) and doc["completed"] == 3
    assert doc["success_rate"] == pytest.approx(sum(outcomes) / 3)
    assert doc["success"] is False and code == 1


def test_the_table_has_a_row_per_seed_the_causes_and_the_rate(offset_skill, capsys) -> None:
    code = main(["sweep", str(offset_skill), "--seeds", "0-2", "--scenario", "uncertain"])
    out = capsys.readouterr().out
    assert code == 1
    rows = [line.split() for line in out.splitlines() if line[:6].strip().isdigit()]
    assert [r[0] for r in rows] == ["0", "1", "2"]
    failed = [r[0] for r in rows if r[1] == "NO"]
    assert failed and len(failed) < 3
    for seed in failed:
        assert f"seed {seed} failed: phase 'hold' (hold at {offset_skill}:3:5): fail guard " \
               "'offset' fired" in out
    ok = 3 - len(failed)
    assert f"success: {ok} of 3 seeds ({100 * ok / 3:.0f}%)" in out


def test_every_practice_step_is_summed_up_over_the_seeds_that_ran_it(offset_skill,
                                                                      capsys) -> None:
    code, doc = cli_json(["sweep", str(offset_skill), "--seeds", "0-2", "--scenario",
                          "uncertain", "--practice", "2", "--json"])
    ran = [r["practice"] for r in doc["runs"]]
    assert sorted(len(steps) for steps in ran)[0] == 1 < len(max(ran, key=len))  # one stopped
    assert [s["seeds"] for s in doc["steps"]] == [3, sum(len(steps) > 1 for steps in ran)]
    for k, step in enumerate(doc["steps"]):
        got = [steps[k] for steps in ran if len(steps) > k]
        assert step["succeeded"] == sum(p["success"] for p in got)
        for a in "xyz":
            values = [p["rms_force_error_n"][a] for p in got]
            assert step["mean_rms_force_error_n"][a] == pytest.approx(sum(values) / len(values))
            assert step["worst_rms_force_error_n"][a] == max(values)
    main(["sweep", str(offset_skill), "--seeds", "0-2", "--scenario", "uncertain",
          "--practice", "2"])
    out = capsys.readouterr().out
    rows = out.split("every practice step over the seeds that ran it:\n", 1)[1].splitlines()
    first = doc["steps"][0]
    assert rows[2].split()[:3] == ["0", "main", f"{first['succeeded']}/3"]
    assert rows[2].split()[3] == f"{first['mean_rms_force_error_n']['x']:.2f}"


def test_every_seed_succeeding_exits_0_and_recordings_go_one_per_seed(tmp_path,
                                                                      capsys) -> None:
    skill = tmp_path / "still.skill"
    skill.write_text("skill still\ntask t\n    hold bolt_hand for 0.2 s\nmain t\n")
    folder = tmp_path / "recs"
    code = main(["sweep", str(skill), "--seeds", "3,1", "--record-dir", str(folder)])
    out = capsys.readouterr().out
    assert code == 0 and "success: 2 of 2 seeds (100%)" in out
    assert sorted(p.name for p in folder.iterdir()) == ["still-seed1.rrd", "still-seed3.rrd"]
    for seed in (1, 3):
        rec = load_recording(folder / f"still-seed{seed}.rrd")
        assert rec.params["seed"] == seed and rec.summary["success"] is True


def test_seed_lists() -> None:
    assert seed_list("0-3,9") == [0, 1, 2, 3, 9]
    assert seed_list("5") == [5]
    assert seed_list("2,0-2") == [2, 0, 1]  # in the order given, each once
    assert seed_list("0-999,5,0-999") == list(range(1000))  # 1000 seeds, some given twice


@pytest.mark.parametrize("seeds", ["3-1", "a", "0-5000", "-1", "1,,2"])
def test_bad_seed_lists_are_usage_errors(seeds, offset_skill, capsys) -> None:
    assert main(["sweep", str(offset_skill), "--seeds", seeds]) == 2
    err = capsys.readouterr().err
    assert "--seeds" in err and "Traceback" not in err


def test_jobs_run_the_same_seeds_in_parallel(swept, offset_skill) -> None:
    """--jobs 2: each seed in a spawned worker process of its own; the same runs as one at a
    time (the workers compile the skill again)."""
    code, doc = cli_json(["sweep", str(offset_skill), "--seeds", "0-2", "--scenario",
                          "uncertain", "--jobs", "2", "--json"])
    assert code == swept[0]
    assert [r["seed"] for r in doc["runs"]] == [0, 1, 2]
    for ours, theirs in zip(doc["runs"], swept[1]["runs"], strict=True):
        assert ours["practice"] == theirs["practice"]
        assert ours["success"] == theirs["success"]
    assert doc["succeeded"] == swept[1]["succeeded"]


def test_ctrl_c_stops_the_workers_runs_and_prints_what_ran(tmp_path) -> None:
    """A SIGINT to the sweep (workers ignore the terminal's own): the runs under way close out
    at their next cycle, the seeds not started are dropped, exit 130."""
    import signal
    import subprocess
    import sys
    import time

    skill = tmp_path / "long.skill"
    skill.write_text("skill long\ntask t\n    hold bolt_hand for 60 s\nmain t\n")
    recs = tmp_path / "recs"
    proc = subprocess.Popen([sys.executable, "-m", "skilllang.cli", "sweep", str(skill),
                             "--seeds", "0-5", "--jobs", "2", "--record-dir", str(recs)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_signals)
    try:
        def under_way() -> bool:  # a worker's recorder is open: its run is under way
            return any(p.stat().st_size > 0 for p in recs.glob("*.rrd"))

        # generous: on a loaded machine a nice'd sweep and its two spawned workers take tens
        # of seconds to start; the 60 s this was ran out silently, sending the SIGINT at
        # whatever point the sweep had reached (no fixed sleep either: that a run is under
        # way is what counts)
        deadline = time.monotonic() + 300.0
        while not under_way() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert under_way(), f"no seed's run got under way: {proc.poll()}"
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "skilllang sweep:" in err
    stopped = [line for line in out.splitlines() if " stopped: " in line]
    assert stopped and all("interrupted (Ctrl-C or a termination signal)" in s
                           for s in stopped)
    rows = [line for line in out.splitlines() if line[:6].strip().isdigit()]
    assert 1 <= len(rows) <= 2  # the two workers' seeds: none more was started
    from skilllang.record import load_recording

    for seed in (int(r.split()[0]) for r in rows):  # each stopped run's recording is whole
        rec = load_recording(recs / f"long-seed{seed}.rrd")
        assert rec.salvaged is None and "abort" in [e.label for e in rec.events()]


@pytest.mark.parametrize("jobs", ["0", "-2", "two", "100"])
def test_bad_job_counts_are_usage_errors(jobs, offset_skill, capsys) -> None:
    assert main(["sweep", str(offset_skill), "--jobs", jobs]) == 2
    err = capsys.readouterr().err
    assert "--jobs" in err and "Traceback" not in err


def test_set_reaches_every_seed_of_a_sweep(tmp_path) -> None:
    skill = tmp_path / "still.skill"
    skill.write_text("skill still\ntask t\n    hold bolt_hand for 0.2 s\nmain t\n")
    code, doc = cli_json(["sweep", str(skill), "--seeds", "0,1", "--set", "sensor_noise_n=0.1",
                          "--json"])
    assert code == 0 and doc["scenario"] == "default+sensor_noise_n=0.1"
    assert [r["scenario"] for r in doc["runs"]] == ["default+sensor_noise_n=0.1"] * 2


def test_a_seeds_error_stops_the_other_workers_runs_under_way(tmp_path) -> None:
    """A worker's error (here: the skill changed) ends the sweep; the pool then waits for the
    runs under way, which must be told to close out, not left to run to their end."""
    from skilllang.cell import named_scenario
    from skilllang.cli.run_commands import CommandError
    from skilllang.cli.sweep_commands import SeedJob, run_parallel
    from skilllang.compile import compile_file

    skill = tmp_path / "long.skill"
    skill.write_text("skill long\ntask t\n    hold bolt_hand for 60 s\nmain t\n")
    source_hash = compile_file(skill).source_hash
    scenario = named_scenario("default")
    rrd = tmp_path / "long-seed1.rrd"
    jobs = [SeedJob(str(skill), scenario, 1, None, 0, None, {"source_hash": "another"}),
            SeedJob(str(skill), scenario, 1, None, 1, str(rrd), {"source_hash": source_hash})]
    with pytest.raises(CommandError, match="changed during the sweep: seed 0 not run"):
        run_parallel(jobs, 2, lambda: False, tty=False)
    summary = load_recording(rrd).summary
    assert summary is not None and summary["interrupted"] is True  # not its whole 60 s


@pytest.mark.parametrize("edit", ["skill offset\ntask t\n    hold bolt_hand for x s\nmain t\n",
                                  None], ids=["errors", "removed"])
def test_a_skill_edited_into_errors_or_removed_mid_sweep_is_named_by_the_worker(edit,
                                                                              tmp_path) -> None:
    """What a worker raises goes back to the parent pickled: the compiler's errors cannot be,
    and the pool reported a broken process ('internal error: BrokenProcessPool')."""
    import pickle

    from skilllang.cell import named_scenario
    from skilllang.cli.run_commands import CommandError
    from skilllang.cli.sweep_commands import SeedJob, _run_seed

    skill = tmp_path / "offset.skill"
    if edit is not None:
        skill.write_text(edit)
    job = SeedJob(str(skill), named_scenario("default"), 1, None, 3, None,
                  {"source_hash": "before"})
    with pytest.raises(CommandError) as caught:
        _run_seed(job)
    assert "changed during the sweep: seed 3 not run" in str(caught.value)
    assert str(pickle.loads(pickle.dumps(caught.value))) == str(caught.value)


def test_a_worker_that_dies_is_named_not_an_internal_error(tmp_path) -> None:
    """The OOM killer or a `kill -9` of a worker breaks the pool: one plain message, not
    'internal error: BrokenProcessPool' and a hint to set SKILLLANG_DEBUG."""
    import multiprocessing
    import os
    import signal

    from skilllang.cell import named_scenario
    from skilllang.cli.run_commands import CommandError
    from skilllang.cli.sweep_commands import SeedJob, run_parallel
    from skilllang.compile import compile_file

    skill = tmp_path / "long.skill"
    skill.write_text("skill long\ntask t\n    hold bolt_hand for 60 s\nmain t\n")
    params = {"source_hash": compile_file(skill).source_hash}
    jobs = [SeedJob(str(skill), named_scenario("default"), 1, None, s, None, params)
            for s in (0, 1)]
    killed: list[int] = []

    def kill_a_worker() -> bool:
        workers = multiprocessing.active_children()  # the pool's spawned processes
        if not killed and workers:
            killed.append(workers[0].pid)
            os.kill(workers[0].pid, signal.SIGKILL)
        return False

    with pytest.raises(CommandError, match=r"a worker process died \(killed, or out of "
                                           r"memory\?\).*the sweep stopped"):
        run_parallel(jobs, 2, kill_a_worker, tty=False)
    assert killed


def test_parallel_seeds_start_from_the_load_file_as_it_was_read_before_the_sweep(
        tmp_path, monkeypatch) -> None:
    """The workers got the --load path and read it again when their seed began: a vertex
    file replaced or removed meanwhile (another run's --save) started later seeds elsewhere,
    or failed them."""
    from skilllang.cli import sweep_commands
    from skilllang.compile import compile_file
    from skilllang.fuzzy import save_vertices
    from skilllang.runtime import practice_plan
    from skilllang.runtime.plan import progress_record

    skill = tmp_path / "still.skill"
    skill.write_text(TINY.replace("hold bolt_hand for 0.2 s", "hold bolt_hand for 0.1 s"))
    program = compile_file(skill)
    saved = tmp_path / "v.json"
    # saved after one step: the workers continue from it too (its history goes with the job)
    done = [(practice_plan(program, 1)[0], {"bolt_hand.z": 1.0})]
    save_vertices(saved, program.source_hash,
                  {n: s.controller.vertices for n, s in program.controllers.items()},
                  progress=progress_record(program, done))
    started = sweep_commands.run_parallel

    def remove_then_run(*args, **kwargs):
        saved.unlink()  # after the sweep has read and checked it
        return started(*args, **kwargs)

    monkeypatch.setattr(sweep_commands, "run_parallel", remove_then_run)
    code, doc = cli_json(["sweep", str(skill), "--seeds", "0,1", "--jobs", "2", "--practice",
                          "1", "--load", str(saved), "--json"])
    assert code == 0 and doc["succeeded"] == 2
    assert [r["practice"][0]["success"] for r in doc["runs"]] == [True, True]
    assert [(r["resumed_after"], r["practice"][0]["index"]) for r in doc["runs"]] == [(1, 1)] * 2
