"""The captured manager step (CUDA graphs) computes what the eager step computes.

CUDA graphs exist only on a GPU: CI on the cpu skips this file; COORDEX_TEST_DEVICE=cuda:0 runs it.
"""

from __future__ import annotations

import os

import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg

DEVICE = os.environ.get("COORDEX_TEST_DEVICE", "cpu")
pytestmark = pytest.mark.skipif(not DEVICE.startswith("cuda"), reason="CUDA graphs need COORDEX_TEST_DEVICE=cuda:N")

NUM_ENVS = 64


def make_env(capture: bool) -> ManagerBasedRlEnv:
  cfg = make_task_cfg("G1Velocity")
  cfg.scene.num_envs = NUM_ENVS
  cfg.device = DEVICE
  cfg.capture_managers = capture
  # Short episodes, so that resets (eager, between the two graphs) happen inside the test.
  cfg.episode_length_s = 0.5
  return ManagerBasedRlEnv(cfg)


def _actions(steps: int, dim: int) -> list[torch.Tensor]:
  gen = torch.Generator().manual_seed(3)
  return [0.5 * torch.randn(NUM_ENVS, dim, generator=gen).to(DEVICE) for _ in range(steps)]


def test_captured_step_matches_eager_step_through_resets():
  captured, eager = make_env(capture=True), make_env(capture=False)
  actions = _actions(60, captured.action_manager.action_dim)
  resets = 0
  for i, action in enumerate(actions):
    out_c = captured.step(action)
    out_e = eager.step(action)
    for group in out_c[0]:
      torch.testing.assert_close(out_c[0][group], out_e[0][group], rtol=1e-5, atol=1e-5, msg=f"obs {group}, step {i}")
    torch.testing.assert_close(out_c[1], out_e[1], rtol=1e-5, atol=1e-6, msg=f"reward, step {i}")
    assert torch.equal(out_c[2], out_e[2]) and torch.equal(out_c[3], out_e[3]), f"dones differ at step {i}"
    resets += int((out_c[2] | out_c[3]).sum())
  assert captured._score_graph.captured and captured._observe_graph.captured
  assert resets > NUM_ENVS, "the episodes were meant to end and reset during the test"
  torch.testing.assert_close(captured.reward_manager.episode_sums, eager.reward_manager.episode_sums)


def test_results_of_a_captured_step_survive_the_next_step():
  env = make_env(capture=True)
  zeros = torch.zeros(NUM_ENVS, env.action_manager.action_dim, device=DEVICE)
  for _ in range(4):
    env.step(zeros)
  obs, reward, *_ = env.step(zeros)
  kept_obs, kept_reward = obs["actor"].clone(), reward.clone()
  env.step(zeros)
  assert torch.equal(obs["actor"], kept_obs) and torch.equal(reward, kept_reward)


def test_nan_in_one_world_is_caught_inside_the_captured_step():
  env = make_env(capture=True)
  zeros = torch.zeros(NUM_ENVS, env.action_manager.action_dim, device=DEVICE)
  for _ in range(4):
    env.step(zeros)
  assert env._score_graph.captured
  env.sim.qvel[5, 7] = float("nan")
  obs, reward, terminated, time_outs, extras = env.step(zeros)
  assert terminated[5] and not time_outs[5] and reward[5] == 0.0
  assert all(torch.isfinite(group).all() for group in obs.values())
  assert torch.isfinite(env.sim.qvel).all()
  assert extras["log"]["Sim/nonfinite_worlds"] == 1.0
