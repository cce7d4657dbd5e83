"""The `skilllang` command line: argument parsing and dispatch; each command has its module."""

from __future__ import annotations

import argparse
import contextlib
import difflib
import os
import sys
from collections.abc import Sequence

# Exit codes shared by every command, so that scripts can rely on them.
EXIT_OK = 0
EXIT_FAILED = 1  # the file has errors, or the run failed / was aborted
EXIT_USAGE = 2
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE: stdout's reader went away (`| head`)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("skilllang")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "(not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skilllang",
        description="Write robot assembly skills as linguistic rules, compile them to learning "
        "B-spline fuzzy controllers and run them on a simulated two-arm cell.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    # imported here, inside main's Ctrl-C handling: they load numpy and the compiler (0.5 s)
    from skilllang.cli import (
        lang_commands,
        record_commands,
        run_commands,
        scenario_commands,
        sweep_commands,
    )

    lang_commands.register(sub)
    run_commands.register(sub)
    sweep_commands.register(sub)
    record_commands.register(sub)
    scenario_commands.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # Rerun's Rust side logs warnings of its own, coloured, after the message that already says
    # what went wrong (a full disk: "Dropping data in MemorySink"); a RUST_LOG given is kept
    os.environ.setdefault("RUST_LOG", "error")
    try:
        return _main(argv)
    except KeyboardInterrupt:  # run and compare close out their own runs; this is the rest
        print("skilllang: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # `skilllang check skills | head -1`: the reader has what it wanted, so stop quietly
        # as a C program stopped by SIGPIPE does; stdout goes to /dev/null, or the final flush
        # at exit would report the broken pipe once more
        with contextlib.suppress(OSError, ValueError, AttributeError):  # no real stdout (tests)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    words = list(sys.argv[1:] if argv is None else argv)
    if words[:1] == ["help"]:  # as git and pip take it: `skilllang help run` is `run --help`
        words = [*words[1:2], "--help"]
    try:
        if words and not words[0].startswith("-") and words[0] not in commands.choices:
            # argparse (before 3.14) lists the commands with no guess: `chek` for `check`
            guess = difflib.get_close_matches(words[0], list(commands.choices), n=1)
            parser.error(f"unknown command {words[0]!r}"
                         + (f" (did you mean {guess[0]!r}?)" if guess else "")
                         + f"; the commands: {', '.join(commands.choices)}")
        command = next((i for i, w in enumerate(words) if w in commands.choices), None)
        known = ({o for a in commands.choices[words[command]]._actions
                  for o in a.option_strings} - {"-h", "--help"} if command else set())
        early = [w for w in words[:command or 0] if w.split("=", 1)[0] in known]
        if early:  # `skilllang --json run x`: the command's own parser said "unrecognized"
            parser.error(f"{early[0]} is an option of the command: put it after "
                         f"'{words[command]}' (skilllang {words[command]} ... {early[0]})")
        args, extra = parser.parse_known_args(words)
        if extra:  # reported by the command's own parser, with its usage line
            commands.choices[args.command].error("unrecognized arguments: " + " ".join(extra))
    except SystemExit as exc:  # argparse exits 2 on usage errors and 0 on --help
        return int(exc.code or 0)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
