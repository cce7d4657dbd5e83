"""tests/ground_truth.py's judgement of the screwing stages: what counts as "one turn into the
thread" and "in the hole's mouth", from the cell's thread diagnostics (docs/thread.md)."""

from __future__ import annotations

from ground_truth import THREAD, StepTrace, run_with_truth, truth


def diagnostics(state: str, engaged_turns: float, held: bool) -> dict[str, float]:
    """End diagnostics of a screwing step, as the cell reports them (the keys truth reads)."""
    return {"thread_state": THREAD[state], "thread.engaged_turns": engaged_turns,
            "thread.turns": engaged_turns - 1.0, "thread.depth": 0.003 * engaged_turns,
            "bolt_hand.holding": float(held)}


def judged(task: str, state: str, engaged_turns: float, held: bool = True) -> bool:
    return truth(task, StepTrace(), diagnostics(state, engaged_turns, held), {}).done


def test_into_thread_counts_the_turns_from_where_the_thread_engaged() -> None:
    # engaged_turns counts from a turn before the angle at which the bolt engages: it reads 1
    # the moment the bolt engages, so 1.55 is half a turn in, not one and a half
    assert judged("into_thread", "engaged", 2.0)
    assert judged("into_thread", "engaged", 1.85)
    assert not judged("into_thread", "engaged", 1.55)
    assert not judged("into_thread", "engaged", 1.0)  # just engaged
    assert not judged("into_thread", "jammed", 2.0)


def test_into_thread_and_the_stages_need_the_bolt_still_in_the_hand() -> None:
    assert not judged("into_thread", "engaged", 2.0, held=False)
    for stage in ("thread_hold", "small_turns"):
        assert judged(stage, "on_start", 0.0)
        assert judged(stage, "engaged", 1.2)
        assert not judged(stage, "on_start", 0.0, held=False)
        assert not judged(stage, "free", 0.0)
    # a seated bolt is screwed in, whoever holds it
    assert judged("screw", "seated", 5.5, held=False)


def test_a_bolt_lost_half_a_turn_into_the_thread_is_not_one_turn_in() -> None:
    """Grip 3.95 N, seed 1: the screw-in's push slips the bolt out of the hand half a turn
    after it engaged (the step fails, lost part); the thread keeps it engaged, so
    engaged_turns read 1.55, which the old bar (> 0.8) took for a turn in: a false failure.
    (At 4 N the bolt lost after the first re-grasp falls out of the thread on every seed since
    the jaws close on the same place of the head; at 3.95 N it stays engaged on seeds 0-7.)"""
    result, truths = run_with_truth("screw", 1, {"grip_force_n": 3.95}, practice=1)
    (step,), (judgement,) = result.practice, truths
    d = step.diagnostics
    assert not step.success and "lost part" in str(step.cause)
    assert d["thread_state"] == THREAD["engaged"] and 1.3 < d["thread.engaged_turns"] < 1.8
    assert not judgement.done, judgement.why
    assert "not held" in judgement.why
