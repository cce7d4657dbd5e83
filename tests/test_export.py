"""`skilllang export`: learned vertices written back as rules; compiling them restores them all."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from skilllang.cli import main
from skilllang.compile import compile_file
from skilllang.compile.export import DECIMALS, name_vertex
from skilllang.compile.show import scale_of
from skilllang.fuzzy import save_vertices

REPO = Path(__file__).resolve().parents[1]


def learned_like(program, seed: int) -> dict[str, np.ndarray]:
    """Vertices as a practice run might leave them: initial ones plus seeded changes."""
    rng = np.random.default_rng(seed)
    out = {}
    for name, spec in program.controllers.items():
        v = spec.controller.vertices
        scale = scale_of(spec.output.unit)
        out[name] = v + rng.normal(0.0, 0.05, v.shape) * scale
    return out


@pytest.mark.parametrize("skill", ["screw.skill", "transport.skill"])
def test_export_round_trip_reproduces_the_learned_vertices(
        tmp_path: Path, skill: str, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / skill
    shutil.copy(REPO / "skills" / skill, src)
    program = compile_file(src)
    learned = learned_like(program, seed=7)
    first = next(iter(learned))
    spec0 = program.controllers[first]
    # one vertex left exactly at its singleton must keep that singleton's name
    keep = tuple(i + p.n_virtual for i, p in zip((0,) * len(spec0.inputs),
                                                  spec0.controller.partitions, strict=True))
    learned[first][keep] = spec0.controller.vertices[keep]
    vfile = tmp_path / "learned.json"
    save_vertices(vfile, program.source_hash, learned)
    out = tmp_path / "exported.skill"
    assert main(["export", str(src), "--vertices", str(vfile), "-o", str(out)]) == 0
    assert "new singletons" in capsys.readouterr().err
    exported = compile_file(out)
    for name, spec in program.controllers.items():
        got = exported.controllers[name]
        tol = 0.5 * 10.0**-DECIMALS * scale_of(spec.output.unit) * (1 + 1e-9)
        # every vertex, marginal ones too: those the core copies miss are written as rules
        assert np.max(np.abs(got.controller.vertices - learned[name])) <= tol
        # the noise (0.05 mm or deg) moved every marginal vertex off its copy: each has a rule
        marginal = {tuple(int(i) for i in ix) for ix in np.argwhere(~got.controller.core_mask())}
        assert got.marginal_rules == marginal
        assert got.learning == spec.learning
    text = out.read_text()
    assert re.search(rf"_L\d+ = -?\d+\.\d{{{DECIMALS}}} (mm|deg)", text)  # new singletons
    assert main(["check", str(out)]) == 0
    rule_single = exported.controllers[first].rule_singletons[keep]
    assert rule_single == program.controllers[first].rule_singletons[keep]


def grind_with_learned_vertices(tmp_path: Path) -> tuple[Path, object, Path]:
    """A copy of grind.skill, its program and a vertex file saved for it."""
    src = tmp_path / "grind.skill"
    shutil.copy(REPO / "skills" / "grind.skill", src)
    program = compile_file(src)
    vfile = tmp_path / "v.json"
    save_vertices(vfile, program.source_hash, learned_like(program, 1))
    return src, program, vfile


def test_export_refuses_vertices_of_another_skill_version(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src, program, vfile = grind_with_learned_vertices(tmp_path)
    # a comment and the canonical layout do not change what the skill is: still its vertices
    src.write_text(src.read_text().replace("\n", "  # a comment\n", 1) + "# edited\n")
    assert main(["fmt", str(src)]) == 0
    assert compile_file(src).source_hash == program.source_hash
    assert main(["export", str(src), "--vertices", str(vfile)]) == 0
    capsys.readouterr()
    # another learning rate is another skill version
    src.write_text(src.read_text().replace("rate 0.01 mm/N", "rate 0.02 mm/N", 1))
    assert main(["export", str(src), "--vertices", str(vfile)]) == 1
    assert "another version of the skill" in capsys.readouterr().err
    assert main(["export", str(src), "--vertices", str(tmp_path / "none.json")]) == 1
    assert "no such vertex file" in capsys.readouterr().err


def test_export_to_stdout_and_a_coarse_tolerance_reuses_singletons(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = REPO / "skills" / "hole_search.skill"
    program = compile_file(src)
    learned = {n: s.controller.vertices + 0.004 * scale_of(s.output.unit)
               for n, s in program.controllers.items()}
    vfile = tmp_path / "v.json"
    save_vertices(vfile, program.source_hash, learned)
    assert main(["export", str(src), "--vertices", str(vfile), "--tolerance", "0.005"]) == 0
    captured = capsys.readouterr()
    assert "_L1" not in captured.out  # every vertex is within 0.005 mm of its old singleton
    assert "0 new singletons" in captured.err
    capsys.readouterr()
    for bad in ("-1", "nan", "abc"):  # one message for all, with the usage line, as elsewhere
        assert main(["export", str(src), "--vertices", str(vfile), "--tolerance", bad]) == 2
        err = capsys.readouterr().err
        assert err.startswith("usage: skilllang export")
        assert f"skilllang export: error: argument --tolerance: expected a number >= 0, got " \
               f"'{bad}'" in err


def test_name_vertex_picks_the_nearest_within_tolerance() -> None:
    singles = {"Down": -0.2, "Stay": 0.0, "Up": 0.2}
    assert name_vertex(0.19, singles, 0.02) == "Up"
    assert name_vertex(0.1, singles, 0.02) is None
    assert name_vertex(0.0, {}, 1.0) is None


def test_unknown_singletons_never_name_a_learned_vertex(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    """screw.skill's MoveX has `Back = ?` ... and `Stay = 0 mm`: a vertex learned to 0 is
    `Stay`, not the unknown `Back` (which reads as "move back"), whatever the tolerance."""
    src = REPO / "skills" / "screw.skill"
    program = compile_file(src)
    learned = {n: s.controller.vertices.copy() for n, s in program.controllers.items()}
    learned["XCtl"][:] = 0.0
    vfile = tmp_path / "v.json"
    save_vertices(vfile, program.source_hash, learned)
    assert main(["export", str(src), "--vertices", str(vfile), "--tolerance", "1000"]) == 0
    text = capsys.readouterr().out
    rules = [line.strip() for line in text.splitlines() if "THEN MoveX" in line]
    assert len(rules) == 5 and all(r.endswith("THEN MoveX Stay") for r in rules), rules
    assert "Back = ?" not in text  # unknown singletons no rule uses any more are dropped


def test_export_refuses_to_write_over_the_skill_or_the_vertex_file_it_reads(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src, _, vfile = grind_with_learned_vertices(tmp_path)
    before = (src.read_bytes(), vfile.read_bytes())
    link = tmp_path / "link.skill"
    link.symlink_to(src)
    for out, what in ((src, "the skill it exports"), (link, "the skill it exports"),
                      (vfile, "the vertex file")):
        assert main(["export", str(src), "--vertices", str(vfile), "-o", str(out)]) == 2
        assert f"is {what}; write the learned skill to another file" in capsys.readouterr().err
    assert (src.read_bytes(), vfile.read_bytes()) == before  # nothing lost
    assert main(["export", str(src), "--vertices", str(vfile), "-o",
                 str(tmp_path / "learned.skill")]) == 0


def test_export_counts_one_new_singleton_in_the_singular(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "one.skill"
    src.write_text("input E: force_error(bolt_hand, z) in [-1 N, 1 N] granularity 3\n"
                   "    terms N, Z, P\noutput M: translate(bolt_hand, z) in mm\n"
                   "    singletons Down = -0.1 mm, Stay = 0 mm, Up = 0.1 mm\n"
                   "controller C: M from E\n    IF E IS N THEN M Down\n    IF E IS Z THEN M Stay\n"
                   "    IF E IS P THEN M Up\n    learn rule a rate 0.01 mm/N\n"
                   "task t\n    hold bolt_hand for 1 s using C\n")
    program = compile_file(src)
    vertices = program.controllers["C"].controller.vertices.copy()
    vertices[2] = 0.0003  # m: the middle core vertex (Z), 0.3 mm, near no singleton
    vfile = tmp_path / "v.json"
    save_vertices(vfile, program.source_hash, {"C": vertices})
    assert main(["export", str(src), "--vertices", str(vfile)]) == 0
    captured = capsys.readouterr()
    assert "M_L1 = 0.3000 mm" in captured.out and "M_L2" not in captured.out
    assert "skilllang export: 1 new singleton\n" in captured.err


def test_loading_vertices_into_an_exported_skill_says_it_holds_them_already(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the tutorial's user ran `run learned.skill --load v.json` and got only the hash mismatch
    src, _, vfile = grind_with_learned_vertices(tmp_path)
    out = tmp_path / "learned.skill"
    assert main(["export", str(src), "--vertices", str(vfile), "-o", str(out)]) == 0
    capsys.readouterr()
    rrd = tmp_path / "r.rrd"
    assert main(["run", str(out), "--load", str(vfile), "--record", str(rrd)]) == 1
    err = capsys.readouterr().err
    assert "another version of the skill" in err
    assert "written by `skilllang export`, with learned vertices in its rules: run it without " \
           "--load" in err
    assert not rrd.exists()  # refused before the run
    # a skill that was not exported gets no such hint
    src.write_text(src.read_text().replace("rate 0.01 mm/N", "rate 0.02 mm/N", 1))
    assert main(["run", str(src), "--load", str(vfile), "--record", str(rrd)]) == 1
    assert "skilllang export" not in capsys.readouterr().err


def test_export_refuses_a_vertex_file_that_lacks_a_controller_as_run_does(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A vertex file of the right hash without NutZ's vertices: `run --load` refuses it, but
    export wrote the skill with NutZ's initial rules and exit 0, as if it had learned them."""
    src, program, vfile = grind_with_learned_vertices(tmp_path)
    learned = learned_like(program, 1)
    del learned["NutZ"]
    save_vertices(vfile, program.source_hash, learned)
    out = tmp_path / "learned.skill"
    assert main(["export", str(src), "--vertices", str(vfile), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"skilllang export: {vfile}: no vertices for controller 'NutZ'" in err
    assert not out.exists()
    rrd = tmp_path / "r.rrd"
    assert main(["run", str(src), "--load", str(vfile), "--record", str(rrd)]) == 1
    assert f"skilllang run: {vfile}: no vertices for controller 'NutZ'" in capsys.readouterr().err
    # a controller the skill does not have, and one of another shape, are refused too
    learned = learned_like(program, 1)
    learned["Extra"] = np.zeros(3)
    save_vertices(vfile, program.source_hash, learned)
    assert main(["export", str(src), "--vertices", str(vfile)]) == 1
    assert "vertices for controller 'Extra', which the skill does not have" in \
        capsys.readouterr().err
    learned = learned_like(program, 1)
    learned["NutZ"] = np.zeros(3)
    save_vertices(vfile, program.source_hash, learned)
    assert main(["export", str(src), "--vertices", str(vfile)]) == 1
    assert "controller 'NutZ' has vertices of shape (3,), the skill needs" in \
        capsys.readouterr().err


def test_a_skill_exported_again_has_one_header_line(tmp_path: Path) -> None:
    # exporting an exported skill (after more practice) stacked a second "# Exported by" line
    src, _, vfile = grind_with_learned_vertices(tmp_path)
    once, twice = tmp_path / "once.skill", tmp_path / "twice.skill"
    assert main(["export", str(src), "--vertices", str(vfile), "-o", str(once)]) == 0
    again = tmp_path / "again.json"
    program = compile_file(once)
    save_vertices(again, program.source_hash, learned_like(program, 2))
    assert main(["export", str(once), "--vertices", str(again), "-o", str(twice)]) == 0
    lines = twice.read_text().splitlines()
    assert [ln for ln in lines if ln.startswith("# Exported by skilllang")] == [
        f"# Exported by skilllang from {once} with the vertices learned in {again}."]
    assert lines[0].startswith("# Exported by skilllang")
    compile_file(twice)


def test_export_into_a_directory_is_a_usage_error_before_anything_is_read(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """As `run --save DIR` is (exit 2, with a file to give instead), not a failed write."""
    src, _, vfile = grind_with_learned_vertices(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    assert main(["export", str(src), "--vertices", str(vfile), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"skilllang export: -o {out} is a directory; give a file, e.g. "
                   f"{out / (src.stem + '_learned.skill')}\n")
    assert list(out.iterdir()) == []


def test_export_makes_the_missing_directories_of_its_output_as_run_save_does(
        tmp_path: Path) -> None:
    """`-o new/dir/x.skill` failed (exit 1, no such directory) where `run --save` and
    `--record` make them."""
    src, _, vfile = grind_with_learned_vertices(tmp_path)
    out = tmp_path / "new" / "dir" / "learned.skill"
    assert main(["export", str(src), "--vertices", str(vfile), "-o", str(out)]) == 0
    assert out.read_text().startswith("# Exported by skilllang")
    compile_file(out)
