"""A check for tasks that run only kinematics after resets (sim.reset_forward="kinematics")."""

from __future__ import annotations

import torch


def assert_kinematics_reset_observes_as_full_forward(env, ids: torch.Tensor, group: str = "critic") -> None:
  """Step `env` a little, reset worlds `ids` without a forward, then check that the kinematics pass gives
  the noise-free observation `group` exactly as MuJoCo's full forward does, and that the reset worlds
  needed one (their observations before it differ)."""
  assert env.cfg.sim.reset_forward == "kinematics"
  env.reset(seed=4)
  gen = torch.Generator().manual_seed(0)
  for _ in range(5):
    env.step(0.3 * torch.randn(env.num_envs, env.action_manager.action_dim, generator=gen))
  env._reset_idx(ids, forward=False)

  def observe() -> torch.Tensor:
    env.state_cache.clear()
    return env.observation_manager.compute_group(group).clone()

  stale = observe()
  env.sim.forward_kinematics()
  kinematics = observe()
  env.sim.forward()
  full = observe()
  torch.testing.assert_close(kinematics, full, atol=1e-5, rtol=0)
  assert (stale[ids] - full[ids]).abs().amax(dim=1).min() > 1e-2
