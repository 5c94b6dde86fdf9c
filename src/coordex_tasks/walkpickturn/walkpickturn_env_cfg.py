"""WalkPickTurn: walk to the table, pick the cube up, turn 180 degrees holding it (paper §4, App. B;
tab:rew-walkpickturn, tab:obs-all, tab:hp-task, tab:task_success, tab:nodemo-rsi-cfg).

The same latent residual interface as WalkGrab: 28 actions on the frozen body prior (16) and hand prior
(12, EMA 0.4), the coordinated residual actor, 60 Hz control, 10 s episodes, 4096 worlds.

Stages (the command `stage`, NoDemoRSI's `StageCommand`), one-way:

    0  approach and reach: the open hand above the cube (mean palm/fingertip height 0-0.3 m above it,
       mean horizontal distance < 0.1 m), feet in a stable stance (stagger < 0.4 m), no table contact
    1  grasp and lift: grasped (nearest fingertip < 8 cm, one fingertip > 1 N) and lifted > 0.10 m
    2  turn: still holding it up, heading within 0.4 rad of the target (world yaw pi: away from the table)

Completing stage 2 is the success. NoDemoRSI resets part of the episodes into stages 1 and 2 from
snapshots the policy itself reached (`commands.stage.rsi=false` turns that off, for the comparison).

Observation (620, actor and critic alike; noise on the actor's groups only), in this order:

    task             stage one-hot 3, projected gravity 3                                      6
    body_prior       5-frame history: base angular velocity, joint pos, joint vel, decoded action   450
    hand_prior       wrist (palm) velocity 6, finger q 20, q_dot 20, decoded hand action 20    66
    last_action      the previous latent action                                              28
    hand_object      fingertip forces on the cube 15, cube pose 9, in the palm frame         24
    objects          cube pose 9, table pose 9, in the base frame                            18
    body_prior_mean  16,   hand_prior_mean  12

Rewards: every term of tab:rew-walkpickturn with its weight and stages (x the control step). The staged
sum is r = sum_i w_i 1[s = i] r_i with w = (1, 1, 1): the paper says only w_i > 0. A world past stage 2
(succeeded) keeps stage 2's terms. Where the paper is silent, the choices are:
- the stage-0 preparation point p*: 10 cm above the cube; the hand is open when its finger joints' mean
  |q - q_open| is below 0.2 rad; the palm is flat when its normal points down;
- keep-hand-open's "prog": how much the hand opened back up this step, clip(dev_t-1 - dev_t, 0, 0.02);
- the contact and force terms are lift-gated by lift > 1 cm; hold pays 1[grasped] + 1[lift > 1 cm];
  the contact count bonus is OpenFridge's 0.25 ((n - 2)+ / 3)^2; each fingertip force is clipped at 2 N;
- turn alignment is -|heading error| to the target heading;
- success does not end the episode: its bonus is paid on every step past stage 2 that the condition
  still holds (as in WalkGrab: a one-off 1000 x dt would be worth less than staying in stage 2);
- table contact: pelvis, torso, legs, the left arm with its hand and the right arm's links, not the
  right hand, which works on the table top;
- fall: pelvis tilted past 1 rad or below 0.45 m; the cube off the table (below 0.45 m) ends the
  episode as `dropped`. The evaluation's drop: the cube lifted 5 cm in a grasp, then loose below 5 cm.
Evaluation starts every episode at stage 0 (`eval_overrides`: NoDemoRSI off).
Placement: the table is fixed; the robot's start (x +-0.1 m, y +-5 cm, yaw +-0.1 rad) and the cube's
spot (x, y +-3 cm, any yaw) are drawn per episode.

The body prior defaults to the shipped WalkGrab one (the paper distils one per task; a prior from
WalkPickTurn demonstrations would replace it with `actions.body.prior=`).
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
  RewardTermCfg,
  TerminationTermCfg,
  UniformNoiseCfg,
  term,
)
from coordex.mdp import hand_object as ho
from coordex.mdp import manipulation, nodemo_rsi
from coordex.mdp.hand_object import HandObjectCfg
from coordex.mdp.latent_action import prior_mean
from coordex.mdp.metrics import JointTargetRate, SucceededWithoutFall
from coordex.mdp.nodemo_rsi import StageCommandCfg
from coordex.scene import SceneCfg
from coordex.sim import SimCfg
from coordex.train.agent_cfg import PpoRunnerCfg
from coordex_tasks.objects import CUBE_SIZE, PICK_TABLE_HEIGHT
from coordex_tasks.priors.downstream_obs import BodyPriorInputObs, BodyPriorMeanObs, HandPriorInputObs, HandPriorMeanObs
from coordex_tasks.robots import (
  G1_JOINT_NAMES,
  WUJI_FINGER_NAMES,
  WUJI_FINGERTIP_SITES,
  WUJI_JOINT_NAMES,
  WUJI_PALM_BODY,
  WUJI_PALM_SITE,
  fingertip_contact_sensors,
  g1_wuji_entity,
)
from coordex_tasks.loco_manipulation import (
  PriorCriticObs,
  FEET,
  FOOT_SENSORS,
  TABLE_PARTS_BUT_RIGHT_HAND,
  LastActionObs,
  PriorLatentActions,
  grasp_task_sim,
  residual_agent,
  foot_contact_sensors,
  table_contact_sensors,
)
from coordex_tasks.scenes import walkpickturn_scene
from coordex_tasks.walkpickturn import mdp as wpt
from coordex_tasks.walkpickturn.mdp import StageGateCfg

HAND = HandObjectCfg(
  object="cube", tip_sites=WUJI_FINGERTIP_SITES,
  tip_sensors=tuple(f"{finger}_tip_contact" for finger in WUJI_FINGER_NAMES),
  palm_site=WUJI_PALM_SITE, palm_body=WUJI_PALM_BODY, rest_height=PICK_TABLE_HEIGHT + CUBE_SIZE / 2,
  grasp_distance=0.08, grasp_distance_reduce="min", min_contacts=1, require_thumb=False,
)
"""The WUJI hand and the cube, with WalkPickTurn's grasp predicate (tab:task_success)."""

TABLE_CONTACT_SENSORS = tuple(f"{body}_table" for body in TABLE_PARTS_BUT_RIGHT_HAND)
GATES = StageGateCfg(feet=FEET, table_sensors=TABLE_CONTACT_SENSORS)
_HAND = {"hand": HAND}
_GATED = {"hand": HAND, "gates": GATES}
LEFT_ARM_JOINTS = tuple(j for j in G1_JOINT_NAMES if j.startswith("left_") and ("shoulder" in j or "elbow" in j
                                                                                or "wrist" in j))


def walkpickturn_task_scene() -> SceneCfg:
  scene = walkpickturn_scene(g1_wuji_entity(), num_envs=4096)
  scene.contact_sensors = (*scene.contact_sensors, *fingertip_contact_sensors("cube/body"),
                           *table_contact_sensors("table/table", TABLE_PARTS_BUT_RIGHT_HAND), *foot_contact_sensors())
  return scene


# -- commands, actions ---------------------------------------------------------------------------------------


def _stage_command() -> StageCommandCfg:
  return StageCommandCfg(num_stages=3, gate=wpt.stage_gate, object="cube",
                         gate_params={**_GATED, "finger_joints": WUJI_JOINT_NAMES})


@dataclass
class WalkPickTurnCommands:
  stage: StageCommandCfg = field(default_factory=_stage_command)


@dataclass
class WalkPickTurnActions(PriorLatentActions):
  pass


# -- observations --------------------------------------------------------------------------------------------

_STAGE = {"command": "stage"}
_CUBE = {"entity": "cube", "body": "body"}
_CUBE_IN_PALM = {**_CUBE, "frame_body": WUJI_PALM_BODY}
_TABLE = {"entity": "table", "body": "table"}
_POSE_NOISE = UniformNoiseCfg(-0.01, 0.01)


@dataclass
class TaskObs(ObsGroupCfg):
  enable_corruption: bool = True
  stage: ObsTermCfg = term(ObsTermCfg, func=mdp.generated_commands, params=_STAGE)
  projected_gravity: ObsTermCfg = term(ObsTermCfg, func=mdp.projected_gravity, noise=UniformNoiseCfg(-0.05, 0.05))


@dataclass
class HandObjectObs(ObsGroupCfg):
  enable_corruption: bool = True
  tip_forces: ObsTermCfg = term(ObsTermCfg, func=manipulation.fingertip_forces,
                                params={"sensors": HAND.tip_sensors, "frame_body": HAND.palm_body},
                                noise=UniformNoiseCfg(-0.5, 0.5))
  cube_pose_palm: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params=_CUBE_IN_PALM,
                                    noise=_POSE_NOISE)


@dataclass
class ObjectsObs(ObsGroupCfg):
  enable_corruption: bool = True
  cube_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params=_CUBE, noise=_POSE_NOISE)
  table_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params=_TABLE, noise=_POSE_NOISE)


@dataclass
class CriticObs(PriorCriticObs):
  """The actor's 620 terms in the actor's order, without noise."""

  stage: ObsTermCfg = term(ObsTermCfg, func=mdp.generated_commands, params=_STAGE)
  tip_forces: ObsTermCfg = term(ObsTermCfg, func=manipulation.fingertip_forces,
                                params={"sensors": HAND.tip_sensors, "frame_body": HAND.palm_body})
  cube_pose_palm: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params=_CUBE_IN_PALM)
  cube_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params=_CUBE)
  table_pose: ObsTermCfg = term(ObsTermCfg, func=manipulation.body_pose_in, params=_TABLE)
  body_prior_mean: ObsTermCfg = term(ObsTermCfg, func=prior_mean, params={"term": "body"})
  hand_prior_mean: ObsTermCfg = term(ObsTermCfg, func=prior_mean, params={"term": "hand"})


@dataclass
class WalkPickTurnObservations:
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

ALL = (0, 1, 2)
HANDLE = (1, 2)


@dataclass
class WalkPickTurnRewards:
  # termination / generic
  success: RewardTermCfg = term(RewardTermCfg, func=wpt.success_reward, weight=1000.0, params=_GATED)
  fall: RewardTermCfg = term(RewardTermCfg, func=mdp.termination_flag, weight=-10.0, params={"name": "fall"})
  action_rate: RewardTermCfg = term(RewardTermCfg, func=mdp.action_rate_l2, weight=-0.01, stages=ALL)
  joint_action_rate: RewardTermCfg = term(RewardTermCfg, func=mdp.JointTargetRateL2, weight=-0.01, stages=ALL,
                                          params={"terms": ("body", "hand")})
  left_arm_joint_vel: RewardTermCfg = term(RewardTermCfg, func=mdp.joint_vel_l2, weight=-0.01, stages=ALL,
                                           params={"joint_names": LEFT_ARM_JOINTS})
  joint_vel: RewardTermCfg = term(RewardTermCfg, func=mdp.joint_vel_l2, weight=-0.01, stages=ALL)
  large_vx: RewardTermCfg = term(RewardTermCfg, func=mdp.excess_speed, weight=-10.0, stages=ALL,
                                 params={"axis": "x", "limit": 0.5})
  large_vy: RewardTermCfg = term(RewardTermCfg, func=mdp.excess_speed, weight=-10.0, stages=ALL,
                                 params={"axis": "y", "limit": 0.5})
  large_yaw_rate: RewardTermCfg = term(RewardTermCfg, func=mdp.excess_speed, weight=-5.0, stages=ALL,
                                       params={"axis": "yaw", "limit": 0.5})
  feet_slip: RewardTermCfg = term(RewardTermCfg, func=mdp.feet_slip, weight=-5.0, stages=ALL,
                                  params={"sensors": FOOT_SENSORS, "bodies": FEET})
  table_contact: RewardTermCfg = term(RewardTermCfg, func=mdp.undesired_contacts, weight=-10.0, stages=ALL,
                                      params={"sensors": TABLE_CONTACT_SENSORS, "threshold": 5.0})
  upright: RewardTermCfg = term(RewardTermCfg, func=mdp.upright, weight=5.0, stages=ALL, params={"std": 0.2})
  # heading / command shaping
  stage_progress: RewardTermCfg = term(RewardTermCfg, func=nodemo_rsi.stage_advanced, weight=500.0, stages=ALL)
  turn_alignment: RewardTermCfg = term(RewardTermCfg, func=wpt.turn_alignment, weight=15.0, stages=(2,),
                                       params={"target": GATES.target_heading})
  heading_to_object: RewardTermCfg = term(RewardTermCfg, func=wpt.heading_to_object, weight=-10.0, stages=(0,),
                                          params=_HAND)
  # task / object-centric
  robot_object_distance: RewardTermCfg = term(RewardTermCfg, func=wpt.robot_object_distance, weight=15.0,
                                              stages=ALL, params=_HAND)
  hand_target_pose: RewardTermCfg = term(RewardTermCfg, func=wpt.hand_target_pose, weight=30.0, stages=(0,),
                                         params=_HAND)
  prep_region: RewardTermCfg = term(RewardTermCfg, func=wpt.prep_region_penalty, weight=-10.0, stages=(0,),
                                    params=_HAND)
  hand_flat: RewardTermCfg = term(RewardTermCfg, func=wpt.hand_flat, weight=-5.0, stages=(0,), params=_HAND)
  keep_hand_open: RewardTermCfg = term(RewardTermCfg, func=wpt.KeepHandOpen, weight=20.0, stages=(0,),
                                       params={**_HAND, "joint_names": WUJI_JOINT_NAMES})
  hand_object_distance: RewardTermCfg = term(RewardTermCfg, func=ho.hand_object_proximity, weight=20.0,
                                             stages=HANDLE, params=_HAND)
  fingertip_contact: RewardTermCfg = term(RewardTermCfg, func=wpt.lifted_fingertip_contact, weight=10.0,
                                          stages=HANDLE, params=_HAND)
  grasp_force: RewardTermCfg = term(RewardTermCfg, func=wpt.lifted_grasp_force, weight=10.0, stages=HANDLE,
                                    params=_HAND)
  lift_height: RewardTermCfg = term(RewardTermCfg, func=wpt.lift_height, weight=50.0, stages=HANDLE, params=_HAND)
  hold_object: RewardTermCfg = term(RewardTermCfg, func=wpt.hold_object, weight=20.0, stages=HANDLE, params=_HAND)
  not_lifted: RewardTermCfg = term(RewardTermCfg, func=wpt.not_lifted, weight=-10.0, stages=HANDLE, params=_HAND)


@dataclass
class WalkPickTurnTerminations:
  time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)
  fall: TerminationTermCfg = term(TerminationTermCfg, func=mdp.fell, params={"limit_angle": 1.0, "minimum_height": 0.45})
  dropped: TerminationTermCfg = term(TerminationTermCfg, func=ho.object_dropped,
                                     params={**_HAND, "min_height": 0.45, "max_tilt": math.pi})
  """The cube fell off the table (any tilt of a cube is fine)."""


@dataclass
class WalkPickTurnEvents:
  reset_robot: EventTermCfg = term(EventTermCfg, func=mdp.reset_root_state_uniform, mode="reset",
                                   params={"pose_range": {"x": (-0.1, 0.1), "y": (-0.05, 0.05), "yaw": (-0.1, 0.1)}})
  reset_cube: EventTermCfg = term(EventTermCfg, func=mdp.reset_root_state_uniform, mode="reset",
                                  params={"entity": "cube", "pose_range": {"x": (-0.03, 0.03), "y": (-0.03, 0.03),
                                                                           "yaw": (-math.pi, math.pi)}})
  stage_reset: EventTermCfg = term(EventTermCfg, func=nodemo_rsi.reset_to_stage_snapshot, mode="reset")
  """NoDemoRSI: declared last, it overwrites the default start with a stored stage snapshot."""


@dataclass
class WalkPickTurnMetrics:
  success: MetricTermCfg = term(MetricTermCfg, func=SucceededWithoutFall, reduce="last",
                                params={"condition": nodemo_rsi.stage_complete})
  """The success condition held at some step and the robot never fell (the paper's success)."""
  max_stage: MetricTermCfg = term(MetricTermCfg, func=nodemo_rsi.current_stage, reduce="max")
  """The furthest stage reached (3: succeeded)."""
  dropped: MetricTermCfg = term(MetricTermCfg, func=wpt.DroppedAfterLift, reduce="max", params=_HAND)
  min_heading_error_deg: MetricTermCfg = term(MetricTermCfg, func=wpt.heading_error_deg, reduce="min",
                                              params={"target": GATES.target_heading})
  """The smallest heading error from the target (world yaw pi) this episode [degrees], as the paper reports it."""
  min_tip_distance: MetricTermCfg = term(MetricTermCfg, func=wpt.min_tip_distance, reduce="min", params=_HAND)
  tip_contact: MetricTermCfg = term(MetricTermCfg, func=ho.fingertip_contact, params=_HAND)
  max_lift: MetricTermCfg = term(MetricTermCfg, func=ho.lift, reduce="max", params=_HAND)
  action_rate: MetricTermCfg = term(MetricTermCfg, func=JointTargetRate, params={"term": "body"})
  """Mean change of the decoded body joint targets per control step [rad]."""


def walkpickturn_agent() -> PpoRunnerCfg:
  return residual_agent("walkpickturn")


@dataclass
class WalkPickTurnCfg(TaskCfg, task="WalkPickTurn"):
  scene: SceneCfg = field(default_factory=walkpickturn_task_scene)
  sim: SimCfg = field(default_factory=grasp_task_sim)
  decimation: int = 4
  episode_length_s: float = 10.0
  commands: WalkPickTurnCommands = field(default_factory=WalkPickTurnCommands)
  actions: WalkPickTurnActions = field(default_factory=WalkPickTurnActions)
  observations: WalkPickTurnObservations = field(default_factory=WalkPickTurnObservations)
  rewards: WalkPickTurnRewards = field(default_factory=WalkPickTurnRewards)
  terminations: WalkPickTurnTerminations = field(default_factory=WalkPickTurnTerminations)
  events: WalkPickTurnEvents = field(default_factory=WalkPickTurnEvents)
  metrics: WalkPickTurnMetrics = field(default_factory=WalkPickTurnMetrics)
  agent: PpoRunnerCfg = field(default_factory=walkpickturn_agent)
  cpu_num_envs: int = 4
  eval_overrides: tuple[str, ...] = ("commands.stage.rsi=false",)
  """Every evaluation episode starts at stage 0: a NoDemoRSI start is not the policy's progress."""
