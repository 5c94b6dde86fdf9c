"""Scripted term functions and small helpers shared by the manager tests.

Scripted terms (constants, episode-step ramps, endings at a given step) make every expected value
computable by hand, so each test compares against a number rather than against the code under test.
"""

from __future__ import annotations

import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.scene import ActuatorCfg

NUM_ENVS = 4



# --------------------------------------------------------------------------------------------------
# helpers


def cartpole_cfg(num_envs: int = NUM_ENVS, **fields):
  """Cartpole without its random reset event: worlds start exactly upright and at rest, so with zero
  actions nothing moves, nothing fails, and no torch RNG is drawn at resets."""
  cfg = make_task_cfg("Cartpole")
  cfg.scene.num_envs = num_envs
  cfg.events = None
  for name, value in fields.items():
    setattr(cfg, name, value)
  return cfg


def zero_action(env: ManagerBasedRlEnv) -> torch.Tensor:
  return torch.zeros(env.num_envs, env.action_manager.action_dim)


def run(env: ManagerBasedRlEnv, steps: int):
  out = None
  for _ in range(steps):
    out = env.step(zero_action(env))
  return out


def with_hinge_actuator(cfg):
  """Give the pole hinge a PD actuator too (the task only drives the cart), so actuator ids 0 and 1 exist."""
  entity = cfg.scene.entities["cartpole"]
  entity.actuators = entity.actuators + (ActuatorCfg(joint_names=("hinge",), stiffness=2.0, damping=0.2),)
  return cfg


# Term functions -----------------------------------------------------------------------------------


def const_obs(env, value: float, dim: int = 1) -> torch.Tensor:
  return torch.full((env.num_envs, dim), float(value))


def step_obs(env) -> torch.Tensor:
  # +1 so the first frame of an episode differs from the zeros a fresh history buffer holds.
  return (env.episode_length_buf.float() + 1.0)[:, None]


def signed_step_obs(env) -> torch.Tensor:
  s = env.episode_length_buf.float() + 1.0
  return torch.stack([s, -s], dim=1)


def flat_obs(env) -> torch.Tensor:
  return torch.zeros(env.num_envs)


def too_many_rows_obs(env) -> torch.Tensor:
  return torch.zeros(env.num_envs + 1, 2)


def const_value(env, value: float) -> torch.Tensor:
  return torch.full((env.num_envs,), float(value))


def step_value(env) -> torch.Tensor:
  return env.episode_length_buf.float()


def env_index_value(env) -> torch.Tensor:
  return torch.arange(env.num_envs, dtype=torch.float32)


def must_not_run(env) -> torch.Tensor:
  raise AssertionError("a zero-weight reward term must not be evaluated")


def envs_at_step(env, env_ids: tuple[int, ...], at_step: int) -> torch.Tensor:
  """True for the listed envs once their episode reaches at_step: a scripted, deterministic ending."""
  hit = torch.zeros(env.num_envs, dtype=torch.bool)
  ids = list(env_ids)
  hit[ids] = env.episode_length_buf[ids] >= at_step
  return hit


def float_flags(env) -> torch.Tensor:
  return torch.zeros(env.num_envs)


def record_call(env, env_ids: torch.Tensor, calls: list) -> None:
  calls.append((env.common_step_counter, env_ids.tolist()))


def step_counter_curriculum(env, env_ids: torch.Tensor, calls: list) -> float:
  calls.append(env_ids.tolist())
  return float(env.common_step_counter)


def silent_curriculum(env, env_ids: torch.Tensor) -> None:
  return None


