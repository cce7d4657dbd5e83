"""Control laws the interpreter drives: the skill's B-spline fuzzy controllers or a PID baseline."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from skilllang.compile.program import ControllerSpec, Program
from skilllang.fuzzy import Controller, Learner


class ControlLaw(Protocol):
    """One single-output correction law, evaluated once per control cycle."""

    spec: ControllerSpec

    def correction(self, x: np.ndarray, error: float) -> float:
        """Correction this cycle (m or rad) from the inputs `x` and the output axis' error."""
        ...

    def learn(self, x: np.ndarray, error: float, drift: float) -> None:
        """Update with this cycle's error on the previous cycle's inputs (no-op if it can't)."""
        ...

    def begin_practice(self, step: int) -> None:
        """Start a practice step, a phase or a re-grasp: clear any delayed inputs."""
        ...

    def reset_state(self) -> None:
        """Forget per-practice-step state (PID integrals); learned knowledge stays."""
        ...


def copy_controller(c: Controller, vertices: np.ndarray | None = None) -> Controller:
    """A private copy of a controller, so that learning never touches the compiled Program."""
    return Controller(c.name, c.partitions, c.vertices if vertices is None else vertices)


@dataclass
class FuzzyLaw:
    """A skill's controller with its learner (the learner exists when the skill says `learn`)."""

    spec: ControllerSpec
    controller: Controller
    learner: Learner | None = None

    @classmethod
    def from_spec(cls, spec: ControllerSpec, vertices: np.ndarray | None = None) -> FuzzyLaw:
        c = copy_controller(spec.controller, vertices)
        # a bounded rule is bounded by the map the skill wrote, and a leaking one leaks towards
        # it, also when going on from saved vertices (spec.controller holds the written ones)
        learner = (Learner(c, spec.learning, delay=1, written=spec.controller.vertices)
                   if spec.learning is not None else None)
        return cls(spec, c, learner)

    def correction(self, x: np.ndarray, error: float) -> float:
        # the single-point path bench_controller measures; its memo of x's active block also
        # serves the learner's buffer in `learn`
        return self.controller.evaluate(x)

    def learn(self, x: np.ndarray, error: float, drift: float) -> None:
        if self.learner is not None:
            self.learner.update(x, error, drift)

    def begin_practice(self, step: int) -> None:
        if self.learner is not None:
            self.learner.begin_practice(step)

    def reset_state(self) -> None:
        """Nothing per step: the vertices are what a fuzzy controller knows."""


@dataclass(frozen=True)
class PidGains:
    """Gains of one PID force loop; correction = kp*e + ki*sum(e) + kd*(e - e_prev) per cycle."""

    kp: float  # m/N (or rad/(N*m)) per cycle
    ki: float = 0.0
    kd: float = 0.0


@dataclass
class PidLaw:
    """A PID compliance loop on the force (or torque) error of the controller's output axis.

    The sign follows the cell convention (api.py): a positive correction lowers the force, so a
    positive error (force above the desired one) needs a positive correction."""

    spec: ControllerSpec
    gains: PidGains
    integral_limit: float = 50.0  # N*cycles: anti-windup bound of the integral term
    _integral: float = 0.0
    _previous: float | None = field(default=None)

    def correction(self, x: np.ndarray, error: float) -> float:
        self._integral = float(np.clip(self._integral + error, -self.integral_limit,
                                       self.integral_limit))
        derivative = 0.0 if self._previous is None else error - self._previous
        self._previous = error
        g = self.gains
        return g.kp * error + g.ki * self._integral + g.kd * derivative

    def learn(self, x: np.ndarray, error: float, drift: float) -> None:
        """A PID does not learn."""

    def begin_practice(self, step: int) -> None:
        self._previous = None

    def reset_state(self) -> None:
        self._integral = 0.0
        self._previous = None


def fuzzy_laws(
    program: Program, vertices: dict[str, np.ndarray] | None = None
) -> dict[str, ControlLaw]:
    """One FuzzyLaw per controller of the program, starting from `vertices` where given."""
    vertices = vertices or {}
    return {n: FuzzyLaw.from_spec(s, vertices.get(n)) for n, s in program.controllers.items()}


def pid_laws(program: Program, gains: dict[str, PidGains]) -> dict[str, ControlLaw]:
    """A PID loop in place of each controller that has gains."""
    return {n: PidLaw(s, gains[n]) for n, s in program.controllers.items() if n in gains}


def learned_vertices(laws: dict[str, ControlLaw]) -> dict[str, np.ndarray]:
    """Copies of the current vertices of every fuzzy law (for saving and tests)."""
    return {
        n: np.array(law.controller.vertices, copy=True)
        for n, law in laws.items()
        if isinstance(law, FuzzyLaw)
    }
