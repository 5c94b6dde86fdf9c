"""The priors' input groups and prior-mean groups on the G1 + WUJI (or another hand: `hand_prior_input_obs`),
for the downstream tasks.

A frozen prior reads an observation group with its own layout (prior.json's input_layout). On the
whole robot these groups compute the same terms under the same names: the body prior's 5-frame
history as in BodyTracking, and the hand prior's input as in HandTracking, with the wrist taken at
the palm link (where the floating hand's root is). Each group's `actions` is its latent action term's
decoded action, as in distillation. Declare the prior-mean groups after the input groups.
"""

from __future__ import annotations

from dataclasses import dataclass

from coordex import mdp
from coordex.managers import ObsGroupCfg, ObsTermCfg, UniformNoiseCfg, term
from coordex.mdp import hand_tracking as hand
from coordex.mdp.latent_action import decoded_action, prior_mean
from coordex_tasks.robots import WUJI_JOINT_NAMES, WUJI_PALM_BODY, HandSpec
from coordex_tasks.tracking_body.body_tracking_env_cfg import BodyProprioObs

_FINGERS = {"entity": "robot", "joint_names": WUJI_JOINT_NAMES}


@dataclass
class BodyPriorInputObs(BodyProprioObs):
  """The body prior's input (450); the latent body action term is named `body`."""

  actions: ObsTermCfg = term(ObsTermCfg, func=decoded_action, params={"term": "body"}, history_length=5)


@dataclass
class HandPriorInputObs(ObsGroupCfg):
  """The hand prior's input (66) on the robot that carries the hand; the latent hand term is `hand`."""

  enable_corruption: bool = True
  wrist_velocity: ObsTermCfg = term(ObsTermCfg, func=hand.wrist_velocity_b, params={"body": WUJI_PALM_BODY},
                                    noise=UniformNoiseCfg(-0.05, 0.05))
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, params=_FINGERS, noise=UniformNoiseCfg(-0.01, 0.01))
  joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, params=_FINGERS, noise=UniformNoiseCfg(-0.5, 0.5))
  actions: ObsTermCfg = term(ObsTermCfg, func=decoded_action, params={"term": "hand"})


def hand_prior_input_obs(hand: HandSpec) -> HandPriorInputObs:
  """The hand prior's input on the G1 carrying `hand` (27 on the Dex3-1: 6 + 3 x 7)."""
  obs = HandPriorInputObs()
  obs.wrist_velocity.params["body"] = hand.palm_body
  obs.joint_pos.params["joint_names"] = obs.joint_vel.params["joint_names"] = hand.joint_names
  return obs


@dataclass
class BodyPriorMeanObs(ObsGroupCfg):
  mean: ObsTermCfg = term(ObsTermCfg, func=prior_mean, params={"term": "body"})


@dataclass
class HandPriorMeanObs(ObsGroupCfg):
  mean: ObsTermCfg = term(ObsTermCfg, func=prior_mean, params={"term": "hand"})
