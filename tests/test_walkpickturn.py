"""WalkPickTurn on the CPU with untrained priors of the real layouts: the 620-d observation, the three
stage gates on hand-built states, the stage-weighted reward, the stage-progress bonus, NoDemoRSI on and
off, and the train -> eval chain with its metrics."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from coordex import mdp
from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.managers import RewardTermCfg, term
from coordex.managers.reward_manager import RewardManager
from coordex.mdp import hand_object as ho
from coordex.train.evaluate import evaluate
from coordex.train.overrides import apply_overrides
from coordex.train.runner import train
from coordex_tasks.demos.common import finger_pose
from coordex_tasks.robots import WUJI_JOINT_NAMES, WUJI_POWER_GRASP
from coordex_tasks.walkpickturn import mdp as wpt
from coordex_tasks.loco_manipulation import ACTOR_GROUPS
from coordex_tasks.walkpickturn.walkpickturn_env_cfg import GATES, HAND


def _overrides(priors, num_envs: int = 2) -> list[str]:
  return [f"scene.num_envs={num_envs}", "device=cpu", f"actions.body.prior={priors['body']}",
          f"actions.hand.prior={priors['hand']}"]


@pytest.fixture(scope="module")
def env(tiny_priors) -> ManagerBasedRlEnv:
  env = ManagerBasedRlEnv(apply_overrides(make_task_cfg("WalkPickTurn"), _overrides(tiny_priors)))
  env.reset()
  return env


def _restart(env) -> None:
  env._reset_idx(torch.arange(env.num_envs))
  env.sim.forward()
  env.state_cache.clear()


def _settle(env) -> None:
  env.sim.qvel.zero_()
  env.sim.forward()
  env.state_cache.clear()


def _put_cube(env, world: int, pos: torch.Tensor) -> None:
  c = env.scene["cube"].root_qpos_adr
  env.sim.qpos[world, c : c + 3] = pos
  env.sim.qpos[world, c + 3 : c + 7] = torch.tensor([1.0, 0.0, 0.0, 0.0])


def _index_tip(env, world: int) -> torch.Tensor:
  return env.sim.site_xpos[world, env.scene["robot"].site_index(HAND.tip_sites[1:2])][0].clone()


def _raise_robot(env, height: float, yaw: float = 0.0) -> None:
  a = env.scene["robot"].root_qpos_adr
  env.sim.qpos[:, a + 2] += height
  env.sim.qpos[:, a + 3 : a + 7] = torch.tensor([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
  _settle(env)


def test_the_observation_is_the_papers_620_and_the_critic_sees_it_without_noise(env):
  _restart(env)
  obs = env.observation_manager.compute()
  widths = {g: obs[g].shape[1] for g in ACTOR_GROUPS}
  assert widths == {"task": 6, "body_prior": 450, "hand_prior": 66, "last_action": 28, "hand_object": 24,
                    "objects": 18, "body_prior_mean": 16, "hand_prior_mean": 12}
  assert sum(widths.values()) == 620 and obs["critic"].shape[1] == 620
  assert env.action_manager.action_dim == 16 + 12
  torch.testing.assert_close(obs["task"][:, :3], torch.tensor([[1.0, 0.0, 0.0]] * 2))  # stage 0 one-hot
  cfgs = env.observation_manager.group_cfgs
  saved = {g: cfgs[g].enable_corruption for g in env.observation_manager.groups}
  for group in saved:
    cfgs[group].enable_corruption = False
  for _ in range(5):
    obs = env.observation_manager.compute()
  for group, value in saved.items():
    cfgs[group].enable_corruption = value
  torch.testing.assert_close(torch.cat([obs[g] for g in ACTOR_GROUPS], dim=1), obs["critic"])


def test_stage_zero_gate_wants_the_open_hand_just_above_the_cube(env):
  _restart(env)
  points = ho.hand_points(env, HAND)
  _put_cube(env, 0, points[0].mean(dim=0) - torch.tensor([0.0, 0.0, 0.15]))  # 15 cm under the hand
  _put_cube(env, 1, points[1].mean(dim=0) - torch.tensor([0.0, 0.25, 0.15]))  # and 25 cm to the side
  _settle(env)
  assert wpt.hand_prepared(env, HAND, GATES, WUJI_JOINT_NAMES).tolist() == [True, False]
  assert wpt.foot_stagger(env, GATES.feet).max() < 1e-3  # the default stance
  # Closing the fingers: the hand is no longer open.
  robot = env.scene["robot"]
  closed = torch.as_tensor(finger_pose(WUJI_POWER_GRASP, np.zeros(20)), dtype=torch.float32)
  env.sim.qpos[0, robot.joint_qpos_adr[robot.joint_columns(WUJI_JOINT_NAMES).index]] = closed
  _settle(env)
  assert not bool(wpt.hand_prepared(env, HAND, GATES, WUJI_JOINT_NAMES)[0])


def test_lift_and_turn_gates_and_the_nearest_fingertip_grasp(env):
  _restart(env)
  _raise_robot(env, 0.25)  # the hanging hand 25 cm higher: a cube in it is lifted
  for w in range(2):
    _put_cube(env, w, _index_tip(env, w))  # pressed into the index fingertip
  _settle(env)
  forces = ho._forces(env, HAND)
  assert bool((forces[:, 1] > 1.0).all()) and bool((forces[:, 0] <= 1.0).all())  # index yes, thumb no
  # WalkPickTurn's predicate (one fingertip, the nearest within 8 cm) holds; WalkGrab's (thumb + 2) does not.
  walkgrab_rule = dataclasses.replace(HAND, grasp_distance=0.10, grasp_distance_reduce="mean", min_contacts=2,
                                      require_thumb=True)
  assert ho.grasped(env, HAND).all() and not ho.grasped(env, walkgrab_rule).any()
  assert bool((ho.lift(env, HAND) > GATES.min_lift).all())
  stages = torch.tensor([1, 2])
  assert wpt.stage_gate(env, stages, HAND, GATES, WUJI_JOINT_NAMES).tolist() == [True, False]  # still facing +x
  _restart(env)
  _raise_robot(env, 0.25, yaw=math.pi - 0.2)  # turned, 0.2 rad short of the target heading
  for w in range(2):
    _put_cube(env, w, _index_tip(env, w))
  _settle(env)
  assert wpt.heading_error(env, GATES.target_heading) == pytest.approx(0.2, abs=1e-4)
  assert wpt.stage_gate(env, stages, HAND, GATES, WUJI_JOINT_NAMES).tolist() == [True, True]
  # The success wants the stages done in order: the same held, turned cube counts only past stage 2.
  term = env.command_manager.terms["stage"]
  term.stage[:] = torch.tensor([0, 3])
  assert wpt.success_reward(env, HAND, GATES).tolist() == [0.0, 1.0]
  term.stage[:] = 0


def test_rewards_count_only_in_their_stages_and_past_the_last_as_in_it(env):
  _restart(env)
  term = env.command_manager.terms["stage"]
  _raise_robot(env, 0.25)
  for w in range(2):
    _put_cube(env, w, _index_tip(env, w))
  _settle(env)
  term.stage[:] = torch.tensor([0, 1])
  env.reward_manager.compute(env.step_dt)
  r = env.reward_manager.step_values
  for name in ("hand_object_distance", "lift_height", "hold_object"):  # stages 1-2
    assert float(r[name][0]) == 0.0 and float(r[name][1]) > 0.0, name
  for name in ("keep_hand_open", "hand_target_pose"):  # stage 0
    assert float(r[name][0]) > 0.0 and float(r[name][1]) == 0.0, name
  assert float(r["upright"][0]) > 0.0 and float(r["upright"][1]) > 0.0  # every stage
  term.stage[:] = torch.tensor([2, 3])  # 3: the turn is done; stage 2's terms go on counting
  env.reward_manager.compute(env.step_dt)
  r = env.reward_manager.step_values
  assert float(r["turn_alignment"][0]) < 0.0 and r["turn_alignment"][0] == r["turn_alignment"][1]
  assert float(r["heading_to_object"].abs().sum()) == 0.0


def test_a_stage_entry_pays_the_progress_bonus_once_and_rsi_off_starts_every_episode_at_stage_zero(env):
  _restart(env)
  term = env.command_manager.terms["stage"]
  gate = term.cfg.gate
  zero = torch.zeros(env.num_envs, env.action_manager.action_dim)
  try:
    term.cfg.gate = lambda env, stage, **_: torch.tensor([True, False])
    env.step(zero)  # world 0's stage 0 completes at the end of this step
    term.cfg.gate = lambda env, stage, **_: torch.zeros(2, dtype=torch.bool)
    env.step(zero)
    assert term.stage.tolist() == [1, 0]
    torch.testing.assert_close(env.reward_manager.step_values["stage_progress"], torch.tensor([500.0 * env.step_dt, 0.0]))
    env.step(zero)
    assert env.reward_manager.step_values["stage_progress"].tolist() == [0.0, 0.0]
  finally:
    term.cfg.gate = gate
  # A stored stage-1 snapshot (this world's own state, moved 0.3 m): RSI writes it back exactly; with
  # rsi off, every start is stage 0.
  snapshot_q, snapshot_v = env.sim.qpos[0].clone(), env.sim.qvel[0].clone()
  snapshot_q[env.scene["robot"].root_qpos_adr] += 0.3
  saved = {k: getattr(term, k).clone() for k in ("qpos_buffer", "qvel_buffer", "fill", "unlocked", "successes",
                                                  "attempts", "attempts_total", "consolidating")}
  try:
    term.qpos_buffer[1, :] = snapshot_q
    term.qvel_buffer[1, :] = snapshot_v
    term.fill[1], term.unlocked[1], term.attempts_total[1] = 5, True, 1000.0
    term.successes[0], term.attempts[0] = 100.0, 100.0  # stage 0 mastered: stage 1 gets most resets (0.59)
    torch.manual_seed(0)
    drawn = 0
    for _ in range(10):
      env._reset_idx(torch.arange(2))
      for w in (term.stage == 1).nonzero().squeeze(-1).tolist():
        torch.testing.assert_close(env.sim.qpos[w], snapshot_q)
        drawn += 1
    assert drawn > 0
    term.cfg.rsi = False
    for _ in range(10):
      env._reset_idx(torch.arange(2))
      assert term.stage.tolist() == [0, 0]
  finally:
    term.cfg.rsi = True
    for k, v in saved.items():
      getattr(term, k).copy_(v)


def test_staged_rewards_need_a_stage_command_and_real_stages(env):
  @dataclass
  class Rewards:
    alive: RewardTermCfg = term(RewardTermCfg, func=mdp.is_alive, stages=(0, 3))

  with pytest.raises(ValueError, match=r"stages \[3\] do not exist; the task has stages 0..2"):
    RewardManager(Rewards(), env)
  bare = SimpleNamespace(num_envs=2, device=env.device, command_manager=SimpleNamespace(terms={}))
  with pytest.raises(ValueError, match="has no stage command"):
    RewardManager(Rewards(), bare)


def test_evaluation_starts_every_episode_at_stage_zero(monkeypatch):
  import coordex.train.evaluate as evaluation

  seen = {}

  class Built(Exception):
    pass

  def capture(cfg):
    seen["rsi"] = cfg.commands.stage.rsi
    raise Built

  monkeypatch.setattr(evaluation, "ManagerBasedRlEnv", capture)
  cfg = make_task_cfg("WalkPickTurn")
  assert cfg.commands.stage.rsi
  with pytest.raises(Built):
    evaluate(cfg, None, None, episodes=1)
  assert seen["rsi"] is False and cfg.commands.stage.rsi  # the caller's config is left as it was


def test_train_then_evaluate_reports_stages_success_and_drop(tiny_priors, tmp_path):
  overrides = [*_overrides(tiny_priors), "agent.max_iterations=1", "agent.num_steps_per_env=8", "episode_length_s=0.5"]
  run = train(apply_overrides(make_task_cfg("WalkPickTurn"), overrides), overrides, log_root=tmp_path,
              export_onnx=False)
  checkpoint = sorted(run.glob("model_*.pt"))[-1]
  info = json.loads((run / "task.json").read_text())
  result = evaluate(apply_overrides(make_task_cfg("WalkPickTurn"), overrides), checkpoint, info, episodes=2)
  assert result.episodes >= 2
  assert set(result.terminations) == {"time_out", "fall", "dropped"}  # success does not end an episode
  assert {"success", "max_stage", "dropped", "min_heading_error_deg", "min_tip_distance", "max_lift"} <= set(result.metrics)
  assert result.success_rate == result.metrics["success"] == 0.0  # 0.5 s: still at the start
  assert result.metrics["max_stage"] == 0.0
  assert 0.0 < result.metrics["min_heading_error_deg"] <= 180.0  # a minimum over counted steps (never the inf start)
  assert 0.0 < result.metrics["min_tip_distance"] < 2.0
