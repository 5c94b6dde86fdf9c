"""rsl-rl 5.5 VecEnv adapter: observation groups as a TensorDict, time-outs in extras."""

from __future__ import annotations

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from coordex.envs.rl_env import ManagerBasedRlEnv


class RslRlVecEnv(VecEnv):
  def __init__(self, env: ManagerBasedRlEnv):
    self.env = env
    self.num_envs = env.num_envs
    self.num_actions = env.action_manager.action_dim
    self.max_episode_length = env.max_episode_length
    self.device = env.device
    self.cfg = env.cfg

  @property
  def episode_length_buf(self) -> torch.Tensor:
    return self.env.episode_length_buf

  @episode_length_buf.setter
  def episode_length_buf(self, value: torch.Tensor) -> None:
    # rsl-rl randomizes initial episode lengths by assigning a new tensor.
    self.env.episode_length_buf.copy_(value)

  def _as_tensordict(self, obs: dict[str, torch.Tensor]) -> TensorDict:
    return TensorDict(obs, batch_size=[self.num_envs], device=self.device)

  def get_observations(self) -> TensorDict:
    return self._as_tensordict(self.env.obs)

  def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
    obs, reward, terminated, time_outs, extras = self.env.step(actions)
    dones = (terminated | time_outs).to(torch.long)
    return self._as_tensordict(obs), reward, dones, extras

  def close(self) -> None:
    self.env.close()
