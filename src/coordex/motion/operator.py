"""The scripted operator: what a teleoperating person would give the robot, frame by frame.

Each control step an operator reads the simulated world and returns, per world, (a) a base-velocity
command for the leg controller, (b) a palm pose target in the world frame, which the arm IK turns
into arm joint targets, and (c) finger joint targets. Tasks write operators as small state
machines (`coordex_tasks.demos`); the recorder (`coordex.motion.recorder`) runs them.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class OperatorOutput:
  """One control step of operator input for all worlds."""

  base_velocity: np.ndarray
  """(N, 3) forward, lateral [m/s] and yaw rate [rad/s] in the base frame."""
  palm_pos: np.ndarray
  """(N, 3) palm target position, world frame."""
  palm_quat: np.ndarray
  """(N, 4) palm target orientation (w, x, y, z), world frame."""
  fingers: np.ndarray
  """(N, F) finger joint targets."""


class Operator(abc.ABC):
  """A per-task state machine over N worlds. Subclasses keep their per-world state in arrays.

  `phases` names the phase numbers; one of them is "failed", which `fail` enters."""

  phases: tuple[str, ...] = ("failed",)

  def __init__(self, env: Any, seed: int):
    self.env = env
    self.num_worlds = env.num_envs
    self.rngs = [np.random.default_rng([seed, w]) for w in range(self.num_worlds)]
    self.success = np.zeros(self.num_worlds, bool)
    """Worlds whose task condition has been met (and stays met until the clip ends)."""
    self.finished = np.zeros(self.num_worlds, bool)
    """Worlds whose demonstration is over (success plus its closing frames, or given up)."""
    self.success_step = np.full(self.num_worlds, -1)
    """Step at which the success condition was first met."""
    self.end_step = np.full(self.num_worlds, -1)
    """Last step of the clip (success plus closing frames)."""
    self.phase = np.zeros(self.num_worlds, int)
    self.phase_start = np.zeros(self.num_worlds, int)
    """Step at which each world entered its phase."""
    self.failure = [""] * self.num_worlds
    """Why a world's attempt was given up ('' while it goes on or succeeded)."""

  @abc.abstractmethod
  def place(self) -> None:
    """Randomize this attempt's layout in every world (object poses, robot start) before the first frame."""

  @abc.abstractmethod
  def step(self, t: int) -> OperatorOutput:
    """Read the worlds after step t and give the input for the next one; update success and finished."""

  def describe_phases(self) -> tuple[str, ...]:
    """Names of the phase numbers, for logs."""
    return self.phases

  def enter(self, w: int, phase: int, t: int) -> None:
    """World w enters `phase` at step t."""
    self.phase[w] = phase
    self.phase_start[w] = t

  def fail(self, w: int, t: int, reason: str) -> None:
    """Give up world w's attempt at step t; `reason` goes into the report."""
    self.failure[w] = f"{reason} at {t * self.env.step_dt:.2f} s"
    self.enter(w, self.phases.index("failed"), t)

  def meta(self, world: int) -> dict[str, Any]:
    """What this world's attempt drew (speeds, offsets, timings), stored in the clip's meta."""
    return {}
