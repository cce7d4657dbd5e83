"""Property: whatever a run logs (step lengths, values, phases, sparse controllers) reads back."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from skilllang.cell.api import BodyPose
from skilllang.record import ArmFrame, CycleFrame, Recorder, load_recording

NS = 1e-9
values = st.floats(allow_nan=False, allow_infinity=False, width=64)


@st.composite
def runs(draw: st.DrawFn) -> list[list[CycleFrame]]:
    steps = []
    for p in range(draw(st.integers(1, 3))):
        n = draw(st.integers(1, 12))
        dts = draw(st.lists(st.integers(1, 50), min_size=n, max_size=n))  # ms
        times = (np.cumsum(dts) - dts[0]) / 1000.0
        phase = 0
        frames = []
        for k in range(n):
            phase += draw(st.integers(0, 1))
            wrench = np.array(draw(st.lists(values, min_size=6, max_size=6)))
            outputs = {"z": draw(values)}
            if draw(st.booleans()):
                outputs["rot"] = draw(values)
            arm = ArmFrame(wrench, np.zeros(6), wrench.copy(), np.zeros(3), draw(values), outputs)
            pose = BodyPose(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
            frames.append(
                CycleFrame(float(times[k]), p, phase, f"p{phase}", {"bolt_hand": arm}, {"b": pose})
            )
        steps.append(frames)
    return steps


@settings(max_examples=25, deadline=None)
@given(steps=runs())
def test_logged_cycles_read_back_exactly(steps: list[list[CycleFrame]]) -> None:
    frames = [f for step in steps for f in step]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "p.rrd"
        with Recorder(path, {"n": len(frames)}) as rec:
            for p, step in enumerate(steps):
                for f in step:
                    rec.log_cycle(f)
                if p < len(steps) - 1:  # the last step is closed without end_practice
                    rec.end_practice(p, {}, {"bolt_hand.z": float(p)}, [])
        out = load_recording(path)
        for j, axis in enumerate("xyz"):
            fx = out.scalars(f"arms/bolt_hand/force/{axis}")
            np.testing.assert_array_equal(
                fx.values, [f.arms["bolt_hand"].wrench[j] for f in frames]
            )
            np.testing.assert_allclose(fx.sim_time, [f.time for f in frames], atol=NS, rtol=0)
            np.testing.assert_array_equal(fx.practice, [f.practice for f in frames])
            assert np.all(np.diff(fx.run_time) > 0)
        wrist = out.scalars("arms/bolt_hand/wrist_angle").values
        np.testing.assert_array_equal(wrist, [f.arms["bolt_hand"].wrist_angle for f in frames])
        rot = [f for f in frames if "rot" in f.arms["bolt_hand"].outputs]
        if rot:
            got = out.scalars("controllers/rot/output")
            np.testing.assert_array_equal(
                got.values, [f.arms["bolt_hand"].outputs["rot"] for f in rot]
            )
            np.testing.assert_array_equal(got.practice, [f.practice for f in rot])
        else:
            assert "controllers/rot/output" not in out.entity_paths()
        changes = [
            (f.practice, f.phase_index)
            for prev, f in zip([None, *frames], frames, strict=False)
            if prev is None or (prev.practice, prev.phase_index) != (f.practice, f.phase_index)
        ]
        assert [(c.practice, c.phase_index) for c in out.phases()] == changes
        assert out.mse_force() == (
            {"bolt_hand.z": {p: float(p) for p in range(len(steps) - 1)}} if len(steps) > 1 else {}
        )
