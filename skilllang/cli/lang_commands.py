"""Commands on skill files: check, show, fmt, export."""

from __future__ import annotations

import argparse
import errno
import os
import secrets
import stat
import sys
from pathlib import Path
from typing import TextIO

from skilllang.cli.run_commands import name_arg, plain_number
from skilllang.compile import Program, SkillErrors, compile_file, compile_source, read_source
from skilllang.compile.compiler import did_you_mean
from skilllang.compile.export import DECIMALS, export_skill
from skilllang.compile.show import show_program
from skilllang.fuzzy import VertexFileError, load_vertex_file
from skilllang.syntax import ast, parse
from skilllang.syntax.diagnostics import Diagnostic
from skilllang.syntax.fmt import format_skill
from skilllang.syntax.parser import decode

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's subcommands; each sets `func(args) -> exit code`."""
    p = sub.add_parser("check", help="report every error in skill files (exit 1 if any)",
                       description="Report every error and warning in skill files as "
                       "file:line:col with the source line and a caret. Exit 0 when all are "
                       "fine (warnings alone do not fail a file), 1 when any has errors (or, "
                       "with --strict, warnings), 2 for usage errors.")
    p.add_argument("files", nargs="+", type=name_arg, metavar="FILE",
                   help="a .skill file, a directory (every .skill file below it), or - for "
                   "standard input (named <stdin> in the messages)")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print errors and warnings only")
    p.add_argument("--strict", action="store_true",
                   help="a file with warnings fails as a file with errors does (exit 1)")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("show", help="print a skill's controllers: terms, rule table, vertices",
                       description="Print each controller of a skill: its inputs with their "
                       "terms and knot intervals, its output's singletons and the full rule "
                       "table (written, core and generated marginal rules) with the initial "
                       "vertices; then each task's phases, those a sequence gave grouped under "
                       "its `do`.")
    p.add_argument("file", type=name_arg, metavar="FILE",
                   help="a .skill file, or - for standard input (named <stdin> in the messages)")
    p.add_argument("-c", "--controller", action="append", default=[], metavar="NAME",
                   help="show only this controller (repeatable)")
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("fmt", help="rewrite skill files in the canonical layout",
                       description="Rewrite skill files in the one canonical layout, keeping "
                       "every comment; formatting never changes the compiled skill. Exit 0 "
                       "when all are fine, 1 when any has errors (or, with --check, is not "
                       "in the canonical layout), 2 for usage errors.")
    p.add_argument("files", nargs="+", type=name_arg, metavar="FILE",
                   help="a .skill file, a directory (every .skill file below it), or - for "
                   "standard input (the formatted text goes to standard output)")
    p.add_argument("--check", action="store_true",
                   help="change nothing; exit 1 if any file is not in canonical layout")
    p.set_defaults(func=cmd_fmt)

    p = sub.add_parser("export", help="write a .skill whose rules carry learned vertices",
                       description="Write the skill with the vertices a practice run learned "
                       "as its rules: each vertex named by its nearest singleton, or by a new "
                       "singleton where none is close.")
    p.add_argument("file", type=name_arg, metavar="SKILL",
                   help="the .skill file the vertices were learned for")
    p.add_argument("--vertices", required=True, type=name_arg, metavar="VERTICES",
                   help="vertex file saved by a practice run of this skill")
    p.add_argument("-o", "--output", type=name_arg, metavar="OUT",
                   help="where to write (default: stdout)")
    p.add_argument("--tolerance", type=tolerance, default=0.5 * 10.0**-DECIMALS, metavar="T",
                   help="reuse a singleton when a vertex is this close to it, in the output's "
                   "unit (default: half the printed precision, so nothing is lost)")
    p.set_defaults(func=cmd_export)


def _errors(err: SkillErrors, stream: TextIO) -> None:
    print(err.render(), file=stream)


def unknown_scenario(text: str, path: str) -> SkillErrors | None:
    """The skill's `scenario NAME` as an error of the file (at the name) when no scenario of
    robots/scenarios has that name: `run` could only refuse it. The compiler cannot tell, as
    it knows nothing of the cell. None for a file that does not parse (its error says why)."""
    from skilllang.cell.scenario import scenario_names

    try:
        file = parse(text, path)
    except SkillErrors:
        return None
    decl = next((it for it in file.of(ast.NameDecl) if it.keyword == "scenario"), None)
    known = scenario_names()
    if decl is None or decl.name.text in known:
        return None
    name, where = decl.name.text, decl.name.span
    return SkillErrors([Diagnostic(
        path, where.line, where.column, f"unknown scenario {name!r}{did_you_mean(name, known)}",
        f"known: {', '.join(known)} (robots/scenarios/*.toml; run --scenario also takes a file)",
    )], file.source)


def program_scenario_error(program: Program) -> SkillErrors | None:
    """unknown_scenario for a file that compiled: it parses the file again (for the name's
    position) only when the scenario the program names is not a known one."""
    from skilllang.cell.scenario import scenario_names

    if program.scenario is None or program.scenario in scenario_names():
        return None
    source = program.warnings.source or read_source(program.source_path)
    return unknown_scenario(source, program.source_path)


def _warnings(program: Program, stream: TextIO) -> None:
    """The program's warnings, if any, as its errors would be printed."""
    if program.warnings:
        print(program.warnings.render(), file=stream)


STDIN = "<stdin>"  # the name `check -`, `show -` and `fmt -` give standard input in messages


def check_files(paths: list[str], out: TextIO, err: TextIO, quiet: bool = False,
                strict: bool = False) -> int:
    """Compile every file; print its errors and warnings (and `path: ok`); 0 if all are fine
    (warnings alone are fine unless `strict`), else 1."""
    status = EXIT_OK
    for path in paths:
        if path == "-":  # an editor's or a script's buffer, as linters take it
            path = STDIN
        try:
            program = (compile_source(read_stdin(), path) if path == STDIN
                       else compile_file(path))
        except SkillErrors as exc:
            scenario = unknown_scenario(exc.source, path) if exc.source else None
            if scenario is not None:  # with the compiler's errors, in the order of the file
                exc = SkillErrors([*exc.diagnostics, *scenario.diagnostics], exc.source,
                                  exc.warnings)
            _errors(exc, err)
            status = EXIT_FAILED
            continue
        scenario = program_scenario_error(program)
        if scenario is not None:
            _errors(SkillErrors(scenario.diagnostics, scenario.source, program.warnings), err)
            status = EXIT_FAILED
            continue
        _warnings(program, err)
        if strict and program.warnings:
            status = EXIT_FAILED
            # not ok: --strict counts its warnings as errors, and says so (the exit code alone
            # does not tell which file of several failed)
            print(f"{path}: not ok, {count(len(program.warnings), 'warning')} under --strict",
                  file=err)
            continue
        if not quiet:
            n_rules = sum(len(c.written) for c in program.controllers.values())
            counts = [count(len(program.controllers), "controller"),
                      count(n_rules, "vertex", "vertices") + " set by rules",
                      count(len(program.tasks), "task"),
                      count(len(program.curriculum), "curriculum stage")]
            if program.warnings:
                counts.append(count(len(program.warnings), "warning"))
            print(f"{path}: ok ({', '.join(counts)})", file=out)
    return status


def count(n: int, one: str, many: str | None = None) -> str:
    """`1 task`, `3 tasks`."""
    return f"{n} {one if n == 1 else (many or one + 's')}"


def expand_dirs(paths: list[str]) -> list[str] | None:
    """Each directory replaced by the .skill files below it (sorted); files stay as given.
    None (after saying so on stderr) when a directory holds no .skill file, or when `-`
    (standard input) is named more than once: it can be read only once, and a second `-`
    would be reported as an empty skill."""
    if paths.count("-") > 1:
        print(f"skilllang: - (standard input) is named {paths.count('-')} times; it can be "
              "read only once: name it once", file=sys.stderr)
        return None
    out: list[str] = []
    for path in paths:
        p = Path(path)
        if not p.is_dir():
            out.append(path)
            continue
        found = sorted(str(f) for f in p.rglob("*.skill") if f.is_file())
        if not found:
            print(f"skilllang: {path}: no .skill files below this directory", file=sys.stderr)
            return None
        out += found
    return out


def cmd_check(args: argparse.Namespace) -> int:
    files = expand_dirs(args.files)
    if files is None:
        return EXIT_USAGE
    return check_files(files, sys.stdout, sys.stderr, args.quiet, args.strict)


def read_stdin() -> bytes:
    """Standard input, for a FILE of `-`: an editor's buffer or a script's pipe."""
    return sys.stdin.buffer.read()


def cmd_show(args: argparse.Namespace) -> int:
    try:
        program = (compile_source(read_stdin(), STDIN) if args.file == "-"
                   else compile_file(args.file))
    except SkillErrors as exc:
        _errors(exc, sys.stderr)
        return EXIT_FAILED
    _warnings(program, sys.stderr)
    try:
        text = show_program(program, tuple(args.controller))
    except KeyError as exc:
        print(f"skilllang show: {exc.args[0]}", file=sys.stderr)
        return EXIT_USAGE
    sys.stdout.write(text)
    return EXIT_OK


def read_only(path: Path) -> bool:
    """An existing file with no write bit, or not writable by this user: a rename over it would
    replace what writing to it could not (root's os.access says yes to any file)."""
    return not stat.S_IMODE(path.stat().st_mode) & 0o222 or not os.access(path, os.W_OK)


def write_atomic(path: Path, text: str) -> None:
    """Replace `path` with `text` in one rename, so an interrupted write leaves the old file.

    A symlink is followed (the file it names is replaced, the link stays); the file keeps its
    permissions, and a new one gets the umask's; what is not a regular file (/dev/stdout, a
    pipe) is written in place, since a rename would put a regular file where the device was.
    A read-only file (no write bit, or not writable by this user) is refused with
    PermissionError: the rename would replace it, as writing to it could not."""
    if path.exists() and not path.is_file():  # asked through the link: /dev/stdout is one
        with path.open("w", encoding="utf-8") as fh:
            fh.write(text)
        return
    target = path.resolve() if path.is_symlink() else path
    mode = stat.S_IMODE(target.stat().st_mode) if target.exists() else None
    if mode is not None and read_only(target):
        raise PermissionError(errno.EACCES, "the file is read-only", str(path))
    fd, tmp = _new_temp(target)
    try:
        if mode is not None:
            os.fchmod(fd, mode)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _new_temp(target: Path) -> tuple[int, Path]:
    """An exclusively created temp file beside `target`, with the mode a new file gets under
    the umask (mkstemp's would be private, 0600)."""
    while True:
        tmp = target.parent / f".{target.name}.{secrets.token_hex(6)}.tmp"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue  # 48 random bits taken: try another name


def fmt_files(paths: list[str], check: bool, out: TextIO, err: TextIO) -> int:
    """Format each file in place (`-`: standard input, formatted to `out`, as gofmt and black
    do), or with `check` say which are not in the canonical layout; 0, or 1 if any has errors
    or (with `check`) is not canonical."""
    status = EXIT_OK
    for path in paths:
        stdin = path == "-"
        if stdin:
            path = STDIN
        try:
            text = decode(read_stdin(), path) if stdin else read_source(path)
            formatted = format_skill(parse(text, path))
        except SkillErrors as exc:
            _errors(exc, err)
            status = EXIT_FAILED
            continue
        if stdin and not check:
            out.write(formatted)  # the whole text, canonical or not: it replaces the buffer
            continue
        if formatted == text:
            continue
        if check:
            fix = "skilllang fmt - prints it so" if stdin else f"run skilllang fmt {path}"
            print(f"{path}: not in canonical layout ({fix})", file=out)
            status = EXIT_FAILED
        else:
            try:
                write_atomic(Path(path), formatted)
            except OSError as exc:
                print(f"{path}:1:1: cannot write the file: {exc.strerror or exc}", file=err)
                status = EXIT_FAILED
                continue
            print(f"{path}: formatted", file=out)
    return status


def cmd_fmt(args: argparse.Namespace) -> int:
    files = expand_dirs(args.files)
    return EXIT_USAGE if files is None else fmt_files(files, args.check, sys.stdout, sys.stderr)


def same_file(a: Path, b: Path) -> bool:
    """Whether two paths name one file (through links too; a hard link is the same file)."""
    if a.exists() and b.exists():
        return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


EXPORT_HEADER = "# Exported by skilllang from"  # the first line export writes


def tolerance(text: str) -> float:
    """`--tolerance`: a number >= 0 (NaN is none), refused by argparse as other options are."""
    try:
        value = plain_number(text, float)
    except ValueError:
        value = float("nan")
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def cmd_export(args: argparse.Namespace) -> int:
    if args.file == "-":  # its header names the skill's file, and `run --load` needs one
        print("skilllang export: - (standard input) cannot be exported: give the skill's file "
              "(check, show and fmt read standard input)", file=sys.stderr)
        return EXIT_USAGE
    if args.output and Path(args.output).is_dir():  # as run's --save and --record refuse one
        example = Path(args.output) / f"{Path(args.file).stem}_learned.skill"
        print(f"skilllang export: -o {args.output} is a directory; give a file, e.g. "
              f"{example}", file=sys.stderr)
        return EXIT_USAGE
    if args.output:
        # the file it reads would be lost: the skill's rules, or the vertices learned
        for what, other in (("the skill it exports", args.file),
                            ("the vertex file", args.vertices)):
            if same_file(Path(args.output), Path(other)):
                print(f"skilllang export: -o {args.output} is {what}; write the learned skill "
                      "to another file", file=sys.stderr)
                return EXIT_USAGE
    try:
        text = read_source(args.file)
        file = parse(text, args.file)
        program = compile_source(text, args.file)
    except SkillErrors as exc:
        _errors(exc, sys.stderr)
        return EXIT_FAILED
    _warnings(program, sys.stderr)
    shapes = {n: c.controller.vertices.shape for n, c in program.controllers.items()}
    try:  # as `run --load` reads them: every controller's vertices, of its shape, no others
        saved = load_vertex_file(args.vertices, program.source_hash, shapes)
    except VertexFileError as exc:
        print(f"skilllang export: {exc}", file=sys.stderr)
        return EXIT_FAILED
    vertices = saved.vertices
    # the progress is not exported (a skill's text has no place for it), so say what is lost
    steps = (saved.progress or {}).get("steps")
    if isinstance(steps, int) and not isinstance(steps, bool) and steps > 0:
        print(f"skilllang export: note: {args.vertices} also records how far its practice went "
              f"({count(steps, 'practice step')}); the exported skill keeps the vertices only, "
              f"and its practice plan and learning rates start afresh (`run --load "
              f"{args.vertices}` continues them)", file=sys.stderr)
    report = export_skill(file, program, vertices, args.tolerance)
    header = f"{EXPORT_HEADER} {args.file} with the vertices learned in {args.vertices}.\n"
    body = report.text
    while body.startswith(EXPORT_HEADER):  # a skill exported before: one header, the new one
        body = body.split("\n", 1)[1] if "\n" in body else ""
    if args.output:
        try:
            Path(args.output).parent.mkdir(parents=True, exist_ok=True)  # as --save makes them
            write_atomic(Path(args.output), header + body)
        except OSError as exc:
            print(f"skilllang export: cannot write {args.output}: {exc.strerror or exc}",
                  file=sys.stderr)
            return EXIT_FAILED
    else:
        sys.stdout.write(header + body)
    print(f"skilllang export: {count(report.new_singletons, 'new singleton')}", file=sys.stderr)
    for name, n in report.marginal_rules.items():
        unit = program.controllers[name].output.unit
        print(f"skilllang export: {name}: {count(n, 'marginal rule')}, every vertex within "
              f"{report.max_error[name]:.2g} {unit} of the learned one", file=sys.stderr)
    return EXIT_OK
