"""OpenFridge on the CPU with untrained priors of the real layouts: the 629-d observation, the door terms
and the held-open counter on hand-built states (door angle and speed written, fingertip contact written
into the sensors), hand-far, and the train -> eval chain with its metrics."""

from __future__ import annotations

import json
import math

import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.mdp import manipulation
from coordex.train.evaluate import evaluate
from coordex.train.overrides import apply_overrides
from coordex.train.runner import train
from coordex_tasks.loco_manipulation import ACTOR_GROUPS
from coordex_tasks.openfridge.openfridge_env_cfg import DOOR, HAND


def _overrides(priors, num_envs: int = 2) -> list[str]:
  return [f"scene.num_envs={num_envs}", "device=cpu", f"actions.body.prior={priors['body']}",
          f"actions.hand.prior={priors['hand']}"]


@pytest.fixture(scope="module")
def env(tiny_priors) -> ManagerBasedRlEnv:
  env = ManagerBasedRlEnv(apply_overrides(make_task_cfg("OpenFridge"), _overrides(tiny_priors)))
  env.reset()
  return env


def _restart(env) -> None:
  everyone = torch.arange(env.num_envs)
  env._reset_idx(everyone)
  env.termination_manager.reset(everyone)
  env.sim.forward()
  env.state_cache.clear()


def _door(env, angles, speeds) -> None:
  fridge = env.scene["fridge"]
  env.sim.qpos[:, fridge.joint_qpos_adr[0]] = torch.tensor(angles)
  env.sim.qvel[:, fridge.joint_dof_adr[0]] = torch.tensor(speeds)
  env.sim.forward()


def _press(env, worlds: list[bool], force: float = 3.0) -> None:
  """Write a fingertip contact on the index tip of the given worlds (after the forward that computed them)."""
  s = env.scene.sensor(HAND.tip_sensors[1])
  for w, on in enumerate(worlds):
    env.sim.sensordata[w, s.adr : s.adr + 4] = torch.tensor([1.0, 0.0, 0.0, force if on else 0.0])
  env.state_cache.clear()


def _rewards(env) -> dict[str, torch.Tensor]:
  env.termination_manager.compute()
  env.reward_manager.compute(env.step_dt)
  return {k: v / env.step_dt for k, v in env.reward_manager.step_values.items()}


def test_the_observation_is_the_papers_629_and_the_critic_sees_it_without_noise(env):
  _restart(env)
  obs = env.observation_manager.compute()
  widths = {g: obs[g].shape[1] for g in ACTOR_GROUPS}
  assert widths == {"task": 4, "body_prior": 450, "hand_prior": 66, "last_action": 28, "hand_object": 24,
                    "objects": 29, "body_prior_mean": 16, "hand_prior_mean": 12}
  assert sum(widths.values()) == 629 and obs["critic"].shape[1] == 629
  cfgs = env.observation_manager.group_cfgs
  saved = {g: cfgs[g].enable_corruption for g in env.observation_manager.groups}
  for group in saved:
    cfgs[group].enable_corruption = False
  for _ in range(5):
    obs = env.observation_manager.compute()
  for group, value in saved.items():
    cfgs[group].enable_corruption = value
  torch.testing.assert_close(torch.cat([obs[g] for g in ACTOR_GROUPS], dim=1), obs["critic"])


def test_the_handle_point_swings_with_the_door_in_the_robots_frame(env):
  _restart(env)
  closed = manipulation.site_pose_in(env, "fridge", "handle_grasp").clone()
  robot = env.sim.qpos[0, :3]
  site = env.sim.site_xpos[0, env.scene["fridge"].site_index("handle_grasp")][0]
  # With the robot near identity yaw, the handle sits about where world offsets say: 40 cm ahead.
  assert float(closed[0, 0]) == pytest.approx(float(site[0] - robot[0]), abs=0.02)
  assert 0.3 < float(closed[0, 0]) < 0.5
  _door(env, [math.pi / 2] * 2, [0.0, 0.0])
  env.state_cache.clear()
  opened = manipulation.site_pose_in(env, "fridge", "handle_grasp")
  assert float(opened[0, 0]) < float(closed[0, 0]) - 0.3  # the door swung toward the robot
  assert float(torch.linalg.norm(opened[0, 3:6] - closed[0, 3:6])) > 1.0  # and the handle turned with it


def test_door_terms_pay_only_with_contact_and_the_counter_unlocks_success(env):
  _restart(env)
  _door(env, [math.radians(70.0)] * 2, [0.5, 0.5])
  _press(env, [True, False])
  r = _rewards(env)
  assert float(r["door_open_amount"][0]) == pytest.approx(30.0) and float(r["door_open_amount"][1]) == 0.0
  assert float(r["door_open_progress"][0]) == pytest.approx(20.0) and float(r["door_open_progress"][1]) == 0.0
  assert float(r["thumb_contact"].abs().sum()) == 0.0  # the index pressed, not the thumb
  torch.testing.assert_close(r["fingertip_contact"], torch.tensor([15.0 * 0.2, 0.0]))
  assert float(r["success"].abs().sum()) == 0.0  # held one step, not 30
  for _ in range(DOOR.held_steps - 2):
    _press(env, [True, False])
    r = _rewards(env)
  assert float(r["success"][0]) == 0.0
  _press(env, [True, False])
  r = _rewards(env)  # the 30th held step
  assert float(r["success"][0]) == pytest.approx(1000.0) and float(r["success"][1]) == 0.0
  assert float(r["door_held_open"][0]) == pytest.approx(100.0 * min(1.0, DOOR.held_steps * env.step_dt))
  # Below 60 degrees the held-open time stays, the success does not.
  _door(env, [math.radians(50.0)] * 2, [-0.5, -0.5])
  _press(env, [True, False])
  r = _rewards(env)
  assert float(r["success"][0]) == 0.0 and float(r["door_held_open"][0]) > 0.0
  torch.testing.assert_close(r["door_closing"], torch.tensor([-20.0, -20.0]))
  # Let go: the held-open reward stops at once, the success counter keeps its 31 steps.
  _press(env, [False, False])
  r = _rewards(env)
  assert float(r["door_held_open"][0]) == 0.0
  _door(env, [math.radians(70.0)] * 2, [0.0, 0.0])
  _press(env, [True, False])
  r = _rewards(env)  # held again: success at once (counter 32), the reward starts over from one step
  assert float(r["success"][0]) == pytest.approx(1000.0)
  assert float(r["door_held_open"][0]) == pytest.approx(100.0 * env.step_dt)


def test_backing_away_pays_with_contact_and_letting_go_ends_the_episode(env):
  _restart(env)
  robot = env.scene["robot"]
  env.sim.qvel[:, robot.root_dof_adr] = -0.2  # 0.2 m/s backward (the robot faces +x)
  env.sim.forward()
  _press(env, [True, False])
  r = _rewards(env)
  assert float(r["backward_progress"][0]) == pytest.approx(20.0, rel=0.05) and float(r["backward_progress"][1]) == 0.0
  assert not env.termination_manager.term_values["hand_far"].any()
  env.sim.qpos[1, robot.root_qpos_adr] -= 0.5  # world 1 half a metre back, its hand with it
  env.sim.forward()
  env.state_cache.clear()
  env.termination_manager.compute()
  assert env.termination_manager.term_values["hand_far"].tolist() == [False, True]


def test_train_then_evaluate_reports_the_door_metrics(tiny_priors, tmp_path):
  overrides = [*_overrides(tiny_priors), "agent.max_iterations=1", "agent.num_steps_per_env=8", "episode_length_s=0.5"]
  run = train(apply_overrides(make_task_cfg("OpenFridge"), overrides), overrides, log_root=tmp_path, export_onnx=False)
  checkpoint = sorted(run.glob("model_*.pt"))[-1]
  info = json.loads((run / "task.json").read_text())
  result = evaluate(apply_overrides(make_task_cfg("OpenFridge"), overrides), checkpoint, info, episodes=2)
  assert set(result.terminations) == {"time_out", "fall", "hand_far"}
  assert {"success", "max_door_angle", "final_door_angle", "held_open_s", "backward_distance"} <= set(result.metrics)
  assert result.success_rate == result.metrics["success"] == 0.0
  assert 0.0 <= result.metrics["max_door_angle"] < 5.0  # nobody opened it in 0.5 s


def test_a_successful_episode_does_not_pay_the_time_out(env):
  _restart(env)
  env.metrics_manager.reset(torch.arange(env.num_envs))
  _door(env, [math.radians(61.0), 0.0], [0.0, 0.0])  # no hand_far: both handles within 0.6 m of the palms
  for _ in range(DOOR.held_steps):
    _press(env, [True, False])
    _rewards(env)
    env.metrics_manager.compute()
  assert env.metrics_manager.sums["success"].tolist() == [1.0, 0.0]
  env.episode_length_buf[:] = env.max_episode_length
  _press(env, [True, False])
  r = _rewards(env)
  assert env.termination_manager.time_outs.all()
  torch.testing.assert_close(r["time_out"], torch.tensor([0.0, -20.0]))
