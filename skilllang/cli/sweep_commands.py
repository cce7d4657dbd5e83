"""The command that runs a skill over several seeds and reports its success rate: sweep."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from skilllang.cli.run_commands import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    MAX_SEED,
    CommandError,
    add_load_options,
    add_scenario_options,
    check_load_options,
    check_outputs,
    execute,
    guarded,
    load_program,
    load_scene,
    path_arg,
    plain_number,
    positive_int,
    scenario_file,
    start_vertices,
    whole_number,
    writable_file,
)

MAX_SEEDS = 1000  # a sweep is a list of whole runs: a typo such as 0-99999 is refused
MAX_JOBS = 64


def seed_list(text: str) -> list[int]:
    """`0-7`, `0,3,5` or a mix (`0-3,9`): the seeds in the order given, each once."""
    seeds: list[int] = []
    seen: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        lo, dash, hi = part.partition("-")
        try:
            a = plain_number(lo, int)
            b = plain_number(hi, int) if dash else a
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected seeds such as 0-7 or 0,3,5, got {text!r}") from None
        if not (0 <= a <= MAX_SEED and 0 <= b <= MAX_SEED):
            raise argparse.ArgumentTypeError(f"seeds are 0 to {MAX_SEED}, got {part!r}")
        if b < a:
            raise argparse.ArgumentTypeError(f"a range goes upwards: {part!r}")
        if b - a + 1 > MAX_SEEDS:  # before the range is made: 0-99999999999 makes nothing
            raise argparse.ArgumentTypeError(f"at most {MAX_SEEDS} seeds in one sweep")
        seeds += [s for s in range(a, b + 1) if s not in seen]
        seen.update(range(a, b + 1))
        if len(seeds) > MAX_SEEDS:  # seeds given twice count once
            raise argparse.ArgumentTypeError(f"at most {MAX_SEEDS} seeds in one sweep")
    return seeds


def job_count(text: str) -> int:
    return whole_number(text, 1, MAX_JOBS)


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's subcommands; each sets `func(args) -> exit code`."""
    sw = sub.add_parser(
        "sweep",
        help="run a skill once per seed and report its success rate",
        description="Run SKILL as `skilllang run` does, once for each seed (each run learns "
        "from the skill's own vertices on a fresh cell, or goes on from --load's saved run as "
        "`run --load` does), and print one row per "
        "seed with its last practice step's figures, then the success rate. Exit 0 if every "
        "seed succeeded, 1 if any failed.",
    )
    sw.add_argument("skill", type=path_arg, metavar="SKILL", help="the .skill file")
    sw.add_argument("--seeds", type=seed_list, default=seed_list("0-4"), metavar="SEEDS",
                    help="seeds such as 0-7, 0,3,5 or 0-3,9 (default 0-4)")
    add_scenario_options(sw)
    sw.add_argument("--practice", type=positive_int, metavar="N",
                    help="the first N practice steps per seed, as run takes them (default: "
                    "the curriculum, then the main task once; after --load, the N steps "
                    "that follow the saved ones)")
    add_load_options(sw, "every seed continues this saved run: from its vertices, with its "
                     "practice plan and learning rates where it stopped")
    sw.add_argument("--jobs", type=job_count, default=1, metavar="N",
                    help="run N seeds at a time, each in a process of its own (default 1; "
                    "the results are the same)")
    sw.add_argument("--record-dir", type=path_arg, metavar="DIR",
                    help="write each seed's recording to DIR/<skill>-seed<S>.rrd (default: "
                    "no recordings)")
    sw.add_argument("--json", action="store_true",
                    help="print the seeds' summaries as one JSON object")
    sw.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    return guarded("sweep", _sweep, args)


def recording_for(args: argparse.Namespace, seed: int) -> Path | None:
    if args.record_dir is None:
        return None
    return args.record_dir / f"{args.skill.stem}-seed{seed}.rrd"


def _sweep(args: argparse.Namespace) -> int:
    from skilllang.runtime import fuzzy_laws, step_summaries

    check_load_options(args)
    special = args.skill.exists() and not (args.skill.is_file() or args.skill.is_dir())
    if args.jobs > 1 and len(args.seeds) > 1 and special:
        # each worker compiles the skill from its path again (a Program does not pickle): a
        # pipe such as bash's <(...) has nothing left to read, and every seed would fail
        raise CommandError(f"--jobs {args.jobs}: each worker reads {args.skill} again, and it "
                           "is not a regular file (a pipe?): give a file, or --jobs 1",
                           EXIT_USAGE)
    program = load_program(args.skill)
    scenario = load_scene(args.scenario, program, args.settings)
    vertices, history = start_vertices(args.load, program, args.vertices_only)
    if args.record_dir is not None:
        if args.record_dir.exists() and not args.record_dir.is_dir():
            raise CommandError(f"--record-dir {args.record_dir} is not a directory",
                               EXIT_USAGE)
        for seed in args.seeds:  # all checked before the first run
            path = recording_for(args, seed)
            check_outputs(args.skill, path, scenario=scenario_file(args.scenario))
            writable_file(path, "--record-dir", "run.rrd")
    tty = sys.stderr.isatty() and not args.json
    jobs = [SeedJob(str(args.skill), scenario, args.practice, vertices, seed,
                    None if (path := recording_for(args, seed)) is None else str(path),
                    {"skill": str(args.skill), "skill_name": program.name,
                     "source_hash": program.source_hash,
                     "scenario": scenario.name, "seed": seed, "practice": args.practice,
                     "controller": "fuzzy", "load": str(args.load) if args.load else None,
                     "sweep": args.seeds}, history)
            for seed in args.seeds]
    if args.jobs > 1 and len(jobs) > 1:
        results = run_parallel(jobs, min(args.jobs, len(jobs)), args.stop_requested, tty)
    else:
        results = []
        for i, job in enumerate(jobs):
            result = execute(program, scenario, practice=job.practice, seed=job.seed,
                             gui=False, record=job.record_path,
                             laws=fuzzy_laws(program, job.vertices), kind="fuzzy",
                             show_progress=tty, run_params=job.params,
                             stop_requested=args.stop_requested,
                             progress_prefix=f"seed {job.seed} ({i + 1}/{len(jobs)}): ",
                             history=job.history)
            results.append(result)
            if result.interrupted:
                break
    stopped = len(results) < len(jobs) or any(r.interrupted for r in results)
    done = [r for r in results if not r.interrupted]
    succeeded = sum(r.success for r in done)
    if args.json:
        print(json.dumps({
            "skill": str(args.skill), "scenario": scenario.name, "seeds": args.seeds,
            "success": bool(done) and succeeded == len(args.seeds),
            "succeeded": succeeded, "completed": len(done),
            "success_rate": succeeded / len(done) if done else None,
            "interrupted": stopped,
            "runs": [r.to_dict() for r in results],
            "steps": step_summaries(results),
            "warnings": program.warnings.headlines(),
        }))
    else:
        print(sweep_table(program.name, scenario.name, results))
    if stopped:
        cut = [r for r in results if r.interrupted]
        what = (f"seed {cut[-1].seed}, {cut[-1].cause}" if cut else "interrupted")
        print(f"skilllang sweep: {what} ({len(done)} of {len(jobs)} seeds completed)",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK if succeeded == len(args.seeds) else EXIT_FAILED


@dataclass(frozen=True)
class SeedJob:
    """One seed's run, as plain data a worker process can take (a Program cannot be pickled:
    the worker compiles the skill again, which gives the same program). The `--load`
    vertices and progress go as they were read before the first seed: the file may change
    meanwhile."""

    skill: str
    scenario: Any  # a skilllang.cell.Scenario
    practice: int | None
    vertices: dict[str, Any] | None  # controller -> its starting vertices (numpy arrays)
    seed: int
    record: str | None
    params: dict[str, object]
    history: tuple[Any, ...] = ()  # the loaded run's completed steps (plan.restore_history)

    @property
    def record_path(self) -> Path | None:
        return None if self.record is None else Path(self.record)


_STOP: Any = None  # a worker's multiprocessing.Event: the parent sets it on Ctrl-C or SIGTERM


def _worker_init(stop: Any) -> None:
    """In each worker: stop when the parent says so, not on the terminal's Ctrl-C (which
    reaches the whole process group): the parent closes the sweep out."""
    global _STOP
    _STOP = stop
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _run_seed(job: SeedJob) -> Any:
    """A worker's run of one seed: `run --seed` on a fresh cell."""
    from skilllang.compile import compile_file
    from skilllang.runtime import fuzzy_laws
    from skilllang.syntax.diagnostics import SkillErrors

    try:
        program = compile_file(Path(job.skill))
    except (SkillErrors, OSError, UnicodeDecodeError):
        # it compiled before the sweep, so it was edited (or removed) since; and SkillErrors
        # cannot be pickled back to the parent: the pool would report a broken worker
        program = None
    if program is None or program.source_hash != job.params["source_hash"]:
        raise CommandError(f"{job.skill} changed during the sweep: seed {job.seed} not run")
    return execute(program, job.scenario, practice=job.practice, seed=job.seed, gui=False,
                   record=job.record_path,
                   laws=fuzzy_laws(program, job.vertices), kind="fuzzy", show_progress=False,
                   run_params=job.params, stop_requested=_STOP.is_set, history=job.history)


def run_parallel(jobs: list[SeedJob], workers: int, stop_requested: Any,
                 tty: bool) -> list[Any]:
    """The jobs' results in their order, `workers` at a time in spawned processes (PyBullet
    is not forked). A stop ends the runs under way at their next cycle (each closes out as a
    Ctrl-C does) and drops the seeds not started."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    stop = ctx.Event()
    results: dict[int, Any] = {}
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                             initargs=(stop,)) as pool:
        # one seed per idle worker: the pool would queue more ahead, which a stop then starts
        waiting = list(range(len(jobs)))
        futures: dict[Any, int] = {}
        try:
            while waiting or futures:
                while waiting and len(futures) < workers and not stop.is_set():
                    i = waiting.pop(0)
                    futures[pool.submit(_run_seed, jobs[i])] = i
                if not futures:
                    break  # stopped: the seeds left never start
                finished, _ = wait(futures, timeout=0.2, return_when=FIRST_COMPLETED)
                for f in finished:
                    i = futures.pop(f)
                    try:
                        results[i] = f.result()
                    except BrokenProcessPool:  # not the seed's doing: the OOM killer, a kill
                        raise CommandError(
                            f"a worker process died (killed, or out of memory?) while seed "
                            f"{jobs[i].seed} or another under way ran; the sweep stopped "
                            f"({len(results)} of {len(jobs)} seeds done)") from None
                if stop_requested() and not stop.is_set():
                    stop.set()
                if tty:
                    sys.stderr.write(f"\rsweep: {len(results)}/{len(jobs)} seeds done, "
                                     f"{workers} at a time ")
                    sys.stderr.flush()
        except BaseException:
            # a seed's error, a second Ctrl-C: the pool's exit waits for the runs under way,
            # so they are told to close out at their next cycle, not left to run to their end
            stop.set()
            raise
    if tty:
        sys.stderr.write("\r" + " " * 50 + "\r")
    return [results[i] for i in sorted(results)]


def _fmt3(values: dict[str, float]) -> str:
    return " ".join(f"{values[a]:6.2f}" for a in "xyz")


def sweep_table(skill: str, scenario: str, results: list[Any]) -> str:
    """One row per seed (its last practice step), the causes of failures, every practice step
    over the seeds (with more than one), the success rate."""
    from skilllang.runtime import step_summaries

    head = (f"{'seed':>6} {'ok':<3} {'steps':>5} {'sim s':>7} {'regr':>4}  "
            f"{'RMS err x/y/z N':^20}  {'peak err x/y/z N':^20}")
    lines = [f"{skill} on {scenario}, {len(results)} seed{'' if len(results) == 1 else 's'}: "
             "each run learns anew; the figures are its last practice step's", head.rstrip(),
             "-" * len(head)]
    for r in results:
        steps = r.practice
        ok = sum(p.success for p in steps)
        if not steps:
            lines.append(f"{r.seed:>6} {'NO':<3} {'0/0':>5}")
            continue
        last = steps[-1].to_dict()
        lines.append(
            f"{r.seed:>6} {'yes' if r.success else 'NO':<3} {f'{ok}/{len(steps)}':>5} "
            f"{last['sim_time_s']:7.2f} {last['regrasps']:>4}  "
            f"{_fmt3(last['rms_force_error_n'])}  {_fmt3(last['peak_force_error_n'])}")
    for r in results:
        if r.cause:
            lines.append(f"seed {r.seed} {'stopped' if r.interrupted else 'failed'}: {r.cause}")
    steps = step_summaries(results)
    if len(steps) > 1:
        head = (f"{'step':>4} {'stage':<18} {'ok':>5}  {'mean RMS err x/y/z N':^20}  "
                f"{'worst RMS err x/y/z N':^20}")
        lines += ["every practice step over the seeds that ran it:", head.rstrip(),
                  "-" * len(head)]
        for st in steps:
            ok = f"{st['succeeded']}/{st['seeds']}"
            lines.append(f"{st['index']:>4} {st['stage']:<18} {ok:>5}  "
                         f"{_fmt3(st['mean_rms_force_error_n'])}  "
                         f"{_fmt3(st['worst_rms_force_error_n'])}")
    done = [r for r in results if not r.interrupted]
    succeeded = sum(r.success for r in done)
    if done:
        lines.append(f"success: {succeeded} of {len(done)} seeds "
                     f"({100.0 * succeeded / len(done):.0f}%)")
        good = [r.practice[-1].to_dict()["rms_force_error_n"] for r in done if r.success]
        if good:
            worst = {a: max(g[a] for g in good) for a in "xyz"}
            mean = {a: sum(g[a] for g in good) / len(good) for a in "xyz"}
            lines.append("RMS err x/y/z over the successful seeds' last steps: mean "
                         f"{'/'.join(f'{mean[a]:.2f}' for a in 'xyz')} N, worst "
                         f"{'/'.join(f'{worst[a]:.2f}' for a in 'xyz')} N")
    return "\n".join(lines)
