"""The command that reads a recording back in the terminal: inspect (summary, events, signals)."""

from __future__ import annotations

import argparse
import csv
import difflib
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from skilllang.cli.run_commands import (
    EXIT_OK,
    EXIT_USAGE,
    CommandError,
    path_arg,
    plain_number,
    run_guarded,
)


def step_number(text: str) -> int:
    """`--step K`: any whole number; one the recording lacks is refused with its range."""
    try:
        return plain_number(text, int)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's subcommands; each sets `func(args) -> exit code`."""
    ins = sub.add_parser(
        "inspect",
        help="print what a recording holds: the run's summary, its events, a signal as CSV",
        description="Read a .rrd written by `skilllang run`, `compare --record` or `sweep "
        "--record-dir` and print "
        "which skill ran and its per-practice-step summary table, as the run printed it; no "
        "viewer and no display needed. A recording whose writer was killed is read up to "
        "where it was cut off.",
    )
    ins.add_argument("recording", type=path_arg, metavar="RUN.rrd",
                     help="the recording, a .rrd file")
    ins.add_argument("--events", action="store_true",
                     help="also list each practice step's phases and guard events, in time order")
    ins.add_argument("--signal", action="append", metavar="NAME", default=[],
                     help="print a recorded signal as CSV instead (repeatable), e.g. "
                     "force_error.bolt_hand.z, wrist_angle.nut_hand, tool_position.bolt_hand, "
                     "phase, or a controller's name for its output (force.bolt_hand: all "
                     "three axes); in SI units (N, N*m, m, rad; a controller's output in m or "
                     "rad per cycle)")
    ins.add_argument("--step", type=step_number, metavar="K",
                     help="only practice step K (0-based) in the events and signals")
    ins.add_argument("--json", action="store_true",
                     help="print the parameters, the summary, the events and the learning "
                     "curve as one JSON object, with the signals --signal names (none without)")
    ins.set_defaults(func=cmd_inspect)


def cmd_inspect(args: argparse.Namespace) -> int:
    return run_guarded("inspect", _inspect, args)


def open_recording(path: Path) -> Any:
    """The recording, or a CommandError saying why it cannot be read."""
    from skilllang.record.read import load_recording

    if path.is_dir():
        raise CommandError(f"{path} is a directory, not a recording")
    if not path.exists():
        raise CommandError(f"no recording at {path}")
    if not path.is_file():  # /dev/null, a pipe: a recording is read with seeks, from a file
        raise CommandError(f"{path} is not a regular file, not a recording")
    try:
        rec = load_recording(path)
    except ValueError as exc:  # names the file: "x.rrd: not a readable recording (...)"
        other = other_kind(path)
        if other is not None:  # the run's other files: say which, not Rerun's FourCC
            raise CommandError(f"{path}: {other}, not a recording (inspect reads the .rrd "
                               "a run writes)") from None
        raise CommandError(str(exc)) from None
    except (RuntimeError, OSError) as exc:
        raise CommandError(f"cannot read {path} as a Rerun recording: {exc}") from None
    if rec.application_id != "skilllang" and not rec.params:
        raise CommandError(f"{path} is a Rerun recording of {rec.application_id!r}, not of a "
                           "skilllang run")
    return rec


def other_kind(path: Path) -> str | None:
    """What a file given for a recording is, if it is one of the files skilllang reads or
    writes besides recordings: a vertex file (`--save`'s) or a skill file."""
    from skilllang.fuzzy.store import FORMAT

    try:
        with path.open("rb") as fh:
            head = fh.read(4096)
    except OSError:
        return None
    if head.lstrip().startswith(b"{") and f'"{FORMAT}"'.encode() in head:
        return "a skilllang vertex file"
    if path.suffix == ".skill":
        return "a skill file"
    return None


def describe_signals(known: dict[str, str]) -> str:
    """The recorded signal names in a few patterns, for an error message."""
    from skilllang.record.paths import ARM_SIGNAL_KINDS as ARM_KINDS  # imports rerun: lazily
    arms = sorted({n.split(".")[1] for n in known if n.split(".")[0] in ARM_KINDS})
    kinds = [k for k in ARM_KINDS if any(n.startswith(k + ".") for n in known)]
    parts = []
    if kinds:
        parts.append(f"<kind>.<arm>.<x|y|z> (or <kind>.<arm> for all three) for kind "
                     f"{', '.join(kinds)} and arm {', '.join(arms)}")
    parts += [f"{k}.<arm>" for k in ("wrist_angle", "tool_position")
              if any(n.startswith(k + ".") for n in known)]
    if "phase" in known:
        parts.append("phase (the phase index)")
    controllers = [n for n in known if "." not in n and n != "phase"]
    if controllers:
        parts.append(f"a controller's output by its name: {', '.join(controllers)}")
    return "; ".join(parts) or "no signals"


def expand_axes(names: list[str], known: dict[str, str]) -> list[str]:
    """`force.bolt_hand` for its three axes, as `tool_position.bolt_hand` has them: each name
    that is not a signal but whose `.x`, `.y` and `.z` are."""
    out: list[str] = []
    for name in names:
        axes = [f"{name}.{a}" for a in "xyz"]
        out += axes if name not in known and all(a in known for a in axes) else [name]
    return out


def read_signals(rec: Any, names: list[str], step: int | None) -> dict[str, dict[str, list]]:
    """name -> {"practice", "sim_time_s", "values"} (values a list of floats, or of lists
    for tool_position), only step `step` if given; `force.bolt_hand` reads its three axes."""
    known = rec.signal_names()
    out: dict[str, dict[str, list]] = {}
    for name in expand_axes(names, known):
        if name not in known:
            guess = difflib.get_close_matches(name, list(known), n=1)
            hint = f" (did you mean {guess[0]}?)" if guess else ""
            raise CommandError(f"no signal {name!r} in {rec.path}{hint}; it has "
                               f"{describe_signals(known)}", code=EXIT_USAGE)
        series = rec.scalars(known[name])
        if step is not None:
            series = series.in_practice(step)
        out[name] = {
            "practice": [int(p) for p in series.practice],
            "sim_time_s": [round(float(t), 9) for t in series.sim_time],
            "values": series.values.tolist(),
        }
    return out


def write_csv(signals: dict[str, dict[str, list]], stream: Any) -> None:
    """One row per (practice step, time) that any signal has; a cell is empty where a signal
    has no row (a controller's output only while it is active)."""
    columns: list[str] = []
    rows: dict[tuple[int, int], dict[str, float]] = {}
    for name, s in signals.items():
        width = len(s["values"][0]) if s["values"] and isinstance(s["values"][0], list) else 0
        cols = [f"{name}.{a}" for a in "xyz"[:width]] if width else [name]
        columns += cols
        for p, t, v in zip(s["practice"], s["sim_time_s"], s["values"], strict=True):
            row = rows.setdefault((p, round(t * 1e9)), {})
            row.update(zip(cols, v if width else [v], strict=True))
    writer = csv.writer(stream, lineterminator="\n")
    writer.writerow(["practice", "sim_time_s", *columns])
    for (p, t_ns), row in sorted(rows.items()):
        writer.writerow([p, f"{t_ns / 1e9:.9g}",
                         *(f"{row[c]:.9g}" if c in row else "" for c in columns)])


def timeline(rec: Any, step: int | None) -> list[dict[str, Any]]:
    """Phase changes and guard events of each step, in time order; on one cycle, a phase's
    events after its line and before the next phase's (a guard may end a phase before its first
    cycle); an event of no known phase first (it is the guard that ended the phase before)."""
    keyed = [
        ((c.practice, round(c.time, 6), c.phase_index, 0),
         {"practice": c.practice, "time": round(c.time, 6), "kind": "phase",
          "label": c.phase, "phase_index": c.phase_index, "message": "", "arm": None,
          "level": "INFO"})
        for c in rec.phases()
    ] + [
        ((e.practice, round(e.time, 6), -1 if e.phase_index is None else e.phase_index, 1),
         {"practice": e.practice, "time": round(e.time, 6), "kind": "event", "label": e.label,
          "phase_index": e.phase_index, "message": e.message, "arm": e.arm, "level": e.level})
        for e in rec.events()
    ]
    if step is not None:
        keyed = [(k, i) for k, i in keyed if i["practice"] == step]
    return [i for _, i in sorted(keyed, key=lambda ki: ki[0])]


def run_document(rec: Any) -> tuple[dict[str, Any], bool]:
    """The run's summary as `run --json` printed it, and whether the run got to write it; a
    run stopped before its end gets one from the practice steps' own summaries."""
    if rec.summary is not None:
        return rec.summary, True
    params = rec.params
    steps = rec.practice_summaries()
    return {
        # the summary names the skill by its name; a recording older than skill_name, by path
        "skill": params.get("skill_name", params.get("skill", "?")),
        "scenario": params.get("scenario", "?"),
        "seed": params.get("seed", "?"), "controller": params.get("controller", "?"),
        "success": False, "cause": "the run did not finish (no run summary in the recording)",
        # a step's document is its `run --json` entry with its index and learning-curve point
        "practice": [{k: v for k, v in steps[i].items() if k not in ("practice", "mse_force")}
                     for i in sorted(steps)],
    }, False


def curve_steps(steps: list[int], *curves: dict[int, float]) -> list[int]:
    """The practice steps of the learning curve: every step of the table, and any step a
    curve has a point for (a step under way when its writer was killed has none)."""
    return sorted(set(steps).union(*curves))


def _inspect(args: argparse.Namespace) -> int:
    from skilllang.runtime import summary_table

    rec = open_recording(args.recording)
    doc, complete = run_document(rec)
    steps = [p["index"] for p in doc["practice"]]
    # a step under way when its writer was killed has no summary, but its phases and events
    known = sorted(set(steps) | {c.practice for c in rec.phases()}
                   | {e.practice for e in rec.events()})
    if args.step is not None and args.step not in known:
        have = f"steps {known[0]} to {known[-1]}" if known else "no practice step"
        raise CommandError(f"--step {args.step}: the recording has {have}", code=EXIT_USAGE)
    signals = read_signals(rec, args.signal, args.step)
    events = timeline(rec, args.step)
    cut = rec.salvaged
    if args.json:
        print(json.dumps({
            "recording": str(args.recording),
            "complete": complete,
            "cut_off": None if cut is None else {"bytes_read": cut[0], "file_size": cut[1]},
            "params": rec.params,
            "summary": doc,
            "events": events,
            # one value per practice step, null for a step with no point (no cycle ran)
            "mse_force_n2": {k: [curve.get(i) for i in curve_steps(steps, curve)]
                             for k, curve in rec.mse_force().items()},
            "signals": signals,
        }))
        return EXIT_OK
    if signals:
        write_csv(signals, sys.stdout)
        return EXIT_OK
    params = rec.params
    source = str(params.get("source_hash", ""))[:8]
    print(f"{args.recording}: a run of {params.get('skill', doc['skill'])}"
          f"{f' (source {source})' if source else ''}, {len(steps)} practice step"
          f"{'' if len(steps) == 1 else 's'} recorded")
    if cut is not None:
        print(f"cut off after {cut[0]} of {cut[1]} bytes (its writer was stopped): read up to "
              "there")
    if not complete:
        print("the run did not finish: the recording has no run summary; the table is from "
              "the practice steps it completed")
    print(summary_table(doc))
    if not steps:
        print("(no practice step completed)")
    curves = rec.mse_force()
    if curves and len(steps) > 1:  # seed 000 Fig. 4a, in numbers
        print("learning curve: mean-squared force error per practice step, N^2")
        # the arms the table pools (older recordings do not say: all of them)
        table_arms = {a for p in doc["practice"] for a in p.get("arms", ())}
        shown = {k: c for k, c in curves.items()
                 if not table_arms or k.split(".")[0] in table_arms} or curves
        width = max(len(k) for k in shown)
        numbers = curve_steps(steps, *shown.values())
        print(f"  {'step':<{width}}  " + "  ".join(f"{i:>8}" for i in numbers))
        for key, curve in shown.items():  # "-": the step ran no cycle, so it has no point
            print(f"  {key:<{width}}  " + "  ".join(
                f"{curve[i]:8.3g}" if i in curve else f"{'-':>8}" for i in numbers))
        others = sorted({k.split(".")[0] for k in curves if k not in shown})
        if others:
            print(f"  ({', '.join(others)} too, outside the table: no controller drives "
                  f"{'it' if len(others) == 1 else 'them'}; --json has every arm)")
    if args.events:
        print()
        print(f"{'step':>4} {'sim s':>8}  what")
        for i in events:
            if i["kind"] == "phase":
                what = f"phase {i['phase_index']}: {i['label']}"
            else:
                arm = f" [{i['arm']}]" if i["arm"] else ""
                what = f"{i['label']}{arm}: {i['message']}" if i["message"] else i["label"]
            print(f"{i['practice']:>4} {i['time']:8.2f}  {what}")
    else:
        counts = Counter(i["label"] for i in events if i["kind"] == "event")
        listed = ", ".join(f"{label} {n}" for label, n in counts.most_common())
        print(f"events: {sum(counts.values())}{f' ({listed})' if listed else ''}; --events "
              "lists them with the phases, --signal NAME prints a signal as CSV")
    return EXIT_OK
