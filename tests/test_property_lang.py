"""Property test: mutated example skills give success or the documented errors, never a crash."""

from __future__ import annotations

import io
import re
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skilllang.cli.lang_commands import check_files
from skilllang.compile import SkillErrors, compile_source
from skilllang.compile.digest import digest
from skilllang.syntax import parse
from skilllang.syntax.fmt import format_skill

REPO = Path(__file__).resolve().parents[1]
SOURCES = [p.read_bytes() for p in sorted((REPO / "skills").glob("*.skill"))]
TOKEN = re.compile(rb"\s+|[A-Za-z_][A-Za-z0-9_]*|[+-]?\d+(?:\.\d*)?(?:[eE][+-]?\d+)?|.", re.S)
HEAD = re.compile(r"^.+:\d+:\d+: .+")
HUGE = [b"1e999", b"-1e308", b"99999999999999999999", b"0", b"-0", b"1e-320", b"nan", b"2"]


def tokens(data: bytes) -> list[bytes]:
    return TOKEN.findall(data)


@st.composite
def mutated(draw: st.DrawFn) -> bytes:
    toks = tokens(draw(st.sampled_from(SOURCES)))
    for _ in range(draw(st.integers(1, 4))):
        if not toks:
            break
        i = draw(st.integers(0, len(toks) - 1))
        op = draw(st.sampled_from(["delete", "duplicate", "swap", "bytes", "huge", "utf8"]))
        if op == "delete":
            del toks[i]
        elif op == "duplicate":
            toks.insert(i, toks[i])
        elif op == "swap":
            j = draw(st.integers(0, len(toks) - 1))
            toks[i], toks[j] = toks[j], toks[i]
        elif op == "bytes":
            toks.insert(i, draw(st.binary(min_size=1, max_size=6)))
        elif op == "huge":
            numbers = [k for k, t in enumerate(toks) if t[:1].isdigit() or t[:1] in b"+-"]
            if numbers:
                toks[draw(st.sampled_from(numbers))] = draw(st.sampled_from(HUGE))
        else:
            toks.insert(i, draw(st.sampled_from([b"\xff", b"\xc3", b"\xe2\x82", b"\x80abc"])))
    return b"".join(toks)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=mutated())
def test_mutations_give_success_or_documented_errors(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mutant.skill"
        path.write_bytes(data)
        out, err = io.StringIO(), io.StringIO()
        code = check_files([str(path)], out, err)
    assert code in (0, 1)
    if code == 0:  # warnings alone never fail a check (e.g. a guard `> -1e308 N` always holds)
        assert out.getvalue().startswith(f"{path}: ok")
        for line in err.getvalue().splitlines():
            assert line.startswith("    ") or (HEAD.match(line) and ": warning: " in line), line
        assert "Traceback" not in err.getvalue()
        return
    lines = err.getvalue().splitlines()
    assert lines and HEAD.match(lines[0]), err.getvalue()
    assert lines[0].startswith(f"{path}:")
    for line in lines:  # every message line has the format; context lines are indented
        assert line.startswith("    ") or HEAD.match(line), line
    assert "__ANON" not in err.getvalue() and "Traceback" not in err.getvalue()


def _check_bytes(data: bytes) -> tuple[int, str]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "edge.skill"
        path.write_bytes(data)
        out, err = io.StringIO(), io.StringIO()
        return check_files([str(path)], out, err), err.getvalue()


def test_edge_cases_keep_the_format() -> None:
    screw = SOURCES[[p.name for p in sorted((REPO / "skills").glob("*.skill"))].index(
        "screw.skill")]
    cases = [b"", b"\x00", b"skill x\x0bq\n", b"\r\n\r\n", b"#only a comment", b"\xef\xbb\xbf",
             screw.replace(b"\n", b"\r\n"), screw.replace(b"    ", b"\t"), screw[:-200],
             screw.replace(b"granularity 5", b"granularity 99999999999")]
    for data in cases:
        code, err = _check_bytes(data)
        if code == 1:
            lines = err.splitlines()
            assert HEAD.match(lines[0]) and all(
                line.startswith("    ") or HEAD.match(line) for line in lines), err
    assert _check_bytes(screw.replace(b"\n", b"\r\n"))[0] == 0  # Windows line ends are fine
    assert _check_bytes(screw.replace(b"    ", b"\t"))[0] == 0  # so are tabs


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=mutated())
def test_fmt_of_any_parsable_mutant_is_idempotent_and_keeps_the_program(data: bytes) -> None:
    try:
        tree = parse(data, "m.skill")
    except SkillErrors:
        return
    once = format_skill(tree)
    assert format_skill(parse(once, "m.skill")) == once
    outcomes = []
    for text in (tree.source, once):
        try:
            outcomes.append(digest(compile_source(text, "m.skill")))
        except SkillErrors as err:
            outcomes.append(sorted(d.message.split(" (first defined")[0].split(" at line")[0]
                                   for d in err.diagnostics))
    assert outcomes[0] == outcomes[1]
