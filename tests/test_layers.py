"""The layers' imports (docs/architecture.md): what each package may load, checked in a fresh
interpreter with the simulator and the recording libraries made unimportable."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# Run in a child: blocks the named top-level packages, imports the modules, runs `code`, and
# prints the third-party top-level packages and the skilllang modules that got loaded.
CHILD = textwrap.dedent("""
    import importlib, json, sys
    blocked, modules, code = json.loads(sys.argv[1])

    class Block:
        def find_spec(self, name, path=None, target=None):
            if name.partition(".")[0] in blocked:
                raise ImportError(f"{name} is blocked for this layer")
            return None

    sys.meta_path.insert(0, Block())
    for name in modules:
        importlib.import_module(name)
    exec(code)
    loaded = {m.partition(".")[0] for m in sys.modules}
    print(json.dumps({
        "third_party": sorted(m for m in loaded - set(sys.stdlib_module_names)
                              if not m.startswith("_") and m != "skilllang"),
        "skilllang": sorted(m for m in sys.modules if m.startswith("skilllang.")),
    }))
""")

SIMULATOR_AND_RECORDING = ["pybullet", "pybullet_data", "rerun", "rerun_bindings", "pyarrow"]


def loaded(modules: list[str], blocked: list[str], code: str = "") -> dict[str, list[str]]:
    done = subprocess.run([sys.executable, "-c", CHILD, json.dumps([blocked, modules, code])],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_the_fuzzy_engine_needs_numpy_only() -> None:
    use = ("import numpy as np\n"
           "from skilllang.fuzzy import Controller, Learner, LearningRule, Partition\n"
           "c = Controller.zeros('c', [Partition.uniform(-1.0, 1.0, 5)] * 2)\n"
           "Learner(c, LearningRule('c', rate=0.1)).update([0.2, -0.3], 1.0)\n"
           "c.evaluate_batch(np.zeros((3, 2)))\n")
    got = loaded(["skilllang.fuzzy"], SIMULATOR_AND_RECORDING + ["lark", "scipy"], use)
    assert got["third_party"] == ["numpy"]
    assert all(m.startswith("skilllang.fuzzy") for m in got["skilllang"])


@pytest.mark.parametrize(("package", "allowed"), [
    ("skilllang.syntax", {"lark"}),
    ("skilllang.compile", {"lark", "numpy"}),
])
def test_the_language_layers_know_no_simulator_and_no_recording(package: str,
                                                                allowed: set[str]) -> None:
    got = loaded([package], SIMULATOR_AND_RECORDING)
    assert set(got["third_party"]) <= allowed
    later = ("skilllang.cell", "skilllang.runtime", "skilllang.record", "skilllang.cli")
    assert not [m for m in got["skilllang"] if m.startswith(later)]


def test_the_runtime_and_the_recording_import_without_pybullet() -> None:
    got = loaded(["skilllang.runtime", "skilllang.record"], ["pybullet", "pybullet_data"])
    assert "skilllang.cell.pybullet_cell" not in got["skilllang"]


def test_the_interpreter_runs_without_rerun() -> None:
    # it builds the recorder's frames, whose module needs numpy only: a run that records
    # nothing does not need Rerun or pyarrow installed
    got = loaded(["skilllang.runtime"], SIMULATOR_AND_RECORDING)
    assert not {"rerun", "rerun_bindings", "pyarrow", "pybullet"} & set(got["third_party"])
    assert "skilllang.record.frames" in got["skilllang"]
    assert "skilllang.record.recorder" not in got["skilllang"]
