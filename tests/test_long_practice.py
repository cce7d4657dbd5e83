"""A long practice must not wind a shipped skill's learning away: the drift of rule (c) under an
error no correction removes (docs/running.md, "Long practice")."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from skilllang.compile import compile_file
from skilllang.runtime.laws import FuzzyLaw

SCREW = Path(__file__).resolve().parent.parent / "skills" / "screw.skill"


def turn_after_screwing(law: FuzzyLaw, steps: int, cycles: int = 1600) -> float:
    """RCtl's turn (deg a cycle) at zero torque error after `steps` practice steps of
    screw-ins whose torque error is the thread's friction, whatever the controller turns: a
    steady -0.003 N*m (seed 0's main step in the cell: mean -0.003 N*m, the sign changing in 5%
    of the cycles), here with a scatter of 0.001 N*m."""
    rng = np.random.default_rng(0)
    for step in range(steps):
        law.begin_practice(step)
        for e in -0.003 + 0.001 * rng.standard_normal(cycles):
            x = np.array([e])
            law.correction(x, e)
            law.learn(x, e, 0.0)
    return math.degrees(law.controller.evaluate([0.0]))


def test_screw_rctl_does_not_learn_to_turn_back_from_the_threads_friction():
    spec = compile_file(SCREW).controllers["RCtl"]
    assert spec.learning is not None and spec.learning.deadzone is not None
    shipped = turn_after_screwing(FuzzyLaw.from_spec(spec), 10)
    assert abs(shipped) < 0.01, shipped  # the nominal turn is 1.2 deg a cycle
    # without the dead zone the same errors wind the turn back (the cell: -1.05 deg a cycle at
    # step 25 and a screw-in too slow to finish)
    plain = dataclasses.replace(spec, learning=dataclasses.replace(spec.learning, deadzone=None))
    wound = turn_after_screwing(FuzzyLaw.from_spec(plain), 10)
    assert wound < -0.15, wound
