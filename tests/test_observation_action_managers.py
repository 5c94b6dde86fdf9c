"""Observation and action managers, on the Cartpole task with scripted terms (see scripted_terms.py)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import pytest
import torch
from scripted_terms import (
  NUM_ENVS,
  cartpole_cfg,
  const_obs,
  envs_at_step,
  flat_obs,
  signed_step_obs,
  step_obs,
  too_many_rows_obs,
  with_hinge_actuator,
  zero_action,
)

from coordex import mdp
from coordex.envs import ManagerBasedRlEnv
from coordex.managers import (
  GaussianNoiseCfg,
  ObsGroupCfg,
  ObsTermCfg,
  TerminationTermCfg,
  UniformNoiseCfg,
  term,
)
from coordex.scene import ActuatorCfg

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




def test_delayed_targets_reach_the_actuators_that_many_steps_late():
  @dataclass
  class Delayed:
    cart: mdp.JointPositionActionCfg = term(
      mdp.JointPositionActionCfg, entity="cartpole", joint_names=("slider",), use_default_offset=False,
      delay_steps=(0, 2),
    )

  env = ManagerBasedRlEnv(cartpole_cfg(actions=Delayed()))
  term_ = env.action_manager.terms["cart"]
  term_.delay[:] = torch.tensor([0, 1, 2, 2])
  sent = []
  for k in range(1, 5):
    env.step(torch.full((NUM_ENVS, 1), 0.1 * k))
    sent.append(env.sim.ctrl[:, 0].clone())
  sent = torch.stack(sent)  # (step, world)
  # World 0 gets each target at once; world 1 one step later; worlds 2-3 two steps later, after
  # sending the episode's zero-action target (here 0: no default offset) while the line fills.
  torch.testing.assert_close(sent[:, 0], torch.tensor([0.1, 0.2, 0.3, 0.4]))
  torch.testing.assert_close(sent[:, 1], torch.tensor([0.0, 0.1, 0.2, 0.3]))
  torch.testing.assert_close(sent[:, 2], torch.tensor([0.0, 0.0, 0.1, 0.2]))
  # A reset clears the line and draws a delay from the declared range.
  env._reset_idx(torch.tensor([2]))
  assert int(term_.delay[2]) in (0, 1, 2)
  assert torch.all(term_._history[:, 2] == 0.0)
  with pytest.raises(ValueError, match="delay_steps"):
    mdp.JointPositionActionCfg(delay_steps=(2, 1))


def test_targets_clipped_to_the_joint_range_and_the_excess_is_penalized():
  @dataclass
  class Bounded:
    pole: mdp.JointPositionActionCfg = term(
      mdp.JointPositionActionCfg, entity="cartpole", joint_names=("slider",), use_default_offset=False,
      clip_to_joint_range=True,
    )

  env = ManagerBasedRlEnv(cartpole_cfg(actions=Bounded()))
  term_ = env.action_manager.terms["pole"]
  low, high = float(term_.range_low[0]), float(term_.range_high[0])
  asked = torch.tensor([[low - 0.5], [0.5 * (low + high)], [high + 0.25], [high]])
  env.step(asked)
  torch.testing.assert_close(env.sim.ctrl[:, 0], asked[:, 0].clamp(low, high))
  torch.testing.assert_close(term_.unclipped_target, asked)
  torch.testing.assert_close(mdp.action_target_out_of_range(env, "pole"), torch.tensor([0.5, 0.0, 0.25, 0.0]))
  torch.testing.assert_close(mdp.action_target_out_of_range_fraction(env, "pole"), torch.tensor([1.0, 0.0, 1.0, 0.0]))
