"""The command that lists the cell's scenarios and a scenario's parameters: scenarios."""

from __future__ import annotations

import argparse
import json
import textwrap
from typing import Any

from skilllang.cli.run_commands import (
    EXIT_OK,
    EXIT_USAGE,
    CommandError,
    add_set_option,
    name_arg,
    run_guarded,
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add this module's subcommands; each sets `func(args) -> exit code`."""
    sc = sub.add_parser(
        "scenarios",
        help="list the shipped scenarios, or one scenario's parameters with their ranges",
        description="Without a scenario: the shipped scenarios, the task each builds and the "
        "parameters it sets. With one (a name or a TOML file, as run's --scenario takes): "
        "every parameter's value in it, its default, its range and what it means; the names "
        "are the keys of a scenario file's [params] and of --set.",
    )
    sc.add_argument("scenario", nargs="?", type=name_arg, metavar="NAME|FILE",
                    help="a shipped scenario's name or a scenario TOML file")
    add_set_option(sc, "show the scenario with a parameter set, as run --set would run it")
    sc.add_argument("--json", action="store_true", help="print the listing as one JSON object")
    sc.set_defaults(func=cmd_scenarios)


def cmd_scenarios(args: argparse.Namespace) -> int:
    return run_guarded("scenarios", _scenarios, args)


def _scenarios(args: argparse.Namespace) -> int:
    from skilllang.cell import load_scenario, named_scenario, scenario_names, with_params

    if args.scenario is None:
        if args.settings:
            raise CommandError("--set needs a scenario to set it in", EXIT_USAGE)
        shipped = [named_scenario(n) for n in scenario_names()]
        if args.json:
            print(json.dumps({"scenarios": [{"name": s.name, "task": s.task,
                                             "params": dict(s.params)} for s in shipped]}))
            return EXIT_OK
        print(listing_table(shipped))
        print("\n`skilllang scenarios NAME` lists a scenario's parameters; run, compare and "
              "sweep take\n--scenario NAME|FILE and --set KEY=VALUE.")
        return EXIT_OK
    try:
        scenario = load_scenario(args.scenario)
    except (KeyError, ValueError, OSError) as exc:
        raise CommandError(str(exc.args[0] if exc.args else exc), EXIT_USAGE) from None
    try:
        scenario = with_params(scenario, dict(args.settings))
    except ValueError as exc:  # an unknown name or a value out of range: as run says it
        raise CommandError(f"--set: {exc}", EXIT_USAGE) from None
    from skilllang.cell.scenario import SCENES

    rows = parameter_rows(scenario)
    scene = SCENES[scenario.task]
    if args.json:
        print(json.dumps({"name": scenario.name, "task": scenario.task, "scene": scene,
                          "params": {r["name"]: {k: v for k, v in r.items() if k != "name"}
                                     for r in rows}}))
        return EXIT_OK
    print(f"scenario {scenario.name}: builds the {scenario.task} scene")
    print(textwrap.fill(scene, width=96))
    print()
    print("parameters (* = not the default):")
    print(parameter_table([r for r in rows if r["used"]]))
    unused = [r["name"] + (" *" if r["value"] != r["default"] else "") for r in rows
              if not r["used"]]
    if unused:
        print(f"not used by the {scenario.task} scene: {', '.join(unused)}")
    return EXIT_OK


def _number(value: float) -> str:
    return f"{value:g}"


def listing_table(scenarios: list[Any]) -> str:
    """One line per scenario: its name, its task and the parameters it sets."""
    width = max(len(s.name) for s in scenarios)
    task_width = max(len(s.task) for s in scenarios)
    lines = [f"{'scenario':<{width}}  {'task':<{task_width}}  sets"]
    for s in scenarios:
        sets = ", ".join(f"{k}={_number(v)}" for k, v in s.params.items()) or "(the defaults)"
        lines.append(f"{s.name:<{width}}  {s.task:<{task_width}}  {sets}")
    return "\n".join(lines)


def parameter_rows(scenario: Any) -> list[dict[str, Any]]:
    """Every parameter of the cell with its value in `scenario`, default, range, meaning and
    whether the scenario's scene uses it."""
    from skilllang.cell.scenario import PARAMS, RANGES, param_used, scenario_params

    values = scenario_params(scenario)
    return [{"name": name, "value": values[name], "default": default,
             "range": list(RANGES[name]), "meaning": meaning,
             "used": param_used(name, scenario.task)}
            for name, (default, meaning) in PARAMS.items()]


def parameter_table(rows: list[dict[str, Any]]) -> str:
    width = max(len(r["name"]) for r in rows)
    cells = [(r["name"], _number(r["value"]) + (" *" if r["value"] != r["default"] else ""),
              _number(r["default"]), f"[{_number(r['range'][0])}, {_number(r['range'][1])}]",
              r["meaning"]) for r in rows]
    value_width = max(len("value"), *(len(c[1]) for c in cells))
    default_width = max(len("default"), *(len(c[2]) for c in cells))
    range_width = max(len("range"), *(len(c[3]) for c in cells))
    lines = [f"{'parameter':<{width}}  {'value':<{value_width}}  {'default':<{default_width}}  "
             f"{'range':<{range_width}}  meaning"]
    for name, value, default, span, meaning in cells:
        lines.append(f"{name:<{width}}  {value:<{value_width}}  {default:<{default_width}}  "
                     f"{span:<{range_width}}  {meaning}")
    return "\n".join(lines)
