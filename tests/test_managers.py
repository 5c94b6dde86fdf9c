"""Managers and the env step, checked on the Cartpole task with small scripted term collections.

Scripted terms (constants, episode-step ramps, endings at a given step) make every expected value
computable by hand, so each test compares against a number rather than against the code under test.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from types import SimpleNamespace

import pytest
import torch

from coordex import mdp
from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.managers import (
  CommandManager,
  CurriculumTermCfg,
  EventTermCfg,
  GaussianNoiseCfg,
  MetricTermCfg,
  ObsGroupCfg,
  ObsTermCfg,
  RewardTermCfg,
  TerminationTermCfg,
  UniformNoiseCfg,
  term,
)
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


# --------------------------------------------------------------------------------------------------
# observations


@dataclass
class HistoryGroup(ObsGroupCfg):
  step: ObsTermCfg = term(ObsTermCfg, func=step_obs, history_length=3)
  pair: ObsTermCfg = term(ObsTermCfg, func=signed_step_obs, history_length=2)
  flat: ObsTermCfg = term(ObsTermCfg, func=const_obs, params={"value": 7.0, "dim": 4})


@dataclass
class JointPosGroup(ObsGroupCfg):
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, params={"entity": "cartpole"})


@dataclass
class HistoryObservations:
  policy: HistoryGroup = field(default_factory=HistoryGroup)
  critic: JointPosGroup = field(default_factory=JointPosGroup)


@dataclass
class EndEnv1Terminations:
  end: TerminationTermCfg = term(TerminationTermCfg, func=envs_at_step, params={"env_ids": (1,), "at_step": 2})


def test_obs_dims_multiply_by_history_length():
  env = ManagerBasedRlEnv(cartpole_cfg(observations=HistoryObservations()))
  om = env.observation_manager
  assert om.term_dims == {"policy": {"step": 3, "pair": 4, "flat": 4}, "critic": {"joint_pos": 2}}
  assert om.group_dims == {"policy": 11, "critic": 2}
  assert env.obs["policy"].shape == (NUM_ENVS, 11)
  assert env.obs["critic"].shape == (NUM_ENVS, 2)
  assert env.single_observation_space["policy"].shape == (11,)


def test_obs_history_refill_after_reset_and_shift_oldest_to_newest():
  env = ManagerBasedRlEnv(cartpole_cfg(observations=HistoryObservations(), terminations=EndEnv1Terminations()))

  def step_frames():
    return env.obs["policy"][:, 0:3]

  def pair_frames():
    return env.obs["policy"][:, 3:7]

  # Right after the reset every frame is the episode's first frame (1), not the zero-initialized buffer.
  assert torch.equal(step_frames(), torch.ones(NUM_ENVS, 3))
  assert torch.equal(pair_frames(), torch.tensor([1.0, -1.0, 1.0, -1.0]).repeat(NUM_ENVS, 1))
  assert torch.equal(env.obs["policy"][:, 7:], torch.full((NUM_ENVS, 4), 7.0))

  env.step(zero_action(env))
  assert torch.equal(step_frames(), torch.tensor([1.0, 1.0, 2.0]).repeat(NUM_ENVS, 1))
  # Env 1 ends at step 2: its history restarts from its new first frame, the others keep shifting.
  env.step(zero_action(env))
  expected = torch.tensor([1.0, 2.0, 3.0]).repeat(NUM_ENVS, 1)
  expected[1] = 1.0
  assert torch.equal(step_frames(), expected)
  # Multi-dim terms stack whole frames, oldest first: [s_old, -s_old, s_new, -s_new].
  expected_pair = torch.tensor([2.0, -2.0, 3.0, -3.0]).repeat(NUM_ENVS, 1)
  expected_pair[1] = torch.tensor([1.0, -1.0, 1.0, -1.0])
  assert torch.equal(pair_frames(), expected_pair)

  env.step(zero_action(env))
  expected = torch.tensor([2.0, 3.0, 4.0]).repeat(NUM_ENVS, 1)
  expected[1] = torch.tensor([1.0, 1.0, 2.0])
  assert torch.equal(step_frames(), expected)

  env.reset()
  assert torch.equal(step_frames(), torch.ones(NUM_ENVS, 3))


@dataclass
class NoisyActorGroup(ObsGroupCfg):
  enable_corruption: bool = True
  uniform: ObsTermCfg = term(
    ObsTermCfg, func=const_obs, params={"value": 0.5, "dim": 3}, noise=UniformNoiseCfg(low=-0.1, high=0.1)
  )
  gauss: ObsTermCfg = term(ObsTermCfg, func=const_obs, params={"value": 0.5, "dim": 3}, noise=GaussianNoiseCfg(std=1.0))


@dataclass
class ExactCriticGroup(ObsGroupCfg):
  uniform: ObsTermCfg = term(
    ObsTermCfg, func=const_obs, params={"value": 0.5, "dim": 3}, noise=UniformNoiseCfg(low=-0.1, high=0.1)
  )
  gauss: ObsTermCfg = term(ObsTermCfg, func=const_obs, params={"value": 0.5, "dim": 3}, noise=GaussianNoiseCfg(std=1.0))


@dataclass
class NoiseObservations:
  actor: NoisyActorGroup = field(default_factory=NoisyActorGroup)
  critic: ExactCriticGroup = field(default_factory=ExactCriticGroup)


def test_obs_noise_only_in_groups_with_corruption():
  env = ManagerBasedRlEnv(cartpole_cfg(num_envs=8, observations=NoiseObservations()))
  for _ in range(2):
    actor, critic = env.obs["actor"], env.obs["critic"]
    assert torch.equal(critic, torch.full((8, 6), 0.5))
    uniform, gauss = actor[:, :3] - 0.5, actor[:, 3:] - 0.5
    assert (uniform != 0).all()
    assert (uniform.abs() <= 0.1 + 1e-6).all()
    # 24 unit-Gaussian draws all within 0.1 of zero would mean the std is not applied.
    assert gauss.abs().max() > 0.1
    previous = actor.clone()
    env.step(zero_action(env))
    assert not torch.equal(env.obs["actor"], previous), "noise must be drawn afresh every step"


@dataclass
class ClipScaleGroup(ObsGroupCfg):
  high: ObsTermCfg = term(ObsTermCfg, func=const_obs, params={"value": 5.0}, clip=(-1.0, 1.0), scale=3.0)
  low: ObsTermCfg = term(ObsTermCfg, func=const_obs, params={"value": -5.0}, clip=(-1.0, 1.0), scale=3.0)
  inside: ObsTermCfg = term(ObsTermCfg, func=const_obs, params={"value": 0.5}, clip=(-1.0, 1.0), scale=3.0)


@dataclass
class NoiseThenClipGroup(ObsGroupCfg):
  enable_corruption: bool = True
  # Noise of +10..+11 lands far outside the clip range: clipped after noise, the result is exactly 1 * 2.
  shifted: ObsTermCfg = term(
    ObsTermCfg, func=const_obs, params={"value": 0.0, "dim": 2}, noise=UniformNoiseCfg(low=10.0, high=11.0),
    clip=(-1.0, 1.0), scale=2.0,
  )


@dataclass
class ClipObservations:
  scaled: ClipScaleGroup = field(default_factory=ClipScaleGroup)
  noisy: NoiseThenClipGroup = field(default_factory=NoiseThenClipGroup)


def test_obs_clip_then_scale_after_noise():
  env = ManagerBasedRlEnv(cartpole_cfg(observations=ClipObservations()))
  # Scale-then-clip would give [1, -1, 1]; clip-then-scale gives [3, -3, 1.5].
  assert torch.equal(env.obs["scaled"], torch.tensor([3.0, -3.0, 1.5]).repeat(NUM_ENVS, 1))
  assert torch.equal(env.obs["noisy"], torch.full((NUM_ENVS, 2), 2.0))


@dataclass
class FlatTermGroup(ObsGroupCfg):
  good: ObsTermCfg = term(ObsTermCfg, func=const_obs, params={"value": 1.0})
  bad_term: ObsTermCfg = term(ObsTermCfg, func=flat_obs)


@dataclass
class TooManyRowsGroup(ObsGroupCfg):
  bad_term: ObsTermCfg = term(ObsTermCfg, func=too_many_rows_obs)


@pytest.mark.parametrize("group_cls", [FlatTermGroup, TooManyRowsGroup])
def test_obs_term_with_wrong_shape_names_the_term(group_cls):
  @dataclass
  class Observations:
    policy: group_cls = field(default_factory=group_cls)

  with pytest.raises(ValueError, match=r"policy\.bad_term"):
    ManagerBasedRlEnv(cartpole_cfg(observations=Observations()))


# --------------------------------------------------------------------------------------------------
# actions


@dataclass
class PoleFirstActions:
  # Declared pole-first while the model orders actuators slider (0), hinge (1): slice order and
  # actuator order differ, so a term writing to the wrong ctrl column shows.
  pole: mdp.JointPositionActionCfg = term(
    mdp.JointPositionActionCfg, entity="cartpole", joint_names=("hinge",), scale=0.5, clip=(-1.0, 1.0)
  )
  cart: mdp.JointPositionActionCfg = term(
    mdp.JointPositionActionCfg, entity="cartpole", joint_names=("slider",), scale=2.0
  )


@dataclass
class WideActions:
  both: mdp.JointPositionActionCfg = term(mdp.JointPositionActionCfg, entity="cartpole", joint_names=(".*",))
  cart: mdp.JointPositionActionCfg = term(mdp.JointPositionActionCfg, entity="cartpole", joint_names=("slider",))


def test_action_dim_sums_terms():
  env = ManagerBasedRlEnv(with_hinge_actuator(cartpole_cfg(actions=WideActions())))
  assert env.action_manager.term_dims == {"both": 2, "cart": 1}
  assert env.action_manager.action_dim == 3
  assert env.single_action_space.shape == (3,)


@pytest.mark.parametrize("shape", [(NUM_ENVS, 3), (NUM_ENVS, 1), (NUM_ENVS - 1, 2)])
def test_wrong_action_shape_reports_expected_shape(shape):
  env = ManagerBasedRlEnv(with_hinge_actuator(cartpole_cfg(actions=PoleFirstActions())))
  with pytest.raises(ValueError, match=re.escape(f"{(NUM_ENVS, 2)}")):
    env.step(torch.zeros(shape))


def test_joint_position_action_targets_clip_and_actuator_index():
  env = ManagerBasedRlEnv(with_hinge_actuator(cartpole_cfg(actions=PoleFirstActions())))
  ent = env.scene["cartpole"]
  slider, hinge = ent.joint_names.index("slider"), ent.joint_names.index("hinge")
  # Per-world defaults (as a calibration-offset event would set them) must be the offset of each world.
  ent.default_joint_pos[:, slider] = torch.tensor([0.1, 0.2, 0.3, 0.4])
  ent.default_joint_pos[:, hinge] = torch.tensor([-0.1, -0.2, -0.3, -0.4])
  pole = torch.tensor([0.2, -0.4, 3.0, -5.0])  # the last two exceed the clip range (-1, 1)
  cart = torch.tensor([0.5, -0.25, 0.0, 1.0])
  actions = torch.stack([pole, cart], dim=1)

  env.step(actions)
  expected_hinge = torch.tensor([-0.1, -0.2, -0.3, -0.4]) + 0.5 * torch.tensor([0.2, -0.4, 1.0, -1.0])
  expected_slider = torch.tensor([0.1, 0.2, 0.3, 0.4]) + 2.0 * cart
  hinge_act = ent.actuator_ids[ent.actuator_names.index("hinge")]
  slider_act = ent.actuator_ids[ent.actuator_names.index("slider")]
  assert (int(slider_act), int(hinge_act)) == (0, 1)
  torch.testing.assert_close(env.sim.ctrl[:, hinge_act], expected_hinge)
  torch.testing.assert_close(env.sim.ctrl[:, slider_act], expected_slider)
  # The raw (unclipped) action is kept for rate penalties and last-action observations.
  torch.testing.assert_close(env.action_manager.terms["pole"].raw_action[:, 0], pole)


def test_joint_position_action_maps_joint_to_its_actuator():
  # Only the hinge (joint 1) is actuated, so its actuator is number 0: joint and actuator indices differ.
  @dataclass
  class PoleActions:
    pole: mdp.JointPositionActionCfg = term(mdp.JointPositionActionCfg, entity="cartpole", joint_names=("hinge",))

  cfg = cartpole_cfg(actions=PoleActions())
  cfg.scene.entities["cartpole"].actuators = (ActuatorCfg(joint_names=("hinge",), stiffness=2.0, damping=0.2),)
  env = ManagerBasedRlEnv(cfg)
  assert env.sim.ctrl.shape == (NUM_ENVS, 1)
  env.scene["cartpole"].default_joint_pos[:, 1] = 0.25
  env.step(torch.full((NUM_ENVS, 1), 0.5))
  torch.testing.assert_close(env.sim.ctrl[:, 0], torch.full((NUM_ENVS,), 0.75))

  @dataclass
  class CartActions:
    cart: mdp.JointPositionActionCfg = term(mdp.JointPositionActionCfg, entity="cartpole", joint_names=("slider",))

  cfg = cartpole_cfg(actions=CartActions())
  cfg.scene.entities["cartpole"].actuators = (ActuatorCfg(joint_names=("hinge",), stiffness=2.0, damping=0.2),)
  with pytest.raises(ValueError, match=r"\['slider'\].*no actuator"):
    ManagerBasedRlEnv(cfg)


def test_joint_position_action_without_default_offset():
  @dataclass
  class Actions:
    cart: mdp.JointPositionActionCfg = term(
      mdp.JointPositionActionCfg, entity="cartpole", joint_names=("slider",), scale=2.0, use_default_offset=False
    )

  env = ManagerBasedRlEnv(cartpole_cfg(actions=Actions()))
  env.scene["cartpole"].default_joint_pos[:] = 0.7
  env.step(torch.full((NUM_ENVS, 1), 0.25))
  torch.testing.assert_close(env.sim.ctrl[:, 0], torch.full((NUM_ENVS,), 0.5))


def test_prev_action_tracks_previous_step():
  env = ManagerBasedRlEnv(with_hinge_actuator(cartpole_cfg(actions=PoleFirstActions())))
  am = env.action_manager
  a1 = torch.tensor([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6], [0.7, 0.8]])
  a2 = -a1
  env.step(a1)
  assert torch.equal(am.action, a1)
  assert torch.equal(am.prev_action, torch.zeros_like(a1))
  env.step(a2)
  assert torch.equal(am.action, a2)
  assert torch.equal(am.prev_action, a1)
  env.reset()
  assert torch.equal(am.action, torch.zeros_like(a1))
  assert torch.equal(am.prev_action, torch.zeros_like(a1))


# --------------------------------------------------------------------------------------------------
# rewards


@dataclass
class ScriptedRewards:
  const: RewardTermCfg = term(RewardTermCfg, func=const_value, params={"value": 2.0}, weight=3.0)
  ramp: RewardTermCfg = term(RewardTermCfg, func=step_value, weight=-0.5)
  off: RewardTermCfg = term(RewardTermCfg, func=must_not_run, weight=0.0)


@dataclass
class TimeOutOnly:
  time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)


def test_reward_is_weighted_sum_times_step_dt_and_skips_zero_weight():
  env = ManagerBasedRlEnv(cartpole_cfg(rewards=ScriptedRewards(), terminations=TimeOutOnly()))
  assert [t.name for t in env.reward_manager.terms] == ["const", "ramp"]
  dt = env.step_dt
  for k in range(1, 4):
    _, reward, *_ = env.step(zero_action(env))
    torch.testing.assert_close(reward, torch.full((NUM_ENVS,), (3.0 * 2.0 - 0.5 * k) * dt))


def test_episode_reward_sums_logged_per_second_at_reset():
  env = ManagerBasedRlEnv(
    cartpole_cfg(rewards=ScriptedRewards(), terminations=TimeOutOnly(), episode_length_s=0.1)
  )
  n, dt = env.max_episode_length, env.step_dt
  assert n == 6
  for _ in range(n - 1):
    _, _, _, time_outs, extras = env.step(zero_action(env))
    assert not time_outs.any()
    assert "Episode_Reward/const" not in extras["log"]
  _, _, _, time_outs, extras = env.step(zero_action(env))
  assert time_outs.all()
  log = extras["log"]
  assert log["Episode_Reward/const"] == pytest.approx(3.0 * 2.0 * dt * n / 0.1, rel=1e-5)
  ramp_sum = -0.5 * dt * n * (n + 1) / 2  # values 1..n: the episode step after each increment
  assert log["Episode_Reward/ramp"] == pytest.approx(ramp_sum / 0.1, rel=1e-5)
  assert "Episode_Reward/off" not in log
  # The sums restart with the new episode.
  assert torch.equal(env.reward_manager.episode_sums, torch.zeros_like(env.reward_manager.episode_sums))


# --------------------------------------------------------------------------------------------------
# terminations


@dataclass
class ScriptedTerminations:
  deadline: TerminationTermCfg = term(
    TerminationTermCfg, func=envs_at_step, params={"env_ids": (0, 1), "at_step": 2}, time_out=True
  )
  failure: TerminationTermCfg = term(TerminationTermCfg, func=envs_at_step, params={"env_ids": (1, 2), "at_step": 2})


def test_time_outs_apart_from_failures_and_failure_wins():
  env = ManagerBasedRlEnv(cartpole_cfg(terminations=ScriptedTerminations()))
  _, _, terminated, time_outs, _ = env.step(zero_action(env))
  assert not terminated.any() and not time_outs.any()

  _, _, terminated, time_outs, extras = env.step(zero_action(env))
  # Env 1 both timed out and failed on this step: it is a failure, not a truncation.
  assert terminated.tolist() == [False, True, True, False]
  assert time_outs.tolist() == [True, False, False, False]
  assert torch.equal(extras["time_outs"], time_outs)
  assert env.episode_length_buf.tolist() == [0, 0, 0, 2]
  # Each term's share of the envs that ended: deadline hit envs 0 and 1 of the ended {0, 1, 2}.
  assert extras["log"]["Episode_Termination/deadline"] == pytest.approx(2 / 3)
  assert extras["log"]["Episode_Termination/failure"] == pytest.approx(2 / 3)


def test_termination_term_must_return_bool():
  @dataclass
  class Terminations:
    not_bool: TerminationTermCfg = term(TerminationTermCfg, func=float_flags)

  env = ManagerBasedRlEnv(cartpole_cfg(terminations=Terminations()))
  with pytest.raises(ValueError, match=r"'not_bool'.*bool"):
    env.step(zero_action(env))


# --------------------------------------------------------------------------------------------------
# events


@dataclass
class RecordedEvents:
  at_startup: EventTermCfg | None = None
  at_reset: EventTermCfg | None = None
  every_few_steps: EventTermCfg | None = None


def test_event_modes_called_with_the_right_envs_and_period():
  calls = {"startup": [], "reset": [], "interval": []}
  cfg = cartpole_cfg()
  dt = cfg.sim.timestep * cfg.decimation
  cfg.events = RecordedEvents(
    at_startup=EventTermCfg(func=record_call, mode="startup", params={"calls": calls["startup"]}),
    at_reset=EventTermCfg(func=record_call, mode="reset", params={"calls": calls["reset"]}),
    # 3.5 steps between firings: the timer runs out on every 4th step, far from a rounding edge.
    every_few_steps=EventTermCfg(
      func=record_call, mode="interval", interval_range_s=(3.5 * dt, 3.5 * dt), params={"calls": calls["interval"]}
    ),
  )

  @dataclass
  class EndEnv2:
    end: TerminationTermCfg = term(TerminationTermCfg, func=envs_at_step, params={"env_ids": (2,), "at_step": 3})

  cfg.terminations = EndEnv2()
  env = ManagerBasedRlEnv(cfg)
  all_ids = list(range(NUM_ENVS))
  assert calls["startup"] == [(0, all_ids)]
  assert calls["reset"] and all(ids == all_ids for _, ids in calls["reset"])
  calls["reset"].clear()

  run(env, 12)
  assert calls["startup"] == [(0, all_ids)], "startup events run once, at construction"
  assert calls["reset"] == [(3, [2]), (6, [2]), (9, [2]), (12, [2])]
  assert calls["interval"] == [(4, all_ids), (8, all_ids), (12, all_ids)]

  calls["reset"].clear()
  env.reset()
  assert calls["reset"] == [(12, all_ids)]
  assert len(calls["startup"]) == 1


def test_interval_events_keep_a_timer_per_env():
  calls: list = []
  cfg = cartpole_cfg(num_envs=8)
  dt = cfg.sim.timestep * cfg.decimation
  # Each env draws its own 2.5..6.5-step period, so envs fall due at different steps.
  cfg.events = RecordedEvents(
    every_few_steps=EventTermCfg(
      func=record_call, mode="interval", interval_range_s=(2.5 * dt, 6.5 * dt), params={"calls": calls}
    ),
  )
  env = ManagerBasedRlEnv(cfg)
  run(env, 40)
  assert any(len(ids) < 8 for _, ids in calls), "per-env timers should not all run out together"
  for i in range(8):
    fired = [0] + [step for step, ids in calls if i in ids]
    gaps = [b - a for a, b in zip(fired, fired[1:])]
    assert len(gaps) >= 40 // 7
    assert all(3 <= g <= 7 for g in gaps), f"env {i} fired after gaps {gaps}"


def test_event_mode_is_validated():
  with pytest.raises(ValueError, match="sometimes"):
    EventTermCfg(func=record_call, mode="sometimes")
  with pytest.raises(ValueError, match="interval_range_s"):
    EventTermCfg(func=record_call, mode="interval")


# --------------------------------------------------------------------------------------------------
# commands (a stand-in env: the velocity command needs a floating base, which the cartpole lacks)


class _NoCache(dict):
  """The fake env has no step boundary to clear a cache at, so mdp.state computes afresh each time."""

  def __setitem__(self, key, value) -> None:
    pass


def fake_floating_env(num_envs: int) -> SimpleNamespace:
  qpos = torch.zeros(num_envs, 7)
  qpos[:, 3] = 1.0  # identity base orientation (w, x, y, z): base frame == world frame
  return SimpleNamespace(
    num_envs=num_envs,
    device=torch.device("cpu"),
    episode_length_buf=torch.zeros(num_envs, dtype=torch.long),
    scene={"robot": SimpleNamespace(is_floating=True, root_qpos_adr=0, root_dof_adr=0)},
    sim=SimpleNamespace(qpos=qpos, qvel=torch.zeros(num_envs, 6)),
    state_cache=_NoCache(),
  )


@dataclass
class VelocityCommands:
  base_velocity: mdp.UniformVelocityCommandCfg | None = None


def velocity_commands(env, **kwargs) -> CommandManager:
  return CommandManager(VelocityCommands(base_velocity=mdp.UniformVelocityCommandCfg(**kwargs)), env)


def test_velocity_command_within_ranges():
  torch.manual_seed(0)
  env = fake_floating_env(256)
  cm = velocity_commands(
    env, lin_vel_x=(0.5, 1.0), lin_vel_y=(-0.3, -0.1), ang_vel_z=(2.0, 3.0), rel_standing_envs=0.0
  )
  cm.reset(torch.arange(256))
  cmd = cm.get("base_velocity")
  assert cmd.shape == (256, 3)
  low, high = torch.tensor([0.5, -0.3, 2.0]), torch.tensor([1.0, -0.1, 3.0])
  assert ((cmd >= low) & (cmd <= high)).all()
  # Uniform over the range, not a constant: both halves of each range are hit.
  assert ((cmd < (low + high) / 2).any(dim=0) & (cmd > (low + high) / 2).any(dim=0)).all()
  with pytest.raises(KeyError, match="base_velocity"):
    cm.get("nope")


def test_velocity_command_resampled_when_time_runs_out():
  torch.manual_seed(0)
  env = fake_floating_env(8)
  cm = velocity_commands(env, resampling_time_range=(1.0, 1.0), rel_standing_envs=0.0)
  cm.reset(torch.arange(8))
  first = cm.get("base_velocity").clone()
  for _ in range(3):  # 0.9 s < 1 s: still the first command
    env.episode_length_buf += 1
    cm.step(0.3)
  assert torch.equal(cm.get("base_velocity"), first)
  env.episode_length_buf += 1
  cm.step(0.3)  # 1.2 s: every env draws a new command
  assert (cm.get("base_velocity") != first).all(dim=1).all()


def test_velocity_command_standing_fraction_one_gives_zeros():
  torch.manual_seed(0)
  env = fake_floating_env(16)
  cm = velocity_commands(env, resampling_time_range=(0.5, 0.5), rel_standing_envs=1.0)
  cm.reset(torch.arange(16))
  assert torch.equal(cm.get("base_velocity"), torch.zeros(16, 3))
  cm.step(0.6)
  assert torch.equal(cm.get("base_velocity"), torch.zeros(16, 3))


def test_velocity_command_tracking_error_logged_at_reset():
  torch.manual_seed(0)
  env = fake_floating_env(8)
  cm = velocity_commands(env, rel_standing_envs=0.0)
  cm.reset(torch.arange(8))
  cmd = cm.get("base_velocity").clone()
  env.episode_length_buf += 1
  cm.step(0.02)
  # The base is at rest: the error is the commanded speed itself.
  log = cm.reset(torch.arange(8))
  expected_xy = torch.linalg.norm(cmd[:, :2], dim=1).mean()
  torch.testing.assert_close(log["Metrics/base_velocity/error_vel_xy"], expected_xy)
  torch.testing.assert_close(log["Metrics/base_velocity/error_vel_yaw"], cmd[:, 2].abs().mean())


# --------------------------------------------------------------------------------------------------
# curriculum and metrics


@dataclass
class ScriptedMetrics:
  episode_step: MetricTermCfg = term(MetricTermCfg, func=step_value)
  env_index: MetricTermCfg = term(MetricTermCfg, func=env_index_value)


def test_curriculum_and_metrics_logged_at_reset():
  curriculum_calls: list = []

  @dataclass
  class Curriculum:
    counter: CurriculumTermCfg = field(
      default_factory=lambda: CurriculumTermCfg(func=step_counter_curriculum, params={"calls": curriculum_calls})
    )
    silent: CurriculumTermCfg = term(CurriculumTermCfg, func=silent_curriculum)

  env = ManagerBasedRlEnv(
    cartpole_cfg(curriculum=Curriculum(), metrics=ScriptedMetrics(), terminations=TimeOutOnly(), episode_length_s=0.1)
  )
  n = env.max_episode_length
  curriculum_calls.clear()
  _, _, _, _, extras = run(env, n)
  log = extras["log"]
  assert curriculum_calls == [list(range(NUM_ENVS))]
  assert log["Curriculum/counter"] == float(n)
  assert "Curriculum/silent" not in log, "a term returning None has nothing to log"
  # Episode mean of 1..n, and the mean over envs of the per-env constants 0..3.
  assert float(log["Metrics/episode_step"]) == pytest.approx((n + 1) / 2)
  assert float(log["Metrics/env_index"]) == pytest.approx(1.5)
  assert torch.equal(env.metrics_manager.steps, torch.zeros(NUM_ENVS))


# --------------------------------------------------------------------------------------------------
# env level


def scripted_end(env_ids: tuple[int, ...], at_step: int):
  @dataclass
  class Terminations:
    end: TerminationTermCfg = term(
      TerminationTermCfg, func=envs_at_step, params={"env_ids": env_ids, "at_step": at_step}
    )

  return Terminations()


def wobble(step: int) -> torch.Tensor:
  """Open-loop cart targets that differ per env, so every world moves and moves differently."""
  phase = torch.arange(NUM_ENVS, dtype=torch.float32)
  return (0.3 * torch.sin(0.4 * step + phase))[:, None]


def test_partial_reset_leaves_other_envs_untouched():
  # Twin envs with identical inputs; only `env` ends episode 1 at step 5. No reset events means
  # physics does not depend on the torch RNG, so the twins' other worlds must stay identical.
  env = ManagerBasedRlEnv(cartpole_cfg(terminations=scripted_end((1,), 5)))
  twin = ManagerBasedRlEnv(cartpole_cfg(terminations=scripted_end((), 5)))
  others = [0, 2, 3]
  for k in range(5):
    env.step(wobble(k))
    twin.step(wobble(k))
  default = env.scene.default_qpos
  torch.testing.assert_close(env.sim.qpos[1], default)
  torch.testing.assert_close(env.sim.qvel[1], torch.zeros(2))
  assert not torch.allclose(twin.sim.qpos[1], default), "env 1 of the twin kept moving"
  assert torch.equal(env.sim.qpos[others], twin.sim.qpos[others])
  assert torch.equal(env.sim.qvel[others], twin.sim.qvel[others])
  assert env.episode_length_buf.tolist() == [5, 0, 5, 5]
  assert twin.episode_length_buf.tolist() == [5, 5, 5, 5]

  for k in range(5, 8):
    env.step(wobble(k))
    twin.step(wobble(k))
  assert torch.equal(env.sim.qpos[others], twin.sim.qpos[others])
  assert torch.equal(env.sim.qvel[others], twin.sim.qvel[others])
  assert torch.equal(env.obs["critic"][others], twin.obs["critic"][others])
  for i in others:
    assert not torch.allclose(env.sim.qpos[i], default), f"env {i} should have moved"
  assert env.episode_length_buf.tolist() == [8, 3, 8, 8]


def test_step_returns_obs_reward_terminated_time_outs_extras():
  env = ManagerBasedRlEnv(cartpole_cfg(terminations=TimeOutOnly(), episode_length_s=0.1))
  n = env.max_episode_length
  out = env.step(zero_action(env))
  assert len(out) == 5
  obs, reward, terminated, time_outs, extras = out
  assert set(obs) == {"actor", "critic"}
  assert obs["actor"].shape == (NUM_ENVS, 4)
  assert reward.shape == (NUM_ENVS,) and reward.dtype == torch.float32
  assert terminated.dtype == torch.bool and time_outs.dtype == torch.bool
  assert not time_outs.any() and not extras["time_outs"].any()
  _, _, terminated, time_outs, extras = run(env, n - 1)
  assert time_outs.all() and not terminated.any()
  assert torch.equal(extras["time_outs"], time_outs)
  assert env.episode_length_buf.tolist() == [0] * NUM_ENVS
  assert math.isclose(env.step_dt, env.cfg.sim.timestep * env.cfg.decimation)


# --------------------------------------------------------------------------------------------------
# class terms of every manager get reset(env_ids); joint-target commands need joint ranges


class CountingEvent:
  """A class event term that records which envs it was reset for."""

  def __init__(self, env, cfg):
    self.reset_ids: list[list[int]] = []

  def __call__(self, env, env_ids):
    pass

  def reset(self, env_ids):
    self.reset_ids.append(sorted(env_ids.tolist()))


@dataclass
class CountingEvents:
  counter: EventTermCfg = term(EventTermCfg, func=CountingEvent, mode="reset")


def test_class_event_terms_are_reset_with_the_reset_envs():
  env = ManagerBasedRlEnv(cartpole_cfg(events=CountingEvents()))
  counter = env.event_manager.terms["reset"][0]._instance
  counter.reset_ids.clear()
  env._reset_idx(torch.tensor([1, 3]))
  assert counter.reset_ids == [[1, 3]]


@dataclass
class HingeTargets:
  # The cart-pole hinge turns freely: it has no range to draw goals from.
  targets: mdp.JointTargetCommandCfg = term(mdp.JointTargetCommandCfg, entity="cartpole", joint_names=("hinge",))


def test_joint_target_command_refuses_joints_without_a_range():
  with pytest.raises(ValueError, match=r"joints \['hinge'\] have no range"):
    ManagerBasedRlEnv(cartpole_cfg(commands=HingeTargets()))
