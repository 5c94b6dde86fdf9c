"""A world whose physics blows up is ended and reset; the others and the learner never see it."""

from __future__ import annotations

import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg


def make_env(num_envs: int = 4) -> ManagerBasedRlEnv:
  cfg = make_task_cfg("Cartpole")
  cfg.scene.num_envs = num_envs
  cfg.device = "cpu"
  return ManagerBasedRlEnv(cfg)


def test_injected_nan_in_one_world_is_caught_and_that_world_reset():
  env = make_env()
  zeros = torch.zeros(env.num_envs, env.action_manager.action_dim)
  for _ in range(5):
    env.step(zeros)
  before = env.episode_length_buf.clone()
  env.sim.qvel[2, 1] = float("nan")
  obs, reward, terminated, time_outs, extras = env.step(zeros)

  assert terminated.tolist() == [False, False, True, False]
  assert not time_outs[2], "a blown-up world must not be bootstrapped as a time-out"
  assert reward[2] == 0.0 and torch.isfinite(reward).all()
  assert all(torch.isfinite(group).all() for group in obs.values())
  assert torch.isfinite(env.sim.qpos).all() and torch.isfinite(env.sim.qvel).all()
  assert env.episode_length_buf[2] == 0
  assert torch.equal(env.episode_length_buf[[0, 1, 3]], before[[0, 1, 3]] + 1)
  assert extras["log"]["Sim/nonfinite_worlds"] == 1.0
  # The blown-up world's terms were NaN: they must not leak into the episode logs.
  assert all(torch.isfinite(torch.as_tensor(v)).all() for v in extras["log"].values())
  assert any(k.startswith("Episode_Reward/") for k in extras["log"]) and "Metrics/pole_angle" in extras["log"]
  assert env.sim_faults == {"nonfinite": 1, "overflow": 0}


def test_healthy_worlds_are_unaffected_by_a_neighbour_blowing_up():
  torch.manual_seed(0)
  env = make_env()
  torch.manual_seed(0)
  twin = make_env()
  zeros = torch.zeros(env.num_envs, env.action_manager.action_dim)
  for _ in range(3):
    env.step(zeros)
    twin.step(zeros)
  env.sim.qpos[1, 1] = float("inf")
  env.step(zeros)
  twin.step(zeros)
  healthy = [0, 2, 3]
  # Cartpole episodes are long enough that no healthy world resets in these few steps.
  assert torch.equal(env.sim.qpos[healthy], twin.sim.qpos[healthy])
  assert torch.equal(env.sim.qvel[healthy], twin.sim.qvel[healthy])


def test_a_steps_results_are_its_own_after_the_next_step():
  env = make_env()
  zeros = torch.zeros(env.num_envs, env.action_manager.action_dim)
  obs, reward, terminated, time_outs, _ = env.step(zeros)
  kept = [obs["actor"].clone(), reward.clone(), terminated.clone(), time_outs.clone()]
  env.step(zeros)
  env.step(zeros)
  for before, now in zip(kept, [obs["actor"], reward, terminated, time_outs]):
    assert torch.equal(before, now), "a later step overwrote a tensor an earlier step returned"
