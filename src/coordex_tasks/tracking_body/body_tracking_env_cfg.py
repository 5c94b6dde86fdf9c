"""BodyTracking: the privileged whole-body tracking teacher (BeyondMimic-style, no state estimator).

The G1 + WUJI robot tracks the task demonstrations (`commands.motion.motions`, the shipped WalkGrab
set by default) at 60 Hz in 10 s episodes: the policy drives the 29 body joints (target = default +
0.25 effort/kp x action) while the 20 fingers hold the reference finger pose. Values follow
BeyondMimic (PIPELINE-FACTS 2.1-2.9) with the paper's changes (App. A.1): no base linear velocity
and no anchor position in the actor, a 5-frame history of the proprioceptive terms, [1024, 512, 256]
networks, a palm-keypoint reward, and a critic that also sees the reference body velocity errors.

Actor layout (514): command 58 (reference q, q_dot of the 29 body joints), anchor orientation 6,
then 5 frames each (oldest first, term-major) of base angular velocity 3, joint positions 29
(relative to default), joint velocities 29, last action 29: 450, the body prior's input.
Where the paper is silent (the palm-keypoint term): the palm link and the five distal finger links
against their relative targets, sigma 0.1 m, weight 1.0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from coordex import mdp
from coordex.envs import TaskCfg
from coordex.managers import (
  EventTermCfg,
  ObsGroupCfg,
  ObsTermCfg,
  RewardTermCfg,
  TerminationTermCfg,
  UniformNoiseCfg,
  term,
)
from coordex.mdp import tracking
from coordex.scene import ContactSensorCfg, SceneCfg
from coordex.sim import SimCfg
from coordex.train.agent_cfg import MlpCfg, PpoAlgorithmCfg, PpoRunnerCfg
from coordex_tasks.robots import G1_JOINT_NAMES, WUJI_JOINT_NAMES, g1_action_scale, g1_wuji_entity, grasp_sim_cfg

TRACKED_BODIES = (
  "pelvis", "left_hip_roll_link", "left_knee_link", "left_ankle_roll_link", "right_hip_roll_link", "right_knee_link",
  "right_ankle_roll_link", "torso_link", "left_shoulder_roll_link", "left_elbow_link", "left_wrist_yaw_link",
  "right_shoulder_roll_link", "right_elbow_link", "right_wrist_yaw_link",
)
"""BeyondMimic's 14 bodies; the anchor is torso_link."""
HAND_KEYPOINTS = ("right_palm_link", *(f"right_finger{f}_link4" for f in range(1, 6)))
"""Palm and distal finger links: the palm-keypoint reward's bodies."""
END_EFFECTORS = ("left_ankle_roll_link", "right_ankle_roll_link", "left_wrist_yaw_link", "right_wrist_yaw_link")
_CONTACT_BODIES = ("pelvis", "torso_link", "left_hip_roll_link", "right_hip_roll_link", "left_knee_link", "right_knee_link",
                   "left_shoulder_roll_link", "right_shoulder_roll_link", "left_elbow_link", "right_elbow_link")
UNDESIRED_CONTACTS = tuple(f"{b}_ground" for b in _CONTACT_BODIES)

VELOCITY_RANGE = {"x": (-0.5, 0.5), "y": (-0.5, 0.5), "z": (-0.2, 0.2), "roll": (-0.52, 0.52), "pitch": (-0.52, 0.52),
                  "yaw": (-0.78, 0.78)}


def body_tracking_scene() -> SceneCfg:
  return SceneCfg(
    num_envs=4096, entities={"robot": g1_wuji_entity()},
    contact_sensors=tuple(ContactSensorCfg(name=f"{b}_ground", body=f"robot/{b}", other_body="world",
                                           other_subtree=False) for b in _CONTACT_BODIES),
  )


@dataclass
class BodyTrackingCommands:
  motion: mdp.MotionCommandCfg = term(
    mdp.MotionCommandCfg, motions="demos/walkgrab",
    body_names=TRACKED_BODIES + HAND_KEYPOINTS, anchor_body="torso_link", command_joints=G1_JOINT_NAMES,
  )


@dataclass
class BodyTrackingActions:
  joint_pos: mdp.JointPositionActionCfg = term(
    mdp.JointPositionActionCfg, joint_names=G1_JOINT_NAMES, scale=g1_action_scale(G1_JOINT_NAMES),
  )
  fingers: tracking.ReferenceJointPositionActionCfg = term(
    tracking.ReferenceJointPositionActionCfg, command="motion", joint_names=WUJI_JOINT_NAMES,
  )


_BODY = {"joint_names": G1_JOINT_NAMES}
_MOTION = {"command": "motion"}


@dataclass
class BodyGoalObs(ObsGroupCfg):
  """The actor's goal part (64): the command and the reference anchor orientation."""

  enable_corruption: bool = True
  command: ObsTermCfg = term(ObsTermCfg, func=mdp.generated_commands, params={"command": "motion"})
  motion_anchor_ori_b: ObsTermCfg = term(ObsTermCfg, func=tracking.motion_anchor_ori_b, params=_MOTION,
                                         noise=UniformNoiseCfg(-0.05, 0.05))


@dataclass
class BodyProprioObs(ObsGroupCfg):
  """The actor's proprioceptive part (450, the 5-frame history): the body prior's input."""

  enable_corruption: bool = True
  base_ang_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.base_ang_vel, noise=UniformNoiseCfg(-0.2, 0.2), history_length=5)
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, params=_BODY, noise=UniformNoiseCfg(-0.01, 0.01),
                               history_length=5)
  joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, params=_BODY, noise=UniformNoiseCfg(-0.5, 0.5),
                               history_length=5)
  actions: ObsTermCfg = term(ObsTermCfg, func=mdp.last_action, history_length=5)


@dataclass
class BodyTrackingActorObs(BodyProprioObs, BodyGoalObs):
  """Goal then proprioception (514); dataclass fields follow the bases from the last one."""


@dataclass
class BodyTrackingCriticObs(ObsGroupCfg):
  command: ObsTermCfg = term(ObsTermCfg, func=mdp.generated_commands, params={"command": "motion"})
  motion_anchor_pos_b: ObsTermCfg = term(ObsTermCfg, func=tracking.motion_anchor_pos_b, params=_MOTION)
  motion_anchor_ori_b: ObsTermCfg = term(ObsTermCfg, func=tracking.motion_anchor_ori_b, params=_MOTION)
  body_pos: ObsTermCfg = term(ObsTermCfg, func=tracking.robot_body_pos_b, params=_MOTION)
  body_ori: ObsTermCfg = term(ObsTermCfg, func=tracking.robot_body_ori_b, params=_MOTION)
  body_velocity_error: ObsTermCfg = term(ObsTermCfg, func=tracking.body_velocity_error, params=_MOTION)
  base_lin_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.base_lin_vel)
  base_ang_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.base_ang_vel)
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, params=_BODY)
  joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, params=_BODY)
  actions: ObsTermCfg = term(ObsTermCfg, func=mdp.last_action)


@dataclass
class BodyTrackingObservations:
  actor: BodyTrackingActorObs = field(default_factory=BodyTrackingActorObs)
  critic: BodyTrackingCriticObs = field(default_factory=BodyTrackingCriticObs)


_BODIES = {"command": "motion", "body_names": TRACKED_BODIES}


@dataclass
class BodyTrackingRewards:
  anchor_pos: RewardTermCfg = term(RewardTermCfg, func=tracking.anchor_pos_error_exp, weight=0.5, params={"std": 0.3})
  anchor_ori: RewardTermCfg = term(RewardTermCfg, func=tracking.anchor_ori_error_exp, weight=0.5, params={"std": 0.4})
  body_pos: RewardTermCfg = term(RewardTermCfg, func=tracking.body_pos_relative_error_exp, weight=1.0,
                                 params={**_BODIES, "std": 0.3})
  body_ori: RewardTermCfg = term(RewardTermCfg, func=tracking.body_ori_relative_error_exp, weight=1.0,
                                 params={**_BODIES, "std": 0.4})
  body_lin_vel: RewardTermCfg = term(RewardTermCfg, func=tracking.body_lin_vel_error_exp, weight=1.0,
                                     params={**_BODIES, "std": 1.0})
  body_ang_vel: RewardTermCfg = term(RewardTermCfg, func=tracking.body_ang_vel_error_exp, weight=1.0,
                                     params={**_BODIES, "std": 3.14})
  palm_keypoints: RewardTermCfg = term(RewardTermCfg, func=tracking.body_pos_relative_error_exp, weight=1.0,
                                       params={"command": "motion", "body_names": HAND_KEYPOINTS, "std": 0.1})
  action_rate: RewardTermCfg = term(RewardTermCfg, func=mdp.action_rate_l2, weight=-0.1)
  joint_limit: RewardTermCfg = term(RewardTermCfg, func=mdp.joint_pos_limits, weight=-10.0)
  undesired_contacts: RewardTermCfg = term(RewardTermCfg, func=tracking.undesired_contacts, weight=-0.1,
                                           params={"sensors": UNDESIRED_CONTACTS})


@dataclass
class BodyTrackingTerminations:
  time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)
  motion_end: TerminationTermCfg = term(TerminationTermCfg, func=mdp.motion_ended, time_out=True)
  anchor_pos: TerminationTermCfg = term(TerminationTermCfg, func=tracking.anchor_height_error, params={"threshold": 0.25})
  anchor_ori: TerminationTermCfg = term(TerminationTermCfg, func=tracking.anchor_gravity_error, params={"threshold": 0.8})
  end_effector_pos: TerminationTermCfg = term(TerminationTermCfg, func=tracking.body_height_error,
                                              params={"threshold": 0.25, "body_names": END_EFFECTORS})


@dataclass
class BodyTrackingEvents:
  friction: EventTermCfg = term(EventTermCfg, func=mdp.randomize_friction, mode="startup",
                                params={"friction_range": (0.3, 1.6)})
  encoder_offset: EventTermCfg = term(EventTermCfg, func=mdp.randomize_joint_default_offset, mode="startup",
                                      params={"offset_range": (-0.01, 0.01), "joint_names": G1_JOINT_NAMES})
  torso_com: EventTermCfg = term(EventTermCfg, func=mdp.randomize_com_offset, mode="startup",
                                 params={"offset_range": {"x": (-0.025, 0.025), "y": (-0.05, 0.05), "z": (-0.05, 0.05)}})
  reference_state: EventTermCfg = term(
    EventTermCfg, func=mdp.reset_to_motion, mode="reset",
    params={"command": "motion", "joint_position_range": (-0.1, 0.1), "velocity_range": VELOCITY_RANGE,
            "pose_range": {"x": (-0.05, 0.05), "y": (-0.05, 0.05), "z": (-0.01, 0.01), "roll": (-0.1, 0.1),
                           "pitch": (-0.1, 0.1), "yaw": (-0.2, 0.2)}},
  )
  push_robot: EventTermCfg = term(EventTermCfg, func=mdp.push_by_setting_velocity, mode="interval",
                                  interval_range_s=(1.0, 3.0), params={"velocity_range": VELOCITY_RANGE})


def _body_tracking_sim() -> SimCfg:
  # Tracking terms read body poses and velocities right after a reset, and nothing else the forward
  # computes (no contact or sensor observation): kinematics suffice (tests/test_body_tracking.py).
  return grasp_sim_cfg(per_world_fields=("geom_friction", "body_ipos"), reset_forward="kinematics")


def body_tracking_agent() -> PpoRunnerCfg:
  return PpoRunnerCfg(
    num_steps_per_env=24, max_iterations=30000, save_interval=500, experiment_name="body_tracking",
    actor=MlpCfg(hidden_dims=(1024, 512, 256)), critic=MlpCfg(hidden_dims=(1024, 512, 256)),
    algorithm=PpoAlgorithmCfg(entropy_coef=0.005, learning_rate=1.0e-3, desired_kl=0.01, num_learning_epochs=5,
                              num_mini_batches=4, max_grad_norm=1.0),
  )


@dataclass
class BodyTrackingCfg(TaskCfg, task="BodyTracking"):
  scene: SceneCfg = field(default_factory=body_tracking_scene)
  sim: SimCfg = field(default_factory=_body_tracking_sim)
  decimation: int = 4
  episode_length_s: float = 10.0
  commands: BodyTrackingCommands = field(default_factory=BodyTrackingCommands)
  actions: BodyTrackingActions = field(default_factory=BodyTrackingActions)
  observations: BodyTrackingObservations = field(default_factory=BodyTrackingObservations)
  rewards: BodyTrackingRewards = field(default_factory=BodyTrackingRewards)
  terminations: BodyTrackingTerminations = field(default_factory=BodyTrackingTerminations)
  events: BodyTrackingEvents = field(default_factory=BodyTrackingEvents)
  agent: PpoRunnerCfg = field(default_factory=body_tracking_agent)
  cpu_num_envs: int = 4
