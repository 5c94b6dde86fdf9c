"""WalkGrab: grasp and lift the bottle from the side table while walking on, then carry it past x = 2 m
(paper §4, App. B; tab:rew-walkgrab, tab:obs-all, tab:hp-shared, tab:task_success).

The policy acts in the latent spaces of the two frozen priors through the coordinated residual actor:
28 actions, a 16-d body residual (`actions.body`, its prior decodes the 29 body joints) then a 12-d hand
residual (`actions.hand`, its prior decodes the 20 WUJI joints, smoothed by an EMA of 0.4). Zero actions
are the priors' means. 60 Hz control, 15 s episodes, 4096 worlds.

Observation (618, actor and critic alike; noise on the actor's groups only), in this order:

    task             stage one-hot 1 (one stage), projected gravity 3                         4
    body_prior       5-frame history: base angular velocity, joint pos, joint vel, decoded action   450
    hand_prior       wrist (palm) velocity 6, finger q 20, q_dot 20, decoded hand action 20    66
    last_action      the previous latent action                                              28
    hand_object      fingertip forces on the bottle 15, bottle pose in the palm frame 9      24
    objects          bottle pose 9, table pose 9, in the base frame                          18
    body_prior_mean  16,   hand_prior_mean  12

Poses are a position and the first two rotation-matrix columns. The priors read `body_prior` and
`hand_prior`, whose last-action terms are the decoded actions, as in distillation.

Rewards: every term of tab:rew-walkgrab with its weight (x the control step, as every coordex reward).
Where the paper is cut off or silent, the choices are:
- hand-bottle distance: the printed formula stops after its first half; the second is 1[grasped], so
  the term stays at its maximum once the bottle is held;
- grasp by finger direction: the horizontal angle at the bottle axis between the thumb tip and the
  mean of the other fingertips, counted while the fingertips are within 10 cm of the bottle;
- thumb opposition: equal weights toward the power-grasp thumb pose; others open: the 16 non-thumb
  joints against the open pose, counted while the fingertips are farther than 10 cm;
- undesired table contact: six robot parts (pelvis, torso, each leg, each arm with its hand) against
  the table, each counting once above 5 N;
- drop: the bottle's centre below 0.5 m (off the table) or its axis tilted past 1 rad; fall: the
  pelvis tilted past 1 rad or below 0.45 m; passed without grasp: the pelvis 0.25 m past the
  bottle without a grasp this episode. Fall, drop and passed-without-grasp end the episode;
- success does not end it: its bonus is paid on every step the condition holds. Rewards are x dt, so
  a one-off bonus (500 / 60) would be worth less than carrying on holding the bottle, and a policy
  would learn to stop short of x = 2 m. The evaluation's success (metric `success`) is the paper's: the
  condition held at some step and the robot never fell.
Placement: the table is fixed; the robot's start (x in [-1.0, -0.7] m, y +-5 cm, yaw +-0.05 rad) and the
bottle's spot on the table (x +-8 cm, y -3..0 cm, any yaw) are drawn per episode, as in the demonstrations.

The priors default to the shipped ones under assets/priors (`actions.body.prior=`, `actions.hand.prior=`
take any distillation run's `<run>/prior`).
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
from coordex.mdp.hand_object import HandObjectCfg
from coordex.mdp.latent_action import prior_mean
from coordex.mdp.metrics import JointTargetRate, SucceededWithoutFall
from coordex.scene import SceneCfg
from coordex.sim import SimCfg
from coordex.train.agent_cfg import PpoRunnerCfg
from coordex_tasks.objects import BOTTLE_HEIGHT, SIDE_TABLE_HEIGHT
from coordex_tasks.priors.downstream_obs import BodyPriorInputObs, BodyPriorMeanObs, HandPriorInputObs, HandPriorMeanObs
from coordex_tasks.robots import (
  WUJI_FINGER_NAMES,
  WUJI_FINGERTIP_SITES,
  WUJI_PALM_BODY,
  WUJI_PALM_SITE,
  WUJI_POWER_GRASP,
  fingertip_contact_sensors,
  g1_wuji_entity,
)
from coordex_tasks.loco_manipulation import (
  PriorCriticObs,
  TABLE_CONTACT_SENSORS,
  LastActionObs,
  PriorLatentActions,
  grasp_task_sim,
  residual_agent,
  table_contact_sensors,
)
from coordex_tasks.scenes import walkgrab_scene
from coordex_tasks.walkgrab import mdp as walkgrab

HAND = HandObjectCfg(
  object="bottle", tip_sites=WUJI_FINGERTIP_SITES,
  tip_sensors=tuple(f"{finger}_tip_contact" for finger in WUJI_FINGER_NAMES),
  palm_site=WUJI_PALM_SITE, palm_body=WUJI_PALM_BODY, rest_height=SIDE_TABLE_HEIGHT + BOTTLE_HEIGHT / 2,
)
"""The WUJI hand and the bottle: the grasp predicate's geometry and thresholds (10 cm, 1 N, 2 tips)."""
_HAND = {"hand": HAND}
THUMB_JOINTS = tuple(f"right_finger1_joint{k}" for k in range(1, 5))
OTHER_FINGER_JOINTS = tuple(f"right_finger{f}_joint{k}" for f in range(2, 6) for k in range(1, 5))
THUMB_GRASP_POSE = tuple(WUJI_POWER_GRASP[j] for j in THUMB_JOINTS)
SUCCESS_X = 2.0
SUCCESS_LIFT = 0.02

def walkgrab_task_scene() -> SceneCfg:
  scene = walkgrab_scene(g1_wuji_entity(), num_envs=4096)
  scene.contact_sensors = (*scene.contact_sensors, *fingertip_contact_sensors("bottle/body"),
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
  tip_forces: ObsTermCfg = term(ObsTermCfg, func=manipulation.fingertip_forces, params={"sensors": HAND.tip_sensors},
                                noise=UniformNoiseCfg(-0.5, 0.5))
  bottle_pose_palm: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in,
                                      params={"entity": "bottle", "body": "body", "frame_body": WUJI_PALM_BODY},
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

  tip_forces: ObsTermCfg = term(ObsTermCfg, func=manipulation.fingertip_forces, params={"sensors": HAND.tip_sensors})
  bottle_pose_palm: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in,
                                      params={"entity": "bottle", "body": "body", "frame_body": WUJI_PALM_BODY})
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
  grasped_share: MetricTermCfg = term(MetricTermCfg, func=ho.object_held, params=_HAND)
  tip_distance: MetricTermCfg = term(MetricTermCfg, func=ho.tip_distance, params=_HAND)
  tip_contact: MetricTermCfg = term(MetricTermCfg, func=ho.fingertip_contact, params=_HAND)
  max_lift: MetricTermCfg = term(MetricTermCfg, func=ho.lift, reduce="max", params=_HAND)
  max_root_x: MetricTermCfg = term(MetricTermCfg, func=walkgrab.root_x, reduce="max")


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
