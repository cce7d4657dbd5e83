"""Commands that run skills on the simulated cell: run, compare."""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import datetime as dt
import json
import os
import re
import shutil
import signal
import stat
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any, TypeVar

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
DEFAULT_TRIALS = 8  # compare's PID search budget
EXIT_INTERRUPTED = 130  # 128 + SIGINT, what shells report for a Ctrl-C
EXIT_TERMINATED = 143  # 128 + SIGTERM
N = TypeVar("N", int, float)


class CommandError(Exception):
    """A user-facing failure: printed as one message, with its exit code."""

    def __init__(self, message: str, code: int = EXIT_FAILED, prefixed: bool = True) -> None:
        super().__init__(message)
        self.code = code
        self.prefixed = prefixed  # compiler diagnostics start with `file:line:col:` themselves


MAX_PRACTICE = 10_000  # practice steps: far more than any curriculum, and the plan is a list
MAX_SEED = 2**63 - 1  # numpy's seeding takes any non-negative integer; keep it printable


def plain_number(text: str, kind: type[N]) -> N:
    """`int(text)` or `float(text)`, but without Python's digit separator: `1_0` is not 10."""
    if "_" in text:
        raise ValueError(f"not a number: {text!r}")
    return kind(text)


def whole_number(text: str, lo: int, hi: int) -> int:
    try:
        value = plain_number(text, int)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f"must be between {lo} and {hi}, got {value}")
    return value


def positive_int(text: str) -> int:
    return whole_number(text, 1, MAX_PRACTICE)


def seed_int(text: str) -> int:
    return whole_number(text, 0, MAX_SEED)


def name_arg(text: str) -> str:
    """A file's (or a scenario's) name: not empty. Path('') is '.', so `check ""` checked
    every skill below the current directory and `--record ""` named it a directory; and
    `--scenario ""` ran the skill's own scene. An unset shell variable gives one."""
    if not text:
        raise argparse.ArgumentTypeError("an empty name (an unset shell variable?)")
    return text


def path_arg(text: str) -> Path:
    return Path(name_arg(text))


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's subcommands; each sets `func(args) -> exit code`."""
    run = sub.add_parser(
        "run",
        help="run a skill on the simulated two-arm cell, learning over practice steps",
        description="Run SKILL on the simulated cell. By default: the skill's curriculum, then "
        "its main task once, on the scenario the skill names (else 'default'), writing a Rerun "
        "recording to runs/<skill>-<time>.rrd.",
    )
    run.add_argument("skill", type=path_arg, metavar="SKILL", help="the .skill file")
    run.add_argument("--practice", type=positive_int, metavar="N",
                     help="run the first N practice steps: the curriculum's steps in order, "
                     "then the main task again and again (default: the whole curriculum, then "
                     "the main task once; with a curriculum, --practice 1 runs its first "
                     "step only); after --load, the N steps that follow the saved ones "
                     "(default: the rest of the plan, or the main task once more)")
    run.add_argument("--seed", type=seed_int, default=0,
                     help="seed of the scenario's draws, 0 or more (default 0)")
    add_scenario_options(run)
    run.add_argument("--record", type=path_arg, metavar="PATH.rrd",
                     help="recording path (default runs/<skill>-<time>.rrd)")
    add_load_options(run, "continue a saved run: its vertices, and its practice plan and "
                     "learning rates where it stopped")
    run.add_argument("--save", type=path_arg, metavar="VERTICES",
                     help="save the vertices learned by the completed practice steps")
    run.add_argument("--gui", action="store_true", help="open the PyBullet window")
    run.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    run.set_defaults(func=cmd_run)

    cmp = sub.add_parser(
        "compare",
        help="run a skill and a PID or no-force-control baseline on the same scenario",
        description="Run SKILL as `skilllang run` does (no recording unless --record), then the "
        "same main task with a PID force loop per controller (gains tuned automatically in "
        "--trials trials, each a run of the main task on the same scenario and seed) or with no "
        "force control, and print both summaries.",
    )
    cmp.add_argument("skill", type=path_arg, metavar="SKILL", help="the .skill file")
    cmp.add_argument("--baseline", choices=("pid", "none"), default="pid",
                     help="pid: a tuned PID force loop per controller; none: no force control "
                     "(default pid)")
    cmp.add_argument("--practice", type=positive_int, metavar="N",
                     help="the first N practice steps of the skill's run, as run takes them "
                     "(default: the curriculum, then the main task once); the baseline runs "
                     "the main task once")
    cmp.add_argument("--seed", type=seed_int, default=0,
                     help="seed of the scenario's draws, 0 or more (default 0)")
    add_scenario_options(cmp)
    cmp.add_argument("--trials", type=positive_int, default=None, metavar="N",
                     help="trial budget of the PID gain search (default 8; --baseline pid "
                     "only)")
    cmp.add_argument("--record", type=path_arg, metavar="PATH.rrd",
                     help="record the skill's run here")
    cmp.add_argument("--json", action="store_true",
                     help="print both summaries as one JSON object")
    cmp.set_defaults(func=cmd_compare)


# -- shared steps ---------------------------------------------------------------------------


def _err(prog: str, message: str) -> None:
    print(f"skilllang {prog}: {message}", file=sys.stderr)


def load_program(path: Path) -> Any:
    """Compile the skill, printing its warnings on stderr (once, before anything runs), or
    raise CommandError with the compiler's diagnostics."""
    from skilllang.compile import compile_file
    from skilllang.syntax.diagnostics import SkillErrors

    if str(path) == "-":  # else `-:1:1: cannot read the file`, as if a file '-' were meant
        raise CommandError("- (standard input) cannot be run: give the skill's file (check, "
                           "show and fmt read standard input)", EXIT_USAGE)
    try:  # a missing or unreadable file, a directory: the compiler's message, as check's
        program = compile_file(path)
    except SkillErrors as exc:
        raise CommandError(exc.render(), prefixed=False) from None
    if program.warnings:
        print(program.warnings.render(), file=sys.stderr)
    return program


def start_vertices(path: Path | None, program: Any, vertices_only: bool = False
                   ) -> tuple[dict[str, Any] | None, tuple[Any, ...]]:
    """The vertices of `--load`, checked against the skill (None without it), and the practice
    steps its run completed (the plan and the rate schedules go on after them), checked
    against the skill's plan: none with `vertices_only`, or when the file records none."""
    from skilllang.fuzzy import VertexFileError, load_vertex_file
    from skilllang.fuzzy.store import OtherSkillError
    from skilllang.runtime.plan import ProgressError, restore_history

    if path is None:
        return None, ()
    shapes = {n: s.controller.vertices.shape for n, s in program.controllers.items()}
    try:
        saved = load_vertex_file(path, program.source_hash, shapes)
    except OtherSkillError as exc:
        hint = ""
        if exported(Path(program.source_path)):
            hint = ("; this skill was written by `skilllang export`, with learned vertices in "
                    "its rules: run it without --load")
        raise CommandError(f"{exc}{hint}") from None
    except VertexFileError as exc:
        raise CommandError(str(exc)) from None
    if vertices_only:
        return saved.vertices, ()
    if saved.progress is None:  # saved before vertex files kept it: as --vertices-only
        print(f"note: {path} does not record how far its practice went (files saved by "
              "earlier versions of skilllang do not): the practice plan and the learning rates "
              "start afresh", file=sys.stderr)
        return saved.vertices, ()
    try:
        history = restore_history(program, saved.progress)
    except ProgressError as exc:
        raise CommandError(f"{path}: corrupt vertex file (its practice progress: {exc})"
                           ) from None
    return saved.vertices, tuple(history)


def add_load_options(parser: argparse.ArgumentParser, load_help: str) -> None:
    """`--load VERTICES` and `--vertices-only` (run, sweep)."""
    parser.add_argument("--load", type=path_arg, metavar="VERTICES", help=load_help)
    parser.add_argument("--vertices-only", action="store_true",
                        help="with --load: take the file's vertices only, and start the "
                        "practice plan (the curriculum's first step) and every learning "
                        "rate afresh, as a skill exported with them would")


def check_load_options(args: argparse.Namespace) -> None:
    if args.vertices_only and args.load is None:
        raise CommandError("--vertices-only says how to use --load's file: it needs --load",
                           EXIT_USAGE)


def exported(skill: Path) -> bool:
    """Whether `skill` begins with the line `skilllang export` writes."""
    try:
        with skill.open(encoding="utf-8-sig") as fh:
            return fh.readline().startswith("# Exported by skilllang from ")
    except (OSError, UnicodeDecodeError):
        return False


def writable_file(path: Path, flag: str, example: str, replaced: bool = False) -> None:
    """Check before a run that `path` can be written (a usage error otherwise, exit 2): not a
    directory, its directory made if missing, and a file can really be created there. A file
    that is `replaced` (a new one renamed over it) must be a regular file if it exists: a rename
    over /dev/null would put a regular file in its place."""
    import tempfile

    if path.is_dir():
        raise CommandError(f"{flag} {path} is a directory; give a file, e.g. "
                           f"{path / example}", EXIT_USAGE)
    if replaced and path.exists() and not path.is_file():
        raise CommandError(f"{flag} {path} is not a regular file: the file is written anew "
                           "and renamed into place, which would replace the device or pipe",
                           EXIT_USAGE)
    blocked = next((d for d in path.parents if d.exists() and not d.is_dir()), None)
    if blocked is not None:
        raise CommandError(f"{flag} {path}: cannot write there: {blocked} is a file, not a "
                           "directory", EXIT_USAGE)
    if path.exists() and stat.S_ISFIFO(path.stat().st_mode):
        # opening a pipe blocks until something reads it, for ever if nothing does (and the
        # deferred signals would not stop that wait: not even `timeout` could); and a check
        # that opened and closed it would end its reader's input before the run began
        raise CommandError(f"{flag} {path} is a pipe; give a file", EXIT_USAGE)
    # a replaced file is made anew beside the one a link names, then renamed over it: that
    # needs its directory writable, however writable an existing file there is
    directory = (path.resolve() if path.is_symlink() else path).parent
    if replaced and path.exists():
        from skilllang.cli.lang_commands import read_only

        if read_only(path):  # as fmt and export -o refuse it
            raise CommandError(f"{flag} {path}: the file is read-only", EXIT_USAGE)
    try:
        if replaced:
            directory.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=directory):
                pass
        elif path.exists():
            with path.open("ab"):
                pass  # an existing file (or /dev/null) is written in place: appending opens it
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=path.parent or Path(".")):
                pass  # creating a file is the only check that holds for root and odd systems
    except OSError as exc:
        where = (f" (the file is written anew in {directory} and renamed into place)"
                 if replaced else "")
        raise CommandError(f"{flag} {path}: cannot write there: {exc.strerror or exc}{where}",
                           EXIT_USAGE) from None


def param_setting(text: str) -> tuple[str, float]:
    """`--set key=value`: a scenario parameter and its number."""
    key, eq, value = text.partition("=")
    if not eq or not key.strip():
        raise argparse.ArgumentTypeError(f"expected key=value, e.g. grasp_tilt_deg=3, got "
                                         f"{text!r}")
    try:
        number = plain_number(value, float)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{key.strip()}: expected a number, got "
                                         f"{value!r}") from None
    return key.strip(), number


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=name_arg, metavar="NAME|FILE",
                        help="scenario name or TOML file")
    add_set_option(parser, "set a parameter of the scenario (repeatable), e.g. "
                   "--set grasp_tilt_deg=3 --set sensor_noise_n=0.2")


def add_set_option(parser: argparse.ArgumentParser, text: str) -> None:
    """`--set KEY=VALUE` (repeatable), parsed into `args.settings`: (key, number) pairs."""
    parser.add_argument("--set", type=param_setting, action="append", default=[],
                        metavar="KEY=VALUE", dest="settings", help=text)


def load_scene(name: str | None, program: Any,
               settings: list[tuple[str, float]] | None = None) -> Any:
    from skilllang.cell import load_scenario, named_scenario, unused_params, with_params
    from skilllang.cli.lang_commands import program_scenario_error

    if name is None:  # the skill's own scenario: a name it got wrong is an error of the file
        wrong = program_scenario_error(program)
        if wrong is not None:
            raise CommandError(wrong.render(), prefixed=False)
    chosen = name or program.scenario or "default"
    try:
        # only `--scenario` may name a file: a file `./grind` must not replace the skill's own
        scenario = load_scenario(chosen) if name else named_scenario(chosen)
    except (KeyError, ValueError, OSError) as exc:
        msg = str(exc.args[0] if exc.args else exc)
        # a message about the file, or about the name it did not find, names it already
        named = msg.startswith((f"{chosen}:", f"{Path(chosen)}:", "unknown scenario ",
                                "scenario file not found: "))
        if not named:  # said once: `scenario 'x.toml': ...`, not also by the name inside it
            msg = f"scenario {chosen!r}: " + re.sub(r"^scenario '[^']*': ", "", msg)
        raise CommandError(msg, EXIT_USAGE) from None
    if name and program.scenario and name != program.scenario:
        # another scene than the skill's own is allowed (a variant of it), but say so
        with contextlib.suppress(KeyError, ValueError, OSError):
            own = named_scenario(program.scenario)
            if own.task != scenario.task:
                print(f"note: scenario {name!r} builds the {scenario.task} scene; the skill's "
                      f"own scenario {program.scenario!r} builds the {own.task} scene",
                      file=sys.stderr)
    try:
        scenario = with_params(scenario, dict(settings or ()))
    except ValueError as exc:  # an unknown name (with a guess) or a value out of range
        raise CommandError(f"--set: {exc}", EXIT_USAGE) from None
    unused = unused_params(scenario)
    if unused:  # legal (one file may serve several scenes), but it changes nothing here
        print(f"note: the {scenario.task} scene does not use "
              f"{', '.join(unused)}: {'it has' if len(unused) == 1 else 'they have'} no effect",
              file=sys.stderr)
    return scenario


@contextlib.contextmanager
def c_output_to(fd: int, streams: tuple[int, ...] = (1,)) -> Any:
    """Send what C code prints on `streams` (file descriptors; default stdout) to `fd`
    meanwhile, keeping stdout for the summary (and `--json` parseable)."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    try:
        saved = [os.dup(s) for s in streams]
    except OSError:
        yield
        return
    try:
        for s in streams:
            os.dup2(fd, s)
        yield
    finally:
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None).fflush(None)  # C stdio buffers a piped stdout
        for s, copy in zip(streams, saved, strict=True):
            os.dup2(copy, s)
            os.close(copy)


def new_cell(gui: bool = False) -> Any:
    """A PyBulletCell. PyBullet's import banner ('pybullet build time: ...') goes nowhere; what
    it prints while connecting (the GUI's messages) goes to stderr."""
    if "skilllang.cell.pybullet_cell" not in sys.modules:
        with open(os.devnull, "w") as devnull, c_output_to(devnull.fileno(), (1, 2)):
            # its PyBullet prints the banner once, on import
            import skilllang.cell.pybullet_cell  # noqa: F401
    with c_output_to(2):
        from skilllang.cell import PyBulletCell

        try:
            return PyBulletCell(gui=gui)
        except RuntimeError as exc:  # no display for --gui: the user's setting, not a bug
            if gui:
                raise CommandError(f"--gui: {exc}", EXIT_USAGE) from None
            raise


def default_recording(skill: Path, folder: Path = Path("runs")) -> Path:
    """runs/<skill>-<time>.rrd, reserved by creating it exclusively: two runs started in the
    same second get -2, -3, ... instead of writing into one file."""
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return folder / f"{skill.stem}-{stamp}.rrd"  # writable_file reports why
    for n in range(1, 1000):
        path = folder / (f"{skill.stem}-{stamp}.rrd" if n == 1 else f"{skill.stem}-{stamp}-{n}.rrd")
        try:
            os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
        except FileExistsError:
            continue
        except OSError:
            return path  # writable_file reports why
        return path
    raise CommandError(f"{folder}: no free recording name for {skill.stem} at {stamp}",
                       EXIT_USAGE)


def scenario_file(scenario: str | None) -> Path | None:
    """The file `--scenario` names, if it names one (not a shipped scenario's name)."""
    if scenario is None:
        return None
    path = Path(scenario)
    return path if path.is_file() else None


def check_outputs(skill: Path, record: Path | None, save: Path | None = None,
                  scenario: Path | None = None) -> None:
    """Outputs must not overwrite the skill, the `--scenario` file or each other, and a
    recording is a .rrd (so that a slip such as `--record my.skill` does not turn a source file
    into a binary recording)."""
    from skilllang.cli.lang_commands import same_file as same

    inputs = [(skill, "the skill file itself")]
    if scenario is not None:  # `--save my.toml --scenario my.toml` would replace the scene
        inputs.append((scenario, "the --scenario file"))
    if record is not None:
        # a directory is writable_file's to report; a device such as /dev/null is a choice
        special = record.exists() and not record.is_file()
        if record.suffix.lower() != ".rrd" and not special:
            raise CommandError(f"--record {record}: a recording's name must end in .rrd",
                               EXIT_USAGE)
        for path, what in inputs:
            if same(record, path):
                raise CommandError(f"--record {record} is {what}", EXIT_USAGE)
    if save is not None:
        for path, what in inputs:
            if same(save, path):
                raise CommandError(f"--save {save} is {what}", EXIT_USAGE)
        if record is not None and same(save, record):
            raise CommandError(f"--save and --record name the same file {save}", EXIT_USAGE)


def stderr_columns() -> int:
    """The width of the terminal stderr writes to (shutil's asks stdout's, which may be a
    file); when it cannot tell, shutil's answer (COLUMNS, stdout's terminal, else 80)."""
    try:
        return os.get_terminal_size(sys.stderr.fileno()).columns or 80
    except (OSError, ValueError, AttributeError):  # not a terminal, no real fd (tests)
        return shutil.get_terminal_size((80, 24)).columns


class ProgressLine:
    """One updating status line on a terminal's stderr (silent elsewhere). It is cut to the
    terminal's width: a longer line wraps, and the next `\r` then goes back to the start of
    its last row only, so every update would leave a row behind."""

    def __init__(self, total: int, enabled: bool, prefix: str = "",
                 columns: int | None = None) -> None:
        self.total = total
        self.enabled = enabled
        self.prefix = prefix  # e.g. sweep's "seed 3 (4/8): "
        self.width = 0
        # one column short of the edge: a character written there wraps some terminals
        self.columns = max(1, (columns or (stderr_columns() if enabled else 80)) - 1)

    def __call__(self, p: Any) -> None:
        if not self.enabled:
            return
        x, y, z = p.force_error
        # step K as the table numbers it (from 0), and how far along the run is
        head = f"{self.prefix}step {p.practice} ({p.practice + 1} of {self.total}) [{p.stage}]"
        text = (f"{head} {p.phase:<14} t = {p.time:6.2f} s  "
                f"F err x/y/z = {x:5.2f}/{y:5.2f}/{z:5.2f} N")
        if len(text) > self.columns:  # the padding goes first, then the end is cut
            text = (f"{head} {p.phase} t = {p.time:.2f} s  F err {x:.2f}/{y:.2f}/{z:.2f} N"
                    )[:self.columns]
        self.width = max(self.width, len(text))
        sys.stderr.write("\r" + text.ljust(self.width))
        sys.stderr.flush()

    def done(self) -> None:
        if self.enabled and self.width:
            sys.stderr.write("\r" + " " * self.width + "\r")
            sys.stderr.flush()


def execute(program: Any, scenario: Any, *, practice: int | None, seed: int, gui: bool,
            record: Path | None, laws: Any, kind: str, show_progress: bool,
            run_params: dict[str, object], stop_requested: Any = None,
            progress_prefix: str = "", after: Callable[[Any], None] | None = None,
            history: tuple[Any, ...] = ()) -> Any:
    """Run the practice plan on a fresh PyBullet cell; the recording is closed in any case.
    `history`: the steps a loaded run completed, which the plan continues after.
    `after(result)` runs before the recording gets the run's summary (`--save`: the summary
    then says where the vertices went)."""
    from skilllang.runtime import RunOptions, practice_plan, run_program

    options = RunOptions(practice=practice, seed=seed, stop_requested=stop_requested,
                         history=history)
    total = len(practice_plan(program, practice, history))
    progress = ProgressLine(total, show_progress, progress_prefix)
    recorder = None
    cell = new_cell(gui)
    try:
        if record is not None:
            from skilllang.record import Recorder

            try:
                recorder = Recorder(record, run_params, arms=tuple(cell.arms),
                                    eye=cell.view_point(),
                                    surfaces=len(program.controllers))
            except (OSError, ValueError) as exc:
                msg = str(exc)
                if not msg.startswith("cannot write the recording"):
                    msg = f"cannot write the recording {record}: {msg}"
                raise CommandError(msg) from None
        from skilllang.runtime import RunInterrupted

        try:
            result = run_program(program, cell, scenario, options, laws, recorder, progress, kind)
        except RunInterrupted as stop:
            result = stop.result  # closed out: summary, recording and completed vertices kept
        result.recording = str(record) if record is not None else None
        if after is not None:
            after(result)
        if recorder is not None:
            recorder.log_summary(result.to_dict())
        return result
    finally:
        progress.done()
        if recorder is not None:
            recorder.close()
        cell.close()


@contextlib.contextmanager
def deferred_interrupts(received: list[int]) -> Any:
    """Ctrl-C and SIGTERM (kill, a CI's cancel, `timeout`) during a run or compare only note
    the signal in `received`; the interpreter polls it at the start of each control cycle and
    closes the practice step out there, so that no state (the recording's column buffers, a
    vertex update) is left half-written. A second signal stops at once."""
    def handler(signum: int, frame: Any) -> None:
        received.append(signum)
        if len(received) > 1:
            raise KeyboardInterrupt

    installed = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            # an ignored signal stays ignored, as Python itself leaves an inherited SIG_IGN of
            # SIGINT: a shell script's `skilllang run ... &` must not stop at the Ctrl-C meant
            # for the script's foreground job
            if signal.getsignal(sig) is not signal.SIG_IGN:
                installed[sig] = signal.signal(sig, handler)
    except (ValueError, OSError):  # not the main thread: leave the defaults
        for sig, previous in installed.items():
            signal.signal(sig, previous)
        yield
        return
    try:
        yield
    finally:  # None: a handler installed from C, which Python cannot put back; use the default
        for sig, previous in installed.items():
            signal.signal(sig, previous if previous is not None else signal.SIG_DFL)


def guarded(prog: str, fn: Any, args: argparse.Namespace) -> int:
    """Run a command body; user errors print one message, never a traceback. A SIGTERM
    exits 143 (128 + 15) after the same close-out as a Ctrl-C (130)."""
    received: list[int] = []
    args.stop_requested = lambda: bool(received)
    with deferred_interrupts(received):
        code = run_guarded(prog, fn, args)  # a signal after the last cycle changes nothing
    if code == EXIT_INTERRUPTED and received and received[0] == signal.SIGTERM:
        return EXIT_TERMINATED
    return code


def run_guarded(prog: str, fn: Any, args: argparse.Namespace) -> int:
    try:
        return int(fn(args))
    except CommandError as exc:
        if exc.prefixed:
            _err(prog, str(exc))
        else:
            print(str(exc), file=sys.stderr)
        return exc.code
    except KeyboardInterrupt:
        _err(prog, "interrupted")
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # stdout's reader went away: not an internal error (cli.main)
        raise
    except Exception as exc:  # noqa: BLE001 - the promise is: no traceback for users
        if os.environ.get("SKILLLANG_DEBUG"):
            raise
        _err(prog, f"internal error: {type(exc).__name__}: {exc} "
                   "(set SKILLLANG_DEBUG=1 for the traceback)")
        return EXIT_FAILED


# -- run ------------------------------------------------------------------------------------


def cmd_run(args: argparse.Namespace) -> int:
    return guarded("run", _run, args)


def _run(args: argparse.Namespace) -> int:
    from skilllang.fuzzy import save_vertices
    from skilllang.runtime import fuzzy_laws, summary_table
    from skilllang.runtime.plan import progress_record

    check_load_options(args)
    program = load_program(args.skill)
    scenario = load_scene(args.scenario, program, args.settings)
    vertices, history = start_vertices(args.load, program, args.vertices_only)
    check_outputs(args.skill, args.record, args.save, scenario_file(args.scenario))
    if args.save is not None:
        # checked before the run, so that a long practice run does not end in a lost save
        writable_file(args.save, "--save", "vertices.json", replaced=True)
    record = args.record or default_recording(args.skill)
    params = {
        "skill": str(args.skill), "skill_name": program.name, "source_hash": program.source_hash,
        "scenario": scenario.name, "seed": args.seed, "practice": args.practice,
        "controller": "fuzzy", "load": str(args.load) if args.load else None,
    }
    save_errors: list[str] = []

    def save(result: Any) -> None:
        if args.save is None:
            return
        if result.completed_vertices is None:  # {}: a skill without controllers
            result.notes.append("no practice step completed: vertices not saved")
            return
        existed = args.save.exists()
        try:  # save_vertices follows a symlink and refuses a device or a pipe
            save_vertices(args.save, program.source_hash, result.completed_vertices,
                          meta={"skill": str(args.skill),
                                "practice_steps": len(result.completed_steps),
                                "scenario": scenario.name, "seed": args.seed},
                          progress=progress_record(program, result.completed_steps))
            result.vertices_saved = str(args.save)
        except (OSError, ValueError) as exc:  # e.g. a full disk: the summary still shows
            # the OSError's own text names the temp file, which is gone again
            reason = (exc.strerror or str(exc)) if isinstance(exc, OSError) else str(exc)
            kept = "; the vertex file there is left as it was" if existed else ""
            save_errors.append(f"cannot save the vertices to {args.save}: {reason}{kept}")
            result.notes.append(save_errors[-1])

    try:
        # the default name was not the user's: do not blame a --record they never gave
        writable_file(record, "--record" if args.record else "the default recording", "run.rrd")
        result = execute(program, scenario, practice=args.practice, seed=args.seed,
                         gui=args.gui, record=record, laws=fuzzy_laws(program, vertices),
                         kind="fuzzy", show_progress=sys.stderr.isatty() and not args.json,
                         run_params=params, stop_requested=args.stop_requested, after=save,
                         history=history)
    finally:
        if args.record is None:  # the default name was reserved: drop it if nothing came
            with contextlib.suppress(OSError):
                if record.stat().st_size == 0:
                    record.unlink()
    save_error = save_errors[0] if save_errors else None
    if args.json:
        print(json.dumps({**result.to_dict(), "warnings": program.warnings.headlines()}))
    else:
        print(summary_table(result))
        print(f"recording: {result.recording}")
        if result.vertices_saved:
            print(f"vertices saved: {result.vertices_saved}")
        for note in result.notes:
            print(f"note: {note}")
    if result.interrupted:
        last = result.practice[-1]
        _err("run", f"practice step {last.index} ({last.stage}), {last.cause}")
        return EXIT_INTERRUPTED
    if save_error is not None:
        _err("run", save_error)
        return EXIT_FAILED
    if not result.success:
        _err("run", f"failed: {result.cause}")
        return EXIT_FAILED
    return EXIT_OK


# -- compare --------------------------------------------------------------------------------


def cmd_compare(args: argparse.Namespace) -> int:
    return guarded("compare", _compare, args)


def _compare(args: argparse.Namespace) -> int:
    if args.trials is not None and args.baseline != "pid":
        # it used to be taken without a word: nothing is tuned for `none`
        raise CommandError("--trials is the PID search's budget: it needs --baseline pid",
                           EXIT_USAGE)
    if args.trials is None:
        args.trials = DEFAULT_TRIALS
    program = load_program(args.skill)
    scenario = load_scene(args.scenario, program, args.settings)
    check_outputs(args.skill, args.record, scenario=scenario_file(args.scenario))
    if args.record is not None:
        writable_file(args.record, "--record", "run.rrd")

    from skilllang.runtime import fuzzy_laws, summary_table
    from skilllang.runtime.summary import side_by_side
    tty = sys.stderr.isatty() and not args.json
    common = {"seed": args.seed, "gui": False, "show_progress": tty,
              "stop_requested": args.stop_requested}
    # the same run parameters as `run` records (a compare has no --load)
    params = {"skill": str(args.skill), "skill_name": program.name,
              "source_hash": program.source_hash,
              "scenario": scenario.name, "seed": args.seed, "practice": args.practice}
    skill = execute(program, scenario, practice=args.practice, record=args.record,
                    laws=fuzzy_laws(program), kind="fuzzy",
                    run_params={**params, "controller": "fuzzy"}, **common)
    skill.recording = str(args.record) if args.record else None

    def stopped(what: str) -> CommandError:
        """An interruption: the steps done so far are still shown (or printed as JSON with no
        baseline), then the cause."""
        if args.json:
            print(json.dumps({"skill": skill.to_dict(), "baseline": None, "interrupted": True,
                              "warnings": program.warnings.headlines()}))
        else:
            print(summary_table(skill))
        return CommandError(what, EXIT_INTERRUPTED)

    if skill.interrupted:  # do not go on to tune and run the baseline
        raise stopped(f"skill run, {skill.cause}")
    try:
        tuning, base = _baseline(args, program, scenario, params, common, tty)
    except KeyboardInterrupt:
        raise stopped("interrupted while running the baseline (the skill's run is printed)"
                      ) from None
    if base.interrupted:
        raise stopped(f"baseline run, {base.cause}")
    if args.json:
        out: dict[str, object] = {"skill": skill.to_dict(), "baseline": base.to_dict(),
                                  "warnings": program.warnings.headlines()}
        if tuning is not None:
            out["pid_tuning"] = {
                "trials": tuning.trials, "cost": tuning.cost, "all_failed": tuning.all_failed,
                "gains": {n: vars(g) for n, g in tuning.gains.items()},
                "history": [{"multipliers": list(m), "cost": c} for m, c in tuning.history],
            }
        print(json.dumps(out))
    else:
        columns = shutil.get_terminal_size((200, 24)).columns  # not a terminal: side by side
        print(side_by_side(summary_table(skill), summary_table(base), columns=columns))
        if tuning is not None and not tuning.gains:
            print("PID: the skill has no controllers, so there were no gains to tune")
        elif tuning is not None:
            trials = f"{tuning.trials} trial" + ("s" if tuning.trials != 1 else "")
            cost = (f"every trial failed; the best one's cost, {tuning.cost:.3f} N^2, is mostly "
                    "the failure penalty" if tuning.all_failed else
                    f"cost: the best trial's mean-squared force error over x, y, z, "
                    f"{tuning.cost:.3f} N^2")
            # SI, as the controllers' vertices: m (or rad) per cycle per N (or N*m) of error
            print(f"PID gains tuned in {trials} ({cost}; gains in m or rad per cycle "
                  "per N or N*m): "
                  + ", ".join(f"{n} kp={g.kp:.3g} ki={g.ki:.3g} kd={g.kd:.3g}"
                              for n, g in tuning.gains.items()))
        if skill.recording:
            print(f"recording: {skill.recording}")
    if not skill.success:  # as `run` says it: exit 1 with no word on stderr reads as a crash
        _err("compare", f"the skill's run failed: {skill.cause}")
        return EXIT_FAILED
    return EXIT_OK


def _baseline(args: argparse.Namespace, program: Any, scenario: Any, params: dict[str, object],
              common: dict[str, Any], tty: bool) -> tuple[Any, Any]:
    """(PID tuning or None, the baseline's run) of the skill's main task."""
    from skilllang.runtime import pid_laws
    from skilllang.runtime.baseline import tune_pid

    main_only = replace(program, curriculum=())
    tuning = None
    if args.baseline == "pid":
        cell = new_cell()
        try:
            def report(i: int, cost: float) -> None:
                if tty:
                    sys.stderr.write(f"\rtuning PID: trial {i}/{args.trials} cost {cost:9.3f}")
                    sys.stderr.flush()
            tuning = tune_pid(main_only, cell, scenario, args.seed, args.trials, report,
                              stop_requested=args.stop_requested)
            if tty:
                sys.stderr.write("\r" + " " * 60 + "\r")
        finally:
            cell.close()
        laws = pid_laws(main_only, tuning.gains)
    else:
        laws = {}
    base = execute(main_only, scenario, practice=1, record=None, laws=laws,
                   kind=args.baseline,
                   run_params={**params, "practice": 1, "controller": args.baseline},
                   **common)
    return tuning, base
