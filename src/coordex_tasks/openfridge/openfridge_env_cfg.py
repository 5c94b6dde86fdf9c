"""OpenFridge: grasp the fridge handle and open the door past 60 degrees while stepping back, then hold it
(paper §4, App. B; tab:rew-fridge, tab:obs-all, tab:hp-task, tab:task_success).

The same latent residual interface as WalkGrab: 28 actions on the frozen body prior (16) and hand prior
(12, EMA 0.4), the coordinated residual actor, 60 Hz control, 7 s episodes, 4096 worlds. One stage: the
phases come from the contact predicate c inside the terms (a fingertip pressing on the door or handle).

Observation (629, actor and critic alike; noise on the actor's groups only), in this order:

    task             stage one-hot 1 (one stage), projected gravity 3                          4
    body_prior       5-frame history: base angular velocity, joint pos, joint vel, decoded action   450
    hand_prior       wrist (palm) velocity 6, finger q 20, q_dot 20, decoded hand action 20     66
    last_action      the previous latent action                                               28
    hand_object      fingertip forces on the door 15, handle point 9, in the palm frame       24
    objects          fridge 9, handle point 9, door 9 (poses in the base frame), door angle and speed 2   29
    body_prior_mean  16,   hand_prior_mean  12

tab:obs-all lists the handle's palm-frame pose after the base-frame poses; here it sits with the
fingertip forces, since the coordinated actor's hand head reads that group whole (as in WalkGrab).

Rewards: every term of tab:rew-fridge with its weight and caps (x the control step). Where the paper is
silent, the choices are:
- c: at least one fingertip sensor (against the door body, which carries the handle) above 1 N;
- the held-open counter (tab:task_success) counts control steps with the door >= 35 degrees and c, over
  the whole episode; door held open pays clip(seconds of the current hold / 1 s, 0, 1), so it stops
  paying when the door is let go (secs(.) read as for WalkGrab's sustained grasp);
- door open progress and closing use the hinge speed in rad/s, as printed (0.02 rad/s saturates them);
- hand far from handle: the palm more than 0.6 m from the handle point, which ends the episode
  (at the start it is about 0.3 m);
- fall: pelvis tilted past 1 rad or below 0.45 m;
- success does not end the episode: its bonus is paid on every step the condition holds (as in WalkGrab:
  a one-off 1000 x dt would be worth less than holding the door on).
Placement: the fridge is fixed with the door closed; the robot's start is drawn per episode (x, y +-3 cm,
yaw +-0.05 rad).

The body prior defaults to the shipped WalkGrab one; the paper distils one from OpenFridge demonstrations
(`actions.body.prior=` takes it once they exist).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from coordex import mdp
from coordex.envs import TaskCfg
from coordex.managers import (
  EventTermCfg,
  MetricTermCfg,
  ObsGroupCfg,
  ObsTermCfg,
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
from coordex_tasks.loco_manipulation import (
  PriorCriticObs,
  FEET,
  FOOT_SENSORS,
  LastActionObs,
  PriorLatentActions,
  foot_contact_sensors,
  grasp_task_sim,
  residual_agent,
)
from coordex_tasks.openfridge import mdp as fridge
from coordex_tasks.openfridge.mdp import DoorCfg
from coordex_tasks.priors.downstream_obs import BodyPriorInputObs, BodyPriorMeanObs, HandPriorInputObs, HandPriorMeanObs
from coordex_tasks.robots import (
  WUJI_FINGER_NAMES,
  WUJI_FINGERTIP_SITES,
  WUJI_PALM_BODY,
  WUJI_PALM_SITE,
  fingertip_contact_sensors,
  g1_wuji_entity,
)
from coordex_tasks.scenes import openfridge_scene

HAND = HandObjectCfg(
  object="fridge", object_site="handle_grasp", tip_sites=WUJI_FINGERTIP_SITES,
  tip_sensors=tuple(f"{finger}_tip_contact" for finger in WUJI_FINGER_NAMES),
  palm_site=WUJI_PALM_SITE, palm_body=WUJI_PALM_BODY,
)
"""The WUJI hand and the fridge's handle point; its fingertip sensors read the door body (door and handle)."""
DOOR = DoorCfg()
_HAND = {"hand": HAND}
_DOOR = {"hand": HAND, "door": DOOR}


def openfridge_task_scene() -> SceneCfg:
  scene = openfridge_scene(g1_wuji_entity(), num_envs=4096)
  scene.contact_sensors = (*scene.contact_sensors, *fingertip_contact_sensors("fridge/door"), *foot_contact_sensors())
  return scene


@dataclass
class OpenFridgeActions(PriorLatentActions):
  pass


# -- observations --------------------------------------------------------------------------------------------

_FRIDGE = {"entity": "fridge", "body": "cabinet"}
_DOOR_BODY = {"entity": "fridge", "body": "door"}
_HANDLE = {"entity": "fridge", "site": "handle_grasp"}
_HANDLE_IN_PALM = {**_HANDLE, "frame_body": WUJI_PALM_BODY}
_POSE_NOISE = UniformNoiseCfg(-0.01, 0.01)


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
  handle_pose_palm: ObsTermCfg = term(ObsTermCfg, func=manipulation.site_pose_in, params=_HANDLE_IN_PALM,
                                      noise=_POSE_NOISE)


@dataclass
class ObjectsObs(ObsGroupCfg):
  enable_corruption: bool = True
  fridge_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params=_FRIDGE, noise=_POSE_NOISE)
  handle_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.site_pose_in, params=_HANDLE, noise=_POSE_NOISE)
  door_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params=_DOOR_BODY, noise=_POSE_NOISE)
  door_joint: ObsTermCfg = term(ObsTermCfg, func=fridge.door_state, params={"door": DOOR},
                                noise=UniformNoiseCfg(-0.01, 0.01))


@dataclass
class CriticObs(PriorCriticObs):
  """The actor's 629 terms in the actor's order, without noise."""

  tip_forces: ObsTermCfg = term(ObsTermCfg, func=manipulation.fingertip_forces,
                                params={"sensors": HAND.tip_sensors, "frame_body": HAND.palm_body})
  handle_pose_palm: ObsTermCfg = term(ObsTermCfg, func=manipulation.site_pose_in, params=_HANDLE_IN_PALM)
  fridge_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params=_FRIDGE)
  handle_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.site_pose_in, params=_HANDLE)
  door_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params=_DOOR_BODY)
  door_joint: ObsTermCfg = term(ObsTermCfg, func=fridge.door_state, params={"door": DOOR})
  body_prior_mean: ObsTermCfg = term(ObsTermCfg, func=prior_mean, params={"term": "body"})
  hand_prior_mean: ObsTermCfg = term(ObsTermCfg, func=prior_mean, params={"term": "hand"})


@dataclass
class OpenFridgeObservations:
  task: TaskObs = field(default_factory=TaskObs)
  body_prior: BodyPriorInputObs = field(default_factory=BodyPriorInputObs)
  hand_prior: HandPriorInputObs = field(default_factory=HandPriorInputObs)
  last_action: LastActionObs = field(default_factory=LastActionObs)
  hand_object: HandObjectObs = field(default_factory=HandObjectObs)
  objects: ObjectsObs = field(default_factory=ObjectsObs)
  body_prior_mean: BodyPriorMeanObs = field(default_factory=BodyPriorMeanObs)
  hand_prior_mean: HandPriorMeanObs = field(default_factory=HandPriorMeanObs)
  critic: CriticObs = field(default_factory=CriticObs)


# -- rewards, terminations -----------------------------------------------------------------------------------


@dataclass
class OpenFridgeRewards:
  # task / object-centric
  hand_handle_distance: RewardTermCfg = term(RewardTermCfg, func=ho.hand_object_proximity, weight=30.0, params=_HAND)
  door_open_amount: RewardTermCfg = term(RewardTermCfg, func=fridge.door_open_amount, weight=30.0, params=_DOOR)
  door_open_progress: RewardTermCfg = term(RewardTermCfg, func=fridge.door_open_progress, weight=20.0, params=_DOOR)
  door_held_open: RewardTermCfg = term(RewardTermCfg, func=fridge.DoorHeldOpenReward, weight=100.0, params=_DOOR)
  door_closing: RewardTermCfg = term(RewardTermCfg, func=fridge.door_closing, weight=-20.0, params={"door": DOOR})
  backward_progress: RewardTermCfg = term(RewardTermCfg, func=fridge.backward_progress, weight=20.0, params=_HAND)
  fingertip_contact: RewardTermCfg = term(RewardTermCfg, func=ho.fingertip_contact_count, weight=15.0, params=_HAND)
  thumb_contact: RewardTermCfg = term(RewardTermCfg, func=ho.thumb_contact, weight=10.0, params=_HAND)
  # termination / generic
  success: RewardTermCfg = term(RewardTermCfg, func=fridge.SuccessReward, weight=1000.0, params=_DOOR)
  action_rate: RewardTermCfg = term(RewardTermCfg, func=mdp.action_rate_l2, weight=-0.01, params={"max_value": 100.0})
  joint_action_rate: RewardTermCfg = term(RewardTermCfg, func=mdp.JointTargetRateL2, weight=-0.01,
                                          params={"terms": ("body", "hand"), "max_value": 50.0})
  joint_vel: RewardTermCfg = term(RewardTermCfg, func=mdp.joint_vel_l2, weight=-0.01, params={"max_value": 200.0})
  feet_slip: RewardTermCfg = term(RewardTermCfg, func=mdp.feet_slip, weight=-5.0,
                                  params={"sensors": FOOT_SENSORS, "bodies": FEET, "threshold": 5.0, "max_value": 2.0})
  large_vx: RewardTermCfg = term(RewardTermCfg, func=mdp.excess_speed, weight=-8.0,
                                 params={"axis": "x", "limit": 0.8, "max_excess": 2.0})
  large_vy: RewardTermCfg = term(RewardTermCfg, func=mdp.excess_speed, weight=-10.0,
                                 params={"axis": "y", "limit": 0.35, "max_excess": 2.0})
  large_yaw_rate: RewardTermCfg = term(RewardTermCfg, func=mdp.excess_speed, weight=-10.0,
                                       params={"axis": "yaw", "limit": 0.6, "max_excess": 5.0})
  hand_far: RewardTermCfg = term(RewardTermCfg, func=mdp.termination_flag, weight=-20.0, params={"name": "hand_far"})
  time_out: RewardTermCfg = term(RewardTermCfg, func=mdp.time_out_flag, weight=-20.0,
                                 params={"unless_metric": "success"})
  """Not paid by an episode that succeeded (success does not end it, so it always runs into the limit)."""
  fall: RewardTermCfg = term(RewardTermCfg, func=mdp.termination_flag, weight=-10.0, params={"name": "fall"})


@dataclass
class OpenFridgeTerminations:
  time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)
  fall: TerminationTermCfg = term(TerminationTermCfg, func=mdp.fell, params={"limit_angle": 1.0, "minimum_height": 0.45})
  hand_far: TerminationTermCfg = term(TerminationTermCfg, func=fridge.hand_far, params={**_HAND, "distance": 0.6})


@dataclass
class OpenFridgeEvents:
  reset_robot: EventTermCfg = term(EventTermCfg, func=mdp.reset_root_state_uniform, mode="reset",
                                   params={"pose_range": {"x": (-0.03, 0.03), "y": (-0.03, 0.03), "yaw": (-0.05, 0.05)}})


@dataclass
class OpenFridgeMetrics:
  success: MetricTermCfg = term(MetricTermCfg, func=SucceededWithoutFall, reduce="last",
                                params={"condition": fridge.SuccessReward, **_DOOR})
  """The success condition held at some step and the robot never fell (the paper's success)."""
  max_door_angle: MetricTermCfg = term(MetricTermCfg, func=fridge.door_angle_deg, reduce="max", params={"door": DOOR})
  """[deg]"""
  final_door_angle: MetricTermCfg = term(MetricTermCfg, func=fridge.door_angle_deg, reduce="last",
                                         params={"door": DOOR})
  """[deg]"""
  held_open_s: MetricTermCfg = term(MetricTermCfg, func=fridge.HeldOpenSeconds, reduce="last", params=_DOOR)
  hand_handle_distance: MetricTermCfg = term(MetricTermCfg, func=ho.palm_distance, params=_HAND)
  tip_contact: MetricTermCfg = term(MetricTermCfg, func=ho.fingertip_contact, params=_HAND)
  backward_distance: MetricTermCfg = term(MetricTermCfg, func=fridge.BackwardDistance, reduce="max")
  action_rate: MetricTermCfg = term(MetricTermCfg, func=JointTargetRate, params={"term": "body"})
  """Mean change of the decoded body joint targets per control step [rad]."""


def openfridge_agent() -> PpoRunnerCfg:
  return residual_agent("openfridge")


@dataclass
class OpenFridgeCfg(TaskCfg, task="OpenFridge"):
  scene: SceneCfg = field(default_factory=openfridge_task_scene)
  sim: SimCfg = field(default_factory=grasp_task_sim)
  decimation: int = 4
  episode_length_s: float = 7.0
  actions: OpenFridgeActions = field(default_factory=OpenFridgeActions)
  observations: OpenFridgeObservations = field(default_factory=OpenFridgeObservations)
  rewards: OpenFridgeRewards = field(default_factory=OpenFridgeRewards)
  terminations: OpenFridgeTerminations = field(default_factory=OpenFridgeTerminations)
  events: OpenFridgeEvents = field(default_factory=OpenFridgeEvents)
  metrics: OpenFridgeMetrics = field(default_factory=OpenFridgeMetrics)
  agent: PpoRunnerCfg = field(default_factory=openfridge_agent)
  cpu_num_envs: int = 4
