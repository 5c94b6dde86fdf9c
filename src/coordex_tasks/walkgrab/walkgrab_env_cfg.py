"""WalkGrab: grasp and lift the bottle from the side table while walking on, then carry it 0.5 m past the
bottle's spot, to root x > 2.5 m (paper §4, App. B; tab:rew-walkgrab, tab:obs-all, tab:hp-shared,
tab:task_success).

The policy acts in the latent spaces of the two frozen priors through the coordinated residual actor:
28 actions, a 16-d body residual (`actions.body`, its prior decodes the 29 body joints) then a 12-d hand
residual (`actions.hand`, its prior decodes the 20 WUJI joints, smoothed by an EMA of 0.4). Zero actions
are the priors' means. 60 Hz control, 15 s episodes, 4096 worlds.

Observation (618, actor and critic alike; noise on the actor's groups only), in this order:

    task             stage one-hot 1 (one stage), projected gravity 3                         4
    body_prior       5-frame history: base angular velocity, joint pos, joint vel, decoded action   450
    hand_prior       wrist (palm) velocity 6, finger q 20, q_dot 20, decoded hand action 20    66
    last_action      the previous latent action                                              28
    hand_object      fingertip forces on the bottle 15, bottle pose 9, in the palm frame     24
    objects          bottle pose 9, table pose 9, in the base frame                          18
    body_prior_mean  16,   hand_prior_mean  12

tab:obs-all lists the same terms with the bottle's palm-frame pose after the two base-frame poses; here
it sits with the fingertip forces, since the coordinated actor's hand head reads that group whole. The
critic's prior means are the actor's, computed once per step from the actor's (noisy) prior inputs,
so those 28 of its inputs carry the actor's noise.

Poses are a position and the first two rotation-matrix columns. The fingertip forces (their frame is not
in the paper) are turned from the sensors' world frame into the palm frame, like the bottle pose beside
them, so that a grasp reads the same whichever way the robot faces. The priors read `body_prior` and
`hand_prior`, whose last-action terms are the decoded actions, as in distillation.

Rewards: every term of tab:rew-walkgrab with its weight (x the control step, as every coordex reward).
Where the paper is cut off or silent, the choices are:
- hand-bottle distance: the printed formula stops after its first half, exp(-8.5 d); the second is a
  wide kernel of the same distance, exp(-2 d), which pays the reach from arm's length, where the first
  is flat;
- grasp by finger direction: the angle between the thumb's pointing direction (the joint of its tip's
  link to the tip) and the other fingers' mean one, counted while the fingertips are within 10 cm of
  the bottle;
- thumb opposition: equal weights toward the power-grasp thumb pose; others open: the 16 non-thumb
  joints against the open pose, counted while the fingertips are farther than 10 cm;
- undesired table contact: six robot parts (pelvis, torso, each leg, each arm with its hand) against
  the table, each counting once above 5 N;
- drop: the bottle's centre below 0.5 m (off the table) or its axis tilted past 1 rad; fall: the
  pelvis tilted past 1 rad or below 0.45 m; passed without grasp: the pelvis 0.25 m past the
  bottle without a grasp this episode. Fall, drop and passed-without-grasp end the episode;
- success does not end it: its bonus is paid on every step the condition holds. Rewards are x dt, so
  a one-off bonus (500 / 60) would be worth less than carrying on holding the bottle, and a policy
  would learn to stop short of the line. The evaluation's success (metric `success`) is the paper's: the
  condition held at some step and the robot never fell;
- the success line and the forward target: the paper's "root forward displacement > 2.0 m" and
  exp(-[(x - 2)^2 + y^2]) leave the layout open. Its velocity profile ends 0.5 m past the bottle, so
  here both sit 0.5 m past the bottle's spot (x = 2.5 m; the robot starts 2.7-3.0 m before the bottle).
  At the bottle itself they would pay the policy to stop where it grasps, the opposite of the task;
- forward progress: the bottle's v_x counts only up to the robot's own (`capped_by_robot`), so that
  swinging the held bottle back and forth while standing earns nothing; the paper's term reads the
  bottle alone.
Placement: the table is fixed; the robot's start (x in [-1.0, -0.7] m, y +-5 cm, yaw +-0.05 rad) and the
bottle's spot on the table (x +-8 cm, y -3..0 cm, any yaw) are drawn per episode, as in the demonstrations.

The priors default to the shipped ones under assets/priors (`actions.body.prior=`, `actions.hand.prior=`
take any distillation run's `<run>/prior`).

WalkGrabDex3 is the same task on the G1 + Dex3-1 (paper App. Real-World Demos): the body prior is the
WUJI robot's (it reads the 29 body joints only), the hand prior is a Dex3-1 one (HandPriorDex3, 12-d:
the residual interface is unchanged), and every hand term reads the Dex3-1's three fingertips, palm and
grasp pose. Its observation is 618 - 39 (hand prior input 27, not 66) - 6 (3 fingertip forces, not 5) = 573.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from coordex import mdp
from coordex.envs import TaskCfg
from coordex.managers import (
  EventTermCfg,
  MetricTermCfg,
  ObsGroupCfg,
  ObsTermCfg,
  ProfileTermCfg,
  RewardTermCfg,
  TerminationTermCfg,
  UniformNoiseCfg,
  term,
)
from coordex.mdp import hand_object as ho
from coordex.mdp import manipulation
from coordex.mdp.clip_reset import ResetFromClipsCfg
from coordex.mdp.hand_object import HandObjectCfg
from coordex.mdp.latent_action import ResidualSaturation, prior_mean
from coordex.mdp.metrics import JointTargetRate, SucceededWithoutFall
from coordex.scene import SceneCfg
from coordex.sim import SimCfg
from coordex.train.agent_cfg import PpoRunnerCfg
from coordex_tasks.objects import BOTTLE_HEIGHT, SIDE_TABLE_HEIGHT
from coordex_tasks.priors.downstream_obs import (
  BodyPriorInputObs,
  BodyPriorMeanObs,
  HandPriorInputObs,
  HandPriorMeanObs,
  hand_prior_input_obs,
)
from coordex_tasks.robots import DEX3, WUJI, HandSpec
from coordex_tasks.loco_manipulation import (
  PriorCriticObs,
  TABLE_CONTACT_SENSORS,
  LastActionObs,
  PriorLatentActions,
  grasp_task_sim,
  on_hand,
  residual_agent,
  table_contact_sensors,
  with_hand_object,
)
from coordex_tasks.scenes import WalkGrabLayout, walkgrab_scene
from coordex_tasks.walkgrab import mdp as walkgrab


def walkgrab_hand_object(hand: HandSpec) -> HandObjectCfg:
  """`hand` and the bottle: the grasp predicate's geometry and thresholds (10 cm, 1 N, 2 tips)."""
  return HandObjectCfg(
    object="bottle", tip_sites=hand.fingertip_sites, tip_sensors=hand.tip_sensors, palm_site=hand.palm_site,
    palm_body=hand.palm_body, palm_normal=hand.palm_normal, rest_height=SIDE_TABLE_HEIGHT + BOTTLE_HEIGHT / 2,
  )


def thumb_grasp_pose(hand: HandSpec) -> tuple[float, ...]:
  """The power grasp's thumb joints (the thumb-opposition term's targets)."""
  pose = hand.pose(hand.power_grasp)
  return tuple(float(pose[hand.joint_names.index(j)]) for j in hand.thumb_joints)


HAND = walkgrab_hand_object(WUJI)
"""The WUJI hand and the bottle."""
_HAND = {"hand": HAND}
THUMB_JOINTS = WUJI.thumb_joints
OTHER_FINGER_JOINTS = WUJI.other_finger_joints
THUMB_GRASP_POSE = thumb_grasp_pose(WUJI)
SUCCESS_PAST_BOTTLE = 0.5
"""The success line and the forward target, this far past the bottle's spot along x [m]."""
SUCCESS_X = WalkGrabLayout().bottle_xy[0] + SUCCESS_PAST_BOTTLE
SUCCESS_LIFT = 0.02


def walkgrab_task_scene(hand: HandSpec = WUJI) -> SceneCfg:
  scene = walkgrab_scene(hand.robot(), num_envs=4096)
  scene.contact_sensors = (*scene.contact_sensors, *hand.contact_sensors("bottle/body"),
                           *table_contact_sensors("side_table/table"))
  return scene


# -- actions -------------------------------------------------------------------------------------------------


@dataclass
class WalkGrabActions(PriorLatentActions):
  pass


# -- observations --------------------------------------------------------------------------------------------


@dataclass
class TaskObs(ObsGroupCfg):
  enable_corruption: bool = True
  stage: ObsTermCfg = term(ObsTermCfg, func=mdp.single_stage_one_hot)
  projected_gravity: ObsTermCfg = term(ObsTermCfg, func=mdp.projected_gravity, noise=UniformNoiseCfg(-0.05, 0.05))


@dataclass
class HandObjectObs(ObsGroupCfg):
  enable_corruption: bool = True
  tip_forces: ObsTermCfg = term(ObsTermCfg, func=manipulation.fingertip_forces,
                                params={"sensors": HAND.tip_sensors, "frame_body": HAND.palm_body},
                                noise=UniformNoiseCfg(-0.5, 0.5))
  bottle_pose_palm: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in,
                                      params={"entity": "bottle", "body": "body", "frame_body": HAND.palm_body},
                                      noise=UniformNoiseCfg(-0.01, 0.01))


@dataclass
class ObjectsObs(ObsGroupCfg):
  enable_corruption: bool = True
  bottle_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params={"entity": "bottle", "body": "body"},
                                 noise=UniformNoiseCfg(-0.01, 0.01))
  table_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in,
                                params={"entity": "side_table", "body": "table"}, noise=UniformNoiseCfg(-0.01, 0.01))


@dataclass
class CriticObs(PriorCriticObs):
  """The actor's 618 terms in the actor's order, without noise."""

  tip_forces: ObsTermCfg = term(ObsTermCfg, func=manipulation.fingertip_forces,
                                params={"sensors": HAND.tip_sensors, "frame_body": HAND.palm_body})
  bottle_pose_palm: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in,
                                      params={"entity": "bottle", "body": "body", "frame_body": HAND.palm_body})
  bottle_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params={"entity": "bottle", "body": "body"})
  table_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params={"entity": "side_table", "body": "table"})
  body_prior_mean: ObsTermCfg = term(ObsTermCfg, func=prior_mean, params={"term": "body"})
  hand_prior_mean: ObsTermCfg = term(ObsTermCfg, func=prior_mean, params={"term": "hand"})


@dataclass
class WalkGrabObservations:
  task: TaskObs = field(default_factory=TaskObs)
  body_prior: BodyPriorInputObs = field(default_factory=BodyPriorInputObs)
  hand_prior: HandPriorInputObs = field(default_factory=HandPriorInputObs)
  last_action: LastActionObs = field(default_factory=LastActionObs)
  hand_object: HandObjectObs = field(default_factory=HandObjectObs)
  objects: ObjectsObs = field(default_factory=ObjectsObs)
  body_prior_mean: BodyPriorMeanObs | None = field(default_factory=BodyPriorMeanObs)
  hand_prior_mean: HandPriorMeanObs | None = field(default_factory=HandPriorMeanObs)
  critic: CriticObs = field(default_factory=CriticObs)


# -- rewards, terminations -----------------------------------------------------------------------------------


@dataclass
class WalkGrabRewards:
  # task / object-centric
  hand_bottle_distance: RewardTermCfg = term(RewardTermCfg, func=ho.hand_object_distance, weight=50.0, params=_HAND)
  finger_opposition: RewardTermCfg = term(RewardTermCfg, func=ho.finger_opposition, weight=40.0, params=_HAND)
  fingertip_contact: RewardTermCfg = term(RewardTermCfg, func=ho.fingertip_contact, weight=15.0, params=_HAND)
  grasp_force: RewardTermCfg = term(RewardTermCfg, func=ho.grasp_force, weight=15.0, params=_HAND)
  palm_facing: RewardTermCfg = term(RewardTermCfg, func=ho.palm_facing, weight=15.0, params=_HAND)
  thumb_opposition: RewardTermCfg = term(RewardTermCfg, func=ho.JointPose, weight=20.0,
                                         params={"entity": "robot", "joint_names": THUMB_JOINTS,
                                                 "targets": THUMB_GRASP_POSE})
  others_open: RewardTermCfg = term(RewardTermCfg, func=ho.FingersKeptOpen, weight=-5.0,
                                    params={**_HAND, "joint_names": OTHER_FINGER_JOINTS})
  bottle_lift: RewardTermCfg = term(RewardTermCfg, func=ho.object_lift_reward, weight=100.0, params=_HAND)
  hold_bottle: RewardTermCfg = term(RewardTermCfg, func=ho.object_held, weight=100.0, params=_HAND)
  sustained_grasp: RewardTermCfg = term(RewardTermCfg, func=ho.SustainedGrasp, weight=100.0,
                                        params={**_HAND, "duration": 1.5})
  forward_progress: RewardTermCfg = term(RewardTermCfg, func=ho.object_forward_progress, weight=100.0, params=_HAND)
  # locomotion / posture
  forward_target: RewardTermCfg = term(RewardTermCfg, func=walkgrab.root_position_target, weight=25.0,
                                       params={"target": (SUCCESS_X, 0.0)})
  heading: RewardTermCfg = term(RewardTermCfg, func=walkgrab.heading_forward, weight=10.0, params={"std": 0.3})
  upright: RewardTermCfg = term(RewardTermCfg, func=mdp.upright, weight=5.0, params={"std": 0.2})
  y_below_zero: RewardTermCfg = term(RewardTermCfg, func=walkgrab.root_y_below_zero, weight=-10.0)
  # termination / generic
  success: RewardTermCfg = term(RewardTermCfg, func=walkgrab.success_reward, weight=500.0,
                                params={**_HAND, "x": SUCCESS_X, "min_lift": SUCCESS_LIFT})
  action_rate: RewardTermCfg = term(RewardTermCfg, func=mdp.action_rate_l2, weight=-0.01)
  table_contact: RewardTermCfg = term(RewardTermCfg, func=mdp.undesired_contacts, weight=-20.0,
                                      params={"sensors": TABLE_CONTACT_SENSORS, "threshold": 5.0})
  passed_without_grasp: RewardTermCfg = term(RewardTermCfg, func=mdp.termination_flag, weight=-20.0,
                                             params={"name": "passed_without_grasp"})
  time_out: RewardTermCfg = term(RewardTermCfg, func=mdp.time_out_flag, weight=-20.0,
                                 params={"unless_metric": "success"})
  """Not paid by an episode that succeeded (success does not end it, so it always runs into the limit)."""
  fall: RewardTermCfg = term(RewardTermCfg, func=mdp.termination_flag, weight=-10.0, params={"name": "fall"})
  dropped: RewardTermCfg = term(RewardTermCfg, func=ho.DropPenalty, weight=-1.0,
                                params={**_HAND, "termination": "dropped", "lifted_scale": 5.0})


@dataclass
class WalkGrabTerminations:
  time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)
  fall: TerminationTermCfg = term(TerminationTermCfg, func=mdp.fell, params={"limit_angle": 1.0, "minimum_height": 0.45})
  dropped: TerminationTermCfg = term(TerminationTermCfg, func=ho.object_dropped,
                                     params={**_HAND, "min_height": 0.5, "max_tilt": 1.0})
  passed_without_grasp: TerminationTermCfg = term(TerminationTermCfg, func=ho.PassedWithoutGrasp,
                                                  params={**_HAND, "margin": 0.25})


@dataclass
class WalkGrabEvents:
  reset_robot: EventTermCfg = term(EventTermCfg, func=mdp.reset_root_state_uniform, mode="reset",
                                   params={"pose_range": {"x": (-1.0, -0.7), "y": (-0.05, 0.05), "yaw": (-0.05, 0.05)}})
  reset_bottle: EventTermCfg = term(EventTermCfg, func=mdp.reset_root_state_uniform, mode="reset",
                                    params={"entity": "bottle", "pose_range": {"x": (-0.08, 0.08), "y": (-0.03, 0.0),
                                                                               "yaw": (-math.pi, math.pi)}})
  demo_start: ResetFromClipsCfg = term(ResetFromClipsCfg, clips="demos/walkgrab", objects=("bottle",), share=0.0,
                                       window_s=(3.5, 0.0))
  """Off (share 0), as in the paper. `events.demo_start.share=0.3` starts that share of the training
  episodes from the demonstrations' last 3.5 s, which hold the reach, the grasp, the lift and the carry
  (the first grasp comes 2.5 s before a clip's end on average); evaluation turns it off (eval_overrides)."""


@dataclass
class WalkGrabMetrics:
  """Per episode; "max" metrics say whether it ever happened (the paper's Reach, Grasp, Stop)."""

  success: MetricTermCfg = term(MetricTermCfg, func=SucceededWithoutFall, reduce="last",
                                params={"condition": walkgrab.walkgrab_success, **_HAND, "x": SUCCESS_X,
                                        "min_lift": SUCCESS_LIFT})
  """The success condition held at some step and the robot never fell (the paper's success)."""
  reach: MetricTermCfg = term(MetricTermCfg, func=ho.palm_reached, reduce="max", params={**_HAND, "distance": 0.10})
  grasp: MetricTermCfg = term(MetricTermCfg, func=ho.lifted_grasp_indicator, reduce="max",
                              params={**_HAND, "min_lift": SUCCESS_LIFT})
  stop: MetricTermCfg = term(MetricTermCfg, func=walkgrab.stopped_near_object, reduce="max",
                             params={**_HAND, "speed": 0.1, "distance": 0.5})
  action_rate: MetricTermCfg = term(MetricTermCfg, func=JointTargetRate, params={"term": "body"})
  """Mean change of the decoded body joint targets per control step [rad]."""
  body_saturation: MetricTermCfg | None = term(MetricTermCfg, func=ResidualSaturation, params={"term": "body"})
  """Share of the body residual's components at |action| >= 0.99 (on the actor's tanh bound)."""
  hand_saturation: MetricTermCfg | None = term(MetricTermCfg, func=ResidualSaturation, params={"term": "hand"})
  """The same for the hand residual's 12."""
  grasped_share: MetricTermCfg = term(MetricTermCfg, func=ho.object_held, params=_HAND)
  tip_distance: MetricTermCfg = term(MetricTermCfg, func=ho.tip_distance, params=_HAND)
  tip_contact: MetricTermCfg = term(MetricTermCfg, func=ho.fingertip_contact, params=_HAND)
  max_lift: MetricTermCfg = term(MetricTermCfg, func=ho.lift, reduce="max", params=_HAND)
  max_root_x: MetricTermCfg = term(MetricTermCfg, func=walkgrab.root_x, reduce="max")
  carried_forward: MetricTermCfg = term(MetricTermCfg, func=ho.CarriedForward, reduce="max", params=_HAND)
  """How far the bottle went along x after it was first lifted in the grasp [m]."""


@dataclass
class WalkGrabProfiles:
  velocity: ProfileTermCfg = term(ProfileTermCfg, func=walkgrab.forward_velocity_vs_distance, params=_HAND,
                                  low=-3.0, high=0.5, width=0.05, x_label="x_robot - x_bottle [m]",
                                  y_label="forward velocity, base frame [m/s]")


def walkgrab_agent() -> PpoRunnerCfg:
  return residual_agent("walkgrab")


@dataclass
class WalkGrabCfg(TaskCfg, task="WalkGrab"):
  scene: SceneCfg = field(default_factory=walkgrab_task_scene)
  sim: SimCfg = field(default_factory=grasp_task_sim)
  decimation: int = 4
  episode_length_s: float = 15.0
  actions: WalkGrabActions = field(default_factory=WalkGrabActions)
  observations: WalkGrabObservations = field(default_factory=WalkGrabObservations)
  rewards: WalkGrabRewards = field(default_factory=WalkGrabRewards)
  terminations: WalkGrabTerminations = field(default_factory=WalkGrabTerminations)
  events: WalkGrabEvents = field(default_factory=WalkGrabEvents)
  metrics: WalkGrabMetrics = field(default_factory=WalkGrabMetrics)
  profiles: WalkGrabProfiles = field(default_factory=WalkGrabProfiles)
  agent: PpoRunnerCfg = field(default_factory=walkgrab_agent)
  cpu_num_envs: int = 4
  eval_overrides: tuple[str, ...] = ("events.demo_start.share=0.0",)


# -- the Dex3-1 variant --------------------------------------------------------------------------------------

DEX3_HAND = walkgrab_hand_object(DEX3)
"""The Dex3-1 hand and the bottle."""


def _on_dex3(obs: HandObjectObs | CriticObs) -> None:
  obs.tip_forces.params.update(sensors=DEX3.tip_sensors, frame_body=DEX3.palm_body)
  obs.bottle_pose_palm.params["frame_body"] = DEX3.palm_body


def dex3_observations() -> WalkGrabObservations:
  obs = WalkGrabObservations(hand_prior=hand_prior_input_obs(DEX3))
  on_hand(obs.critic, DEX3)
  for group in (obs.hand_object, obs.critic):
    _on_dex3(group)
  return obs


def dex3_rewards() -> WalkGrabRewards:
  rewards = with_hand_object(WalkGrabRewards(), DEX3_HAND)
  rewards.thumb_opposition.params.update(joint_names=DEX3.thumb_joints, targets=thumb_grasp_pose(DEX3))
  rewards.others_open.params["joint_names"] = DEX3.other_finger_joints
  return rewards


def dex3_actions() -> WalkGrabActions:
  actions = WalkGrabActions()
  actions.hand.prior = "priors/hand_dex3_grasp/prior"
  return actions


def dex3_events() -> WalkGrabEvents:
  """Demonstration starts from the G1 + Dex3-1 recordings (the WUJI ones carry the other hand's joints)."""
  events = WalkGrabEvents()
  events.demo_start.clips = "demos/walkgrab_dex3"
  return events


@dataclass
class WalkGrabDex3Cfg(WalkGrabCfg, task="WalkGrabDex3"):
  """WalkGrab on the G1 + Dex3-1, over the shipped grasping Dex3-1 hand prior (assets/priors/hand_dex3_grasp,
  which grips within the residual's bound where the free-space Dex3-1 prior did not: docs/hands.md);
  another HandPriorDex3 or HandGraspPriorDex3 run's prior can stand in (`actions.hand.prior=<run>/prior`)."""

  scene: SceneCfg = field(default_factory=lambda: walkgrab_task_scene(DEX3))
  actions: WalkGrabActions = field(default_factory=dex3_actions)
  events: WalkGrabEvents = field(default_factory=dex3_events)
  observations: WalkGrabObservations = field(default_factory=dex3_observations)
  rewards: WalkGrabRewards = field(default_factory=dex3_rewards)
  terminations: WalkGrabTerminations = field(
    default_factory=lambda: with_hand_object(WalkGrabTerminations(), DEX3_HAND))
  metrics: WalkGrabMetrics = field(default_factory=lambda: with_hand_object(WalkGrabMetrics(), DEX3_HAND))
  profiles: WalkGrabProfiles = field(default_factory=lambda: with_hand_object(WalkGrabProfiles(), DEX3_HAND))
  agent: PpoRunnerCfg = field(default_factory=lambda: residual_agent("walkgrab_dex3"))
