"""The paper's action-space variants of WalkGrab (§4, tab:walkgrab_action_ablation): the same scene,
rewards, terminations, metrics and PPO settings; only the action interface and what follows from it
(the last-action terms, the prior means, the actor) change.

    WalkGrabAllJoint          no priors: joint targets for the 29 body and 20 finger joints (49), an MLP
                              actor [1024, 512, 256]
    WalkGrabBodyPriorHandJoint  the body prior's 16-d latent plus 20 finger joint targets (36), the
                              coordinated actor (its hand head reads hand proprioception and the
                              hand-object state, there being no hand prior mean)
    WalkGrabMonolithic        both priors (28), one MLP [1024, 512, 256] for the whole residual

Joint-space terms act as the teachers did: body target = default + 0.25 effort/kp x action, finger
target = default + 0.5 x action kept inside the joint ranges. The proprioceptive groups keep the
priors' layouts, with the joint-space action in place of the decoded one, so the observation differs
from WalkGrab's only by the last action's width and the missing prior means.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from coordex import mdp
from coordex.managers import ObsTermCfg
from coordex.mdp.latent_action import LatentPriorActionCfg
from coordex.train.agent_cfg import CoordinatedActorCfg, MlpCfg, PpoRunnerCfg
from coordex_tasks.priors.downstream_obs import BodyPriorInputObs, BodyPriorMeanObs, HandPriorInputObs, HandPriorMeanObs
from coordex_tasks.robots import G1_JOINT_NAMES, WUJI_JOINT_NAMES, g1_action_scale
from coordex_tasks.loco_manipulation import ACTOR_GROUPS
from coordex_tasks.walkgrab.walkgrab_env_cfg import (
  CriticObs,
  WalkGrabActions,
  WalkGrabCfg,
  WalkGrabMetrics,
  WalkGrabObservations,
  walkgrab_agent,
)


def _body_joints() -> mdp.JointPositionActionCfg:
  return mdp.JointPositionActionCfg(joint_names=G1_JOINT_NAMES, scale=g1_action_scale(G1_JOINT_NAMES))


def _finger_joints() -> mdp.JointPositionActionCfg:
  return mdp.JointPositionActionCfg(joint_names=WUJI_JOINT_NAMES, scale=0.5, clip_to_joint_range=True)


def _last(term_name: str, history: int = 0) -> ObsTermCfg:
  return ObsTermCfg(func=mdp.last_action, params={"term": term_name}, history_length=history)


@dataclass
class JointBodyProprioObs(BodyPriorInputObs):
  actions: ObsTermCfg = field(default_factory=lambda: _last("body", history=5))


@dataclass
class JointHandProprioObs(HandPriorInputObs):
  actions: ObsTermCfg = field(default_factory=lambda: _last("hand"))


def _critic(joint_body: bool, joint_hand: bool) -> CriticObs:
  critic = CriticObs()
  if joint_body:
    critic.body_actions, critic.body_prior_mean = _last("body", history=5), None
  if joint_hand:
    critic.hand_actions, critic.hand_prior_mean = _last("hand"), None
  return critic


def _groups(*dropped: str) -> tuple[str, ...]:
  return tuple(g for g in ACTOR_GROUPS if g not in dropped)


# -- All Joint Space -----------------------------------------------------------------------------------------


@dataclass
class AllJointActions:
  body: mdp.JointPositionActionCfg = field(default_factory=_body_joints)
  hand: mdp.JointPositionActionCfg = field(default_factory=_finger_joints)


@dataclass
class AllJointObservations(WalkGrabObservations):
  """WalkGrab's groups with the joint-space actions in the histories and no prior means."""

  body_prior: JointBodyProprioObs = field(default_factory=JointBodyProprioObs)
  hand_prior: JointHandProprioObs = field(default_factory=JointHandProprioObs)
  body_prior_mean: BodyPriorMeanObs | None = None
  hand_prior_mean: HandPriorMeanObs | None = None
  critic: CriticObs = field(default_factory=lambda: _critic(joint_body=True, joint_hand=True))


def _all_joint_agent() -> PpoRunnerCfg:
  agent = walkgrab_agent()
  agent.experiment_name = "walkgrab_all_joint"
  agent.actor = MlpCfg(hidden_dims=(1024, 512, 256))
  agent.actor_obs_groups = _groups("body_prior_mean", "hand_prior_mean")
  return agent


@dataclass
class WalkGrabAllJointCfg(WalkGrabCfg, task="WalkGrabAllJoint"):
  actions: AllJointActions = field(default_factory=AllJointActions)
  metrics: WalkGrabMetrics = field(default_factory=lambda: WalkGrabMetrics(body_saturation=None, hand_saturation=None))
  """No latent residual to saturate."""
  observations: AllJointObservations = field(default_factory=AllJointObservations)
  agent: PpoRunnerCfg = field(default_factory=_all_joint_agent)


# -- Body Prior + Hand Joint Space ---------------------------------------------------------------------------


@dataclass
class BodyPriorHandJointActions:
  body: LatentPriorActionCfg = field(default_factory=lambda: WalkGrabActions().body)
  hand: mdp.JointPositionActionCfg = field(default_factory=_finger_joints)


@dataclass
class BodyPriorHandJointObservations(WalkGrabObservations):
  """WalkGrab's groups with the joint-space hand action in the hand group and no hand prior mean."""

  hand_prior: JointHandProprioObs = field(default_factory=JointHandProprioObs)
  hand_prior_mean: HandPriorMeanObs | None = None
  critic: CriticObs = field(default_factory=lambda: _critic(joint_body=False, joint_hand=True))


def _body_prior_hand_joint_agent() -> PpoRunnerCfg:
  agent = walkgrab_agent()
  agent.experiment_name = "walkgrab_body_prior_hand_joint"
  agent.actor = CoordinatedActorCfg(hand_groups=("hand_prior", "hand_object"))
  agent.actor_obs_groups = _groups("hand_prior_mean")
  return agent


@dataclass
class WalkGrabBodyPriorHandJointCfg(WalkGrabCfg, task="WalkGrabBodyPriorHandJoint"):
  actions: BodyPriorHandJointActions = field(default_factory=BodyPriorHandJointActions)
  metrics: WalkGrabMetrics = field(default_factory=lambda: WalkGrabMetrics(hand_saturation=None))
  observations: BodyPriorHandJointObservations = field(default_factory=BodyPriorHandJointObservations)
  agent: PpoRunnerCfg = field(default_factory=_body_prior_hand_joint_agent)


# -- Monolithic Latent Residual ------------------------------------------------------------------------------


def _monolithic_agent() -> PpoRunnerCfg:
  agent = walkgrab_agent()
  agent.experiment_name = "walkgrab_monolithic"
  agent.actor = MlpCfg(hidden_dims=(1024, 512, 256))
  return agent


@dataclass
class WalkGrabMonolithicCfg(WalkGrabCfg, task="WalkGrabMonolithic"):
  agent: PpoRunnerCfg = field(default_factory=_monolithic_agent)


ABLATIONS = ("WalkGrabAllJoint", "WalkGrabBodyPriorHandJoint", "WalkGrabMonolithic")
"""The registered variants, in the paper's table order."""
