"""WalkGrab on the CPU with untrained priors of the real layouts: the 618-d observation of tab:obs-all,
its terms on a recorded demonstration's grasp (success, hold, lift, approach), the drop, pass and
locomotion terms, the three ablations' interfaces, and the train -> eval chain with its metrics and
velocity profile."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.managers.profile import plot_profile
from coordex.mdp import hand_object as ho
from coordex.motion.clip import load_clip
from coordex.train.evaluate import evaluate
from coordex.train.overrides import apply_overrides
from coordex.train.runner import train
from coordex_tasks.demos.common import finger_pose
from coordex_tasks.robots import WUJI_JOINT_NAMES, WUJI_POWER_GRASP
from coordex_tasks.loco_manipulation import ACTOR_GROUPS
from coordex_tasks.walkgrab.walkgrab_env_cfg import HAND, SUCCESS_X

CLIP = Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab" / "walkgrab_s0_000.npz"


def _overrides(priors, num_envs: int = 2, task: str = "WalkGrab") -> list[str]:
  out = [f"scene.num_envs={num_envs}", "device=cpu"]
  cfg = make_task_cfg(task)
  for name in ("body", "hand"):
    if hasattr(getattr(cfg.actions, name), "prior"):
      out.append(f"actions.{name}.prior={priors[name]}")
  return out


@pytest.fixture(scope="module")
def env(tiny_priors) -> ManagerBasedRlEnv:
  env = ManagerBasedRlEnv(apply_overrides(make_task_cfg("WalkGrab"), _overrides(tiny_priors)))
  env.reset()
  return env


def _write_frames(env, clip, frames: list[int], ahead: tuple[float, ...] = ()) -> None:
  """World i holds the recorded robot and bottle at frames[i], moved ahead[i] m further along x (carried
  on), the fingers commanded closed; the stateful terms start a new episode."""
  everyone = torch.arange(env.num_envs)
  env.termination_manager.reset(everyone)
  env.reward_manager.reset(everyone)
  env.metrics_manager.reset(everyone)
  robot, bottle = env.scene["robot"], env.scene["bottle"]
  for w, k in enumerate(frames):
    a, b = robot.root_qpos_adr, bottle.root_qpos_adr
    shift = torch.tensor([ahead[w] if w < len(ahead) else 0.0, 0.0, 0.0])
    env.sim.qpos[w, a : a + 3] = torch.as_tensor(clip.robot.root.pos[k]) + shift
    env.sim.qpos[w, a + 3 : a + 7] = torch.as_tensor(clip.robot.root.quat[k])
    env.sim.qpos[w, robot.joint_qpos_adr] = torch.as_tensor(clip.robot.joint_pos[k])
    env.sim.qpos[w, b : b + 3] = torch.as_tensor(clip.objects["bottle"].root.pos[k]) + shift
    env.sim.qpos[w, b + 3 : b + 7] = torch.as_tensor(clip.objects["bottle"].root.quat[k])
  env.sim.qvel.zero_()
  fingers = robot.joint_actuators([robot.joint_names.index(j) for j in WUJI_JOINT_NAMES])
  env.sim.ctrl[:, fingers] = torch.as_tensor(finger_pose(WUJI_POWER_GRASP, np.zeros(20)), dtype=torch.float32)
  env.sim.forward()
  env.state_cache.clear()


def _score(env) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
  """This state's termination values and per-term rewards (weighted, x dt)."""
  env.termination_manager.compute()
  env.reward_manager.compute(env.step_dt)
  return dict(env.termination_manager.term_values), env.reward_manager.step_values


def test_the_observation_is_the_papers_618_and_the_critic_sees_it_without_noise(env):
  obs = env.observation_manager.compute()
  widths = {g: obs[g].shape[1] for g in ACTOR_GROUPS}
  assert widths == {"task": 4, "body_prior": 450, "hand_prior": 66, "last_action": 28, "hand_object": 24,
                    "objects": 18, "body_prior_mean": 16, "hand_prior_mean": 12}
  assert sum(widths.values()) == 618 and obs["critic"].shape[1] == 618
  assert env.action_manager.action_dim == 16 + 12
  # Same terms in the same order: with the actor's noise off (and its 5-frame history refilled) the
  # critic is the actor's vector.
  for group in env.observation_manager.groups:
    env.observation_manager.group_cfgs[group].enable_corruption = False
  for _ in range(5):
    obs = env.observation_manager.compute()
  torch.testing.assert_close(torch.cat([obs[g] for g in ACTOR_GROUPS], dim=1), obs["critic"])


def test_a_recorded_grasp_succeeds_and_scores_the_grasp_terms_the_start_does_not(env):
  clip = load_clip(CLIP)
  success = clip.meta["success_frame"]  # the demonstration's own success: root x > 2 m, bottle lifted
  # Carried on to 0.1 m past the task's line (0.5 m past the bottle's spot).
  ahead = SUCCESS_X + 0.1 - float(clip.robot.root.pos[success, 0])
  _write_frames(env, clip, [0, success], ahead=(0.0, ahead))
  ended, rewards = _score(env)
  assert set(ended) == {"time_out", "fall", "dropped", "passed_without_grasp"}  # success does not end it
  assert not ended["fall"].any() and not ended["dropped"].any() and not ended["passed_without_grasp"].any()
  for name in ("hold_bottle", "bottle_lift", "fingertip_contact", "grasp_force", "success"):
    assert float(rewards[name][0]) == 0.0 and float(rewards[name][1]) > 0.0, name
  assert float(rewards["hand_bottle_distance"][1]) > 10 * float(rewards["hand_bottle_distance"][0])
  d = torch.linalg.norm(ho.hand_points(env, HAND) - ho.object_pos(env, HAND)[:, None], dim=-1).mean(dim=1)
  expected = 50.0 * env.step_dt * 0.5 * (torch.exp(-8.5 * d) + torch.exp(-2.0 * d))  # both halves: near and far
  torch.testing.assert_close(rewards["hand_bottle_distance"], expected)
  distance_paid = rewards["hand_bottle_distance"].clone()
  # The power grasp wraps the fingers round towards the thumb: their pointing directions oppose it by more
  # than 90 degrees (the fingertip positions, seen from the bottle's axis, lie within about 30 degrees).
  assert float(rewards["finger_opposition"][1]) > 0.5 * 40.0 * env.step_dt
  assert float(rewards["finger_opposition"][0]) == 0.0  # the hand is far from the bottle
  assert float(rewards["forward_target"][1]) > float(rewards["forward_target"][0])
  assert float(rewards["table_contact"].abs().sum()) == 0.0
  env.metrics_manager.compute()
  assert env.metrics_manager.sums["success"].tolist() == [0.0, 1.0]  # succeeded, never fell
  assert env.metrics_manager.sums["grasp"].tolist() == [0.0, 1.0]

  # Lift gating: the same lifted bottle with the fingertip sensors silenced is not grasped, so neither
  # the lift nor the hold counts, though the bottle is still in the air.
  lifted = float(env.sim.qpos[1, env.scene["bottle"].root_qpos_adr + 2]) - HAND.rest_height
  for sensor in HAND.tip_sensors:
    s = env.scene.sensor(sensor)
    env.sim.sensordata[1, s.adr : s.adr + s.dim] = 0.0
  env.state_cache.clear()
  ended, rewards = _score(env)
  assert float(rewards["success"][1]) == 0.0 and lifted > 0.0
  assert float(rewards["bottle_lift"][1]) == 0.0 and float(rewards["hold_bottle"][1]) == 0.0
  torch.testing.assert_close(rewards["hand_bottle_distance"], distance_paid)  # distance alone, grasped or not


def test_demonstration_starts_write_recorded_frames_of_their_window_and_evaluation_turns_them_off(tiny_priors):
  cfg = apply_overrides(make_task_cfg("WalkGrab"), _overrides(tiny_priors, num_envs=6) + [
    "events.demo_start.share=1.0", "events.demo_start.window_s=[1.0,0.5]"])
  env = ManagerBasedRlEnv(cfg)
  env.reset()
  lib = next(t for t in env.event_manager.terms["reset"] if t.name == "demo_start")._instance.lib
  robot, bottle = env.scene["robot"], env.scene["bottle"]
  q = env.sim.qpos[:, robot.joint_qpos_adr]
  rows = torch.cdist(q.double(), lib.joint_pos.double()).argmin(dim=1)
  a, b = robot.root_qpos_adr, bottle.root_qpos_adr
  # Exactly the recorded frame: robot joints and root, and the bottle with it.
  assert torch.equal(q, lib.joint_pos[rows])
  assert torch.equal(env.sim.qpos[:, a : a + 7], torch.cat([lib.root_pos[rows], lib.root_quat[rows]], dim=1))
  table = lib.objects["bottle"]
  assert torch.equal(env.sim.qpos[:, b : b + 3], table["root_pos"][rows])
  assert torch.equal(env.sim.qvel[:, robot.joint_dof_adr], lib.joint_vel[rows])
  # ... from 1.0 to 0.5 s before its clip's end, not the default start 2.7-3.0 m before the bottle.
  clip = torch.searchsorted(lib.clip_start, rows, right=True) - 1
  before_end = (lib.clip_length[clip] - 1 - (rows - lib.clip_start[clip])).float() / 60.0
  assert bool(((before_end >= 0.5 - 1e-6) & (before_end <= 1.0 + 1e-6)).all()), before_end
  assert bool((env.sim.qpos[:, a] > 1.0).all())
  # Evaluation starts every episode the default way.
  evaluated = apply_overrides(cfg, list(cfg.eval_overrides))
  assert evaluated.events.demo_start.share == 0.0
  off = ManagerBasedRlEnv(apply_overrides(evaluated, ["scene.num_envs=2"]))
  off.reset()
  assert next(t for t in off.event_manager.terms["reset"] if t.name == "demo_start")._instance.lib is None
  assert bool((off.sim.qpos[:, a] < -0.6).all())
  with pytest.raises(ValueError, match=r"share=1.5 must be a probability"):
    apply_overrides(cfg, ["events.demo_start.share=1.5"])


def _starts_before_end(env, term, clip_first_frame: bool = False) -> torch.Tensor:
  """Seconds before its clip's end of the frame each world was started from (matched by its joints); with
  clip_first_frame, those of its clip's first frame instead."""
  lib = term.lib
  q = env.sim.qpos[:, env.scene["robot"].joint_qpos_adr]
  rows = torch.cdist(q.double(), lib.joint_pos.double()).argmin(dim=1)
  clip = torch.searchsorted(lib.clip_start, rows, right=True) - 1
  frame = torch.zeros_like(rows) if clip_first_frame else rows - lib.clip_start[clip]
  return (lib.clip_length[clip] - 1 - frame).float() / 60.0


def test_the_reverse_curriculum_moves_the_window_back_after_a_block_that_succeeded(tiny_priors):
  cfg = apply_overrides(make_task_cfg("WalkGrab"), _overrides(tiny_priors, num_envs=4) + [
    "events.demo_start.share=1.0", "events.demo_start.window_s=[1.0,0.5]", "events.demo_start.advance_s=0.5",
    "events.demo_start.advance_episodes=6", "events.demo_start.advance_success=0.5"])
  env = ManagerBasedRlEnv(cfg)
  term = next(t for t in env.event_manager.terms["reset"] if t.name == "demo_start")._instance
  success = env.metrics_manager.sums["success"]
  success.fill_(1.0)
  env.reset()  # episodes of no step (as the construction's resets) are not counted
  assert int(term.shift) == 0 and bool((term.start_shift == 0).all()) and float(term.block[0]) == 0.0
  before = _starts_before_end(env, term)
  assert bool(((before >= 0.5 - 1e-6) & (before <= 1.0 + 1e-6)).all()), before

  def reset(wins: list[float]) -> dict:  # the four episodes ran some steps and end now, these won
    success.copy_(torch.tensor(wins))
    env.episode_length_buf.fill_(10)
    _, extras = env.reset()
    return {k.removeprefix("Curriculum/clip_window_"): float(v) for k, v in extras["log"].items()
            if k.startswith("Curriculum/")}

  # 4 episodes end, 3 succeeded: the block (6) is not full, the window stays.
  assert reset([1.0, 1.0, 1.0, 0.0]) == pytest.approx({"from_s": 1.0, "to_s": 0.5, "success": float("nan")},
                                                     nan_ok=True)
  # 4 more, 1 succeeded: the block of 8 is full at 4 / 8 >= 0.5, so the window moves 0.5 s back.
  assert reset([0.0, 0.0, 1.0, 0.0]) == pytest.approx({"from_s": 1.5, "to_s": 1.0, "success": 0.5})
  moved = _starts_before_end(env, term)
  assert bool(((moved >= 1.0 - 1e-6) & (moved <= 1.5 + 1e-6)).all()), moved
  # Default starts are not counted, nor episodes drawn from the window before it moved.
  term.start_shift[0] = -1
  term.start_shift[1] -= term.step
  assert reset([1.0, 1.0, 0.0, 0.0]) == pytest.approx({"from_s": 1.5, "to_s": 1.0, "success": 0.5})
  assert term.block.tolist() == [2.0, 0.0]  # worlds 2 and 3
  # A block below the rate leaves the window where it is.
  assert reset([0.0, 0.0, 0.0, 0.0]) == pytest.approx({"from_s": 1.5, "to_s": 1.0, "success": 0.0})
  # It stops at the clips' first frames (the longest clip's, the window's end): then every start is one.
  term.step = 10**6
  reset([1.0] * 4)
  assert reset([1.0] * 4)["to_s"] == pytest.approx(float(term.lib.clip_length.max() - 1) / 60)
  assert torch.equal(_starts_before_end(env, term), _starts_before_end(env, term, clip_first_frame=True))
  # Its progress round-trips into the same tensors (a resumed run's), a saved shift past the clips clamped.
  shift, state = term.shift, term.state_dict()
  assert state["shift_s"] == pytest.approx(float(term.max_shift) / 60)
  term.shift.fill_(0)
  term.load_state_dict({**state, "shift_s": state["shift_s"] + 10.0})
  assert term.shift is shift and int(shift) == term.max_shift and term.state_dict() == state
  with pytest.raises(ValueError, match="saved shift_s=-0.5 is negative"):
    term.load_state_dict({**state, "shift_s": -0.5})
  too_small = r"advance_s=0.005 is less than one control step \(1/60 s\); give at least 0.0167"
  with pytest.raises(ValueError, match=too_small):
    ManagerBasedRlEnv(apply_overrides(cfg, ["events.demo_start.advance_s=0.005"]))
  for bad, message in (("advance_s=-1", "advance_s=-1.0 must be a finite number"),
                       ("advance_success=0", "advance_success=0.0 must be a success rate"),
                       ("advance_episodes=0", "advance_episodes=0 must be at least 1")):
    with pytest.raises(ValueError, match=message):
      apply_overrides(cfg, [f"events.demo_start.{bad}"])
  cfg_bad = apply_overrides(cfg, ["events.demo_start.success_metric=succes"])
  with pytest.raises(ValueError, match="success_metric='succes' is not a per-episode outcome metric of the task"):
    ManagerBasedRlEnv(cfg_bad).reset()


def test_holding_the_bottle_at_its_spot_is_not_yet_success(env):
  """The success line is 0.5 m past the bottle's spot: a robot that grasps and stops there has not succeeded."""
  clip = load_clip(CLIP)
  k = clip.meta["success_frame"]
  x = float(clip.robot.root.pos[k, 0])
  _write_frames(env, clip, [k, k], ahead=(2.1 - x, SUCCESS_X + 0.1 - x))  # at the bottle, then past the line
  _, rewards = _score(env)
  assert float(rewards["hold_bottle"][0]) > 0.0 and float(rewards["hold_bottle"][1]) > 0.0
  assert float(rewards["success"][0]) == 0.0 and float(rewards["success"][1]) > 0.0
  assert float(rewards["forward_target"][1]) > float(rewards["forward_target"][0])


def test_the_held_bottle_counts_as_carried_forward_only_as_fast_as_the_robot_walks(env):
  clip = load_clip(CLIP)
  _write_frames(env, clip, [clip.meta["success_frame"]] * 2)
  robot, bottle = env.scene["robot"].root_dof_adr, env.scene["bottle"].root_dof_adr
  env.sim.qvel[:, bottle] = 0.5  # the bottle moving forward in the hand in both worlds
  env.sim.qvel[:, robot] = torch.tensor([0.0, 0.3])  # world 0 stands (a swing), world 1 walks
  env.state_cache.clear()
  _, rewards = _score(env)
  torch.testing.assert_close(rewards["forward_progress"], torch.tensor([0.0, 0.3 * 100.0 * env.step_dt]))
  # The carry-forward distance counts from where the bottle was first lifted in the grasp.
  env.metrics_manager.compute()
  b = env.scene["bottle"].root_qpos_adr
  env.sim.qpos[:, b] += 0.2
  env.sim.qpos[:, env.scene["robot"].root_qpos_adr] += 0.2
  env.sim.forward()
  env.state_cache.clear()
  env.metrics_manager.compute()
  torch.testing.assert_close(env.metrics_manager.sums["carried_forward"], torch.full((2,), 0.2), atol=1e-4, rtol=0)


def test_dropping_a_bottle_that_was_lifted_costs_five_times_more(env):
  clip = load_clip(CLIP)
  _write_frames(env, clip, [clip.meta["success_frame"]] * 2)
  _score(env)  # both worlds hold the lifted bottle: the drop penalty remembers it
  b = env.scene["bottle"].root_qpos_adr
  env.sim.qpos[:, b + 2] = 0.3  # both bottles fall below the table top
  env.sim.forward()
  env.state_cache.clear()
  ended, rewards = _score(env)
  assert ended["dropped"].all()
  torch.testing.assert_close(rewards["dropped"], torch.full((2,), -5.0 * env.step_dt))


def test_a_knocked_over_bottle_is_dropped_and_passing_it_ungrasped_ends_the_episode(env):
  clip = load_clip(CLIP)
  _write_frames(env, clip, [0, 0])
  ended, _ = _score(env)
  assert not ended["dropped"].any() and not ended["passed_without_grasp"].any()
  b, a = env.scene["bottle"].root_qpos_adr, env.scene["robot"].root_qpos_adr
  env.sim.qpos[0, b + 3 : b + 7] = torch.tensor([math.cos(0.7), math.sin(0.7), 0.0, 0.0])  # tilted 1.4 rad
  env.sim.qpos[1, a] = env.sim.qpos[1, b] + 0.3  # the pelvis 30 cm past the bottle, never grasped
  env.sim.forward()
  env.state_cache.clear()
  ended, rewards = _score(env)
  assert ended["dropped"].tolist() == [True, False]
  assert ended["passed_without_grasp"].tolist() == [False, True]
  assert float(rewards["dropped"][0]) == pytest.approx(-1.0 * env.step_dt)  # never lifted: x1, not x5


def test_heading_and_side_terms_follow_the_root_pose(env):
  clip = load_clip(CLIP)
  _write_frames(env, clip, [0, 0])
  a = env.scene["robot"].root_qpos_adr
  env.sim.qpos[:, a + 1] = torch.tensor([0.0, -0.2])  # world 1 strays 20 cm toward the table
  env.sim.qpos[:, a + 3 : a + 7] = torch.tensor([[1.0, 0.0, 0.0, 0.0], [math.cos(0.15), 0.0, 0.0, math.sin(0.15)]])
  env.sim.forward()
  env.state_cache.clear()
  _, rewards = _score(env)
  dt = env.step_dt
  assert float(rewards["heading"][0]) == pytest.approx(10.0 * dt, rel=1e-4)
  assert float(rewards["heading"][1]) == pytest.approx(10.0 * dt * math.exp(-(0.3 / 0.3) ** 2), rel=1e-3)
  assert float(rewards["y_below_zero"][0]) == 0.0
  assert float(rewards["y_below_zero"][1]) == pytest.approx(-10.0 * dt * 0.2, rel=1e-4)


@pytest.mark.parametrize(("task", "actions", "width"), [
  ("WalkGrabAllJoint", 49, 611), ("WalkGrabBodyPriorHandJoint", 36, 614), ("WalkGrabMonolithic", 28, 618),
])
def test_the_ablations_change_only_the_action_interface(tiny_priors, task, actions, width):
  cfg = apply_overrides(make_task_cfg(task), _overrides(tiny_priors, task=task))
  base = make_task_cfg("WalkGrab")
  assert dataclasses.asdict(cfg.rewards) == dataclasses.asdict(base.rewards)
  assert dataclasses.asdict(cfg.terminations) == dataclasses.asdict(base.terminations)
  assert cfg.agent.algorithm == base.agent.algorithm and cfg.agent.num_steps_per_env == base.agent.num_steps_per_env
  env = ManagerBasedRlEnv(cfg)
  obs, _ = env.reset()
  assert env.action_manager.action_dim == actions
  assert sum(obs[g].shape[1] for g in cfg.agent.actor_obs_groups) == width == obs["critic"].shape[1]
  for _ in range(2):
    obs, *_ = env.step(torch.zeros(2, actions))
  assert all(torch.isfinite(v).all() for v in obs.values())


def test_train_then_evaluate_reports_the_papers_metrics_and_the_velocity_profile(tiny_priors, tmp_path):
  overrides = [*_overrides(tiny_priors), "agent.max_iterations=1", "agent.num_steps_per_env=4",
               "episode_length_s=0.5"]
  run = train(apply_overrides(make_task_cfg("WalkGrab"), overrides), overrides, log_root=tmp_path)
  checkpoint = sorted(run.glob("model_*.pt"))[-1]
  import json

  info = json.loads((run / "task.json").read_text())
  cfg = apply_overrides(make_task_cfg("WalkGrab"), overrides)
  result = evaluate(cfg, checkpoint, info, episodes=4)
  assert result.episodes >= 4
  assert set(result.terminations) == {"time_out", "fall", "dropped", "passed_without_grasp"}
  assert {"success", "reach", "grasp", "stop", "action_rate", "max_root_x", "body_saturation"} <= set(result.metrics)
  assert result.success_rate == result.metrics["success"] == 0.0  # 0.5 s from the start: nowhere near x = 2 m
  assert -1.0 <= result.metrics["max_root_x"] <= -0.6  # 0.5 s from a start in [-1.0, -0.7] m
  profile = result.profiles["velocity"]
  assert len(profile["centers"]) == 70 and sum(profile["count"]) + profile["outside"] > 0
  assert sum(profile["count"][:2]) > 0  # 2.7-3.0 m behind the bottle at the start
  plot_profile(profile, str(tmp_path / "velocity.png"))
  assert (tmp_path / "velocity.png").stat().st_size > 1000
  # an evaluation's json, drawn later (a GPU machine may lack matplotlib): the same image
  from coordex.cli import eval as eval_cli

  (tmp_path / "eval.json").write_text(json.dumps(result.to_dict()))
  eval_cli.main([f"plots_from={tmp_path / 'eval.json'}", f"plots={tmp_path / 'later'}"])
  assert (tmp_path / "later" / "velocity.png").read_bytes() == (tmp_path / "velocity.png").read_bytes()

  # The run's ONNX is the whole chain: from the actor's observations (without the prior means, which
  # it computes) to the residuals and both terms' joint targets, as the env's latent terms decode them.
  from coordex.train.export import read_metadata, run_onnx
  from coordex.train.play import load_policy

  exported = run / "exported" / "policy.onnx"
  meta = read_metadata(exported)
  inputs = [g["group"] for g in meta["observation"]]
  assert inputs == [g for g in ACTOR_GROUPS if g not in ("body_prior_mean", "hand_prior_mean")]
  assert meta["computed_groups"] == [{"group": "body_prior_mean", "prior_of": "body"},
                                     {"group": "hand_prior_mean", "prior_of": "hand"}]
  assert [(a["term"], a["target_output"], a["decoded_output"]) for a in meta["actions"]] == [
    ("body", "body_target", "body_decoded"), ("hand", "hand_target", "hand_decoded")]
  env = ManagerBasedRlEnv(cfg)
  vec_env, policy = load_policy(env, cfg, checkpoint, info)
  obs = vec_env.get_observations()
  flat = torch.cat([obs[g] for g in inputs], dim=-1).numpy()
  with torch.inference_mode():
    actions = policy(obs)
    env.action_manager.process(actions)  # the first step after a reset: no EMA yet
  np.testing.assert_allclose(run_onnx(exported, flat), actions.numpy(), atol=1e-5)
  for name in ("body", "hand"):
    term = env.action_manager.terms[name]
    np.testing.assert_allclose(run_onnx(exported, flat, f"{name}_target"), term.target.numpy(), atol=1e-5)
    np.testing.assert_allclose(run_onnx(exported, flat, f"{name}_decoded"), term.decoded.numpy(), atol=1e-5)
  # Steps later (histories filled, the previous decoded actions fed back), the decoder's output still
  # agrees; the targets then go through the hand's EMA, which the runner applies.
  with torch.inference_mode():
    for _ in range(3):
      obs, *_ = vec_env.step(policy(obs))
    actions = policy(obs)
    env.action_manager.process(actions)
  flat = torch.cat([obs[g] for g in inputs], dim=-1).numpy()
  for name in ("body", "hand"):
    np.testing.assert_allclose(run_onnx(exported, flat, f"{name}_decoded"), env.action_manager.terms[name].decoded.numpy(),
                               atol=1e-5)


@pytest.mark.parametrize(("task", "hand_prior_task", "hand_joints"), [
  ("WalkGrab", "HandGraspPrior", 20), ("WalkGrabDex3", "HandGraspPriorDex3", 7)])
def test_the_shipped_priors_drive_walkgrab_as_configured(task, hand_prior_task, hand_joints):
  """The task's defaults load from a fresh checkout: the shipped priors fit its observation groups."""
  env = ManagerBasedRlEnv(apply_overrides(make_task_cfg(task), ["scene.num_envs=2", "device=cpu"]))
  obs, _ = env.reset()
  for _ in range(3):
    obs, *_ = env.step(torch.zeros(2, 28))
  assert all(torch.isfinite(v).all() for v in obs.values())
  hand_term = env.action_manager.terms["hand"]
  body, hand = env.action_manager.terms["body"].prior.spec, hand_term.prior.spec
  assert body.source["teacher"] == "policies/body_tracking_walkgrab" and len(body.joint_names) == 29
  assert hand.source["task"] == hand_prior_task and len(hand.joint_names) == hand_joints  # the grasping priors
  dims = env.observation_manager.term_dims["hand_prior"]
  assert list(dims.items()) == [tuple(t) for t in hand.input_layout]
  low, high = env.scene["robot"].joint_limits[hand_term.joint_index].T
  assert torch.all(hand_term.target >= low - 1e-6) and torch.all(hand_term.target <= high + 1e-6)


def test_the_saturation_metrics_count_residual_components_on_the_tanh_bound(env):
  everyone = torch.arange(env.num_envs)
  env.metrics_manager.reset(everyone)
  body, hand = env.action_manager.terms["body"], env.action_manager.terms["hand"]
  body.raw_action.copy_(torch.tensor([[1.0] * 16, [-0.995] * 8 + [0.98] * 8]))
  hand.raw_action.copy_(torch.tensor([[0.5] * 12, [0.0] * 11 + [-1.0]]))
  env.metrics_manager.compute()
  sums = env.metrics_manager.sums
  torch.testing.assert_close(sums["body_saturation"], torch.tensor([1.0, 0.5]))
  torch.testing.assert_close(sums["hand_saturation"], torch.tensor([0.0, 1.0 / 12.0]))


def test_a_resumed_run_carries_on_from_the_curriculums_window_where_it_stopped(tiny_priors, tmp_path, capsys):
  from coordex.train.train_log import parse

  curriculum = ["events.demo_start.share=1.0", "events.demo_start.window_s=[1.0,0.5]",
                "events.demo_start.advance_s=0.5", "events.demo_start.advance_episodes=64"]
  overrides = [*_overrides(tiny_priors), "agent.num_steps_per_env=16", "episode_length_s=0.2", *curriculum]
  run = train(apply_overrides(make_task_cfg("WalkGrab"), [*overrides, "agent.max_iterations=1"]), overrides,
              log_root=tmp_path, export_onnx=False)
  checkpoint = run / "model_0.pt"
  saved = torch.load(checkpoint, weights_only=False)
  assert saved["infos"]["events"]["demo_start"]["shift_s"] == 0.0
  # As if the window had moved back twice and the block in progress had 3 of 5 episodes won.
  saved["infos"]["events"]["demo_start"].update(shift_s=1.0, block=[5.0, 3.0], last_success=0.75)
  torch.save(saved, checkpoint)

  resumed_cfg = apply_overrides(make_task_cfg("WalkGrab"), [*overrides, "agent.max_iterations=2"])
  train(resumed_cfg, overrides, resume=run, export_onnx=False)
  rows = [r for r in parse((run / "train.log").read_text()) if "clip_window_from_s" in r]
  assert [r["iteration"] for r in rows] == [0, 1]
  assert (rows[0]["clip_window_from_s"], rows[0]["clip_window_to_s"]) == pytest.approx((1.0, 0.5))
  assert (rows[1]["clip_window_from_s"], rows[1]["clip_window_to_s"]) == pytest.approx((2.0, 1.5))
  assert rows[1]["clip_window_success"] == pytest.approx(0.75)  # the block of 64 is not full yet
  state = torch.load(run / "model_1.pt", weights_only=False)["infos"]["events"]["demo_start"]
  assert state["shift_s"] == 1.0 and state["block"][0] >= 5.0 and state["last_success"] == 0.75

  # Resumed with the window fixed, the saved progress has nowhere to go, and that is said.
  capsys.readouterr()
  fixed = [*overrides, "events.demo_start.advance_s=0.0", "agent.max_iterations=3"]
  train(apply_overrides(make_task_cfg("WalkGrab"), fixed), fixed, resume=run, export_onnx=False)
  assert "event 'demo_start': the run saved its state, but here it keeps no state; not restored" in capsys.readouterr().out
