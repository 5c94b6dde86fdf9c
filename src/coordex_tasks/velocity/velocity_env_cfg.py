"""G1 base-velocity tracking on flat ground, trained AGILE-style: the policy walks with legs and waist
while both arms follow randomly wandering joint targets, so the gait learns to carry any arm motion
(later an operator's IK) as a disturbance.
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
from coordex.scene import ContactSensorCfg, SceneCfg
from coordex.sim import SimCfg
from coordex.train.agent_cfg import MlpCfg, PpoAlgorithmCfg, PpoRunnerCfg
from coordex_tasks.robots import G1_ARM_JOINTS, G1_LEG_JOINTS, G1_WAIST_JOINTS, g1_action_scale, g1_entity

POLICY_JOINTS = G1_LEG_JOINTS + G1_WAIST_JOINTS
FEET_SENSORS = ("left_foot_contact", "right_foot_contact")
_FOOT_GEOMS = (r"(left|right)_foot\d_collision",)


def _ground_contact(name: str, body: str) -> ContactSensorCfg:
  # Only the world body's own geoms (the ground): with its subtree, a hand brushing the torso would
  # count as an illegal contact, and the arms wander by design.
  return ContactSensorCfg(name=name, body=f"robot/{body}", other_body="world", other_subtree=False)


def g1_velocity_scene() -> SceneCfg:
  return SceneCfg(
    num_envs=4096,
    entities={"robot": g1_entity()},
    contact_sensors=(
      _ground_contact("left_foot_contact", "left_ankle_roll_link"),
      _ground_contact("right_foot_contact", "right_ankle_roll_link"),
      _ground_contact("torso_contact", "torso_link"),
    ),
  )


@dataclass
class G1VelocityCommands:
  base_velocity: mdp.UniformVelocityCommandCfg = term(
    mdp.UniformVelocityCommandCfg, resampling_time_range=(10.0, 10.0),
    lin_vel_x=(-0.5, 1.0), lin_vel_y=(-0.5, 0.5), ang_vel_z=(-1.0, 1.0),
  )
  arm_targets: mdp.JointTargetCommandCfg = term(
    mdp.JointTargetCommandCfg, resampling_time_range=(1.0, 3.0), joint_names=G1_ARM_JOINTS,
    range_fraction=0.5, max_speed=1.5,
  )


@dataclass
class G1VelocityActions:
  joint_pos: mdp.JointPositionActionCfg = term(
    mdp.JointPositionActionCfg, joint_names=POLICY_JOINTS, scale=g1_action_scale(POLICY_JOINTS)
  )
  arms: mdp.CommandedJointPositionActionCfg = term(mdp.CommandedJointPositionActionCfg, command="arm_targets")


@dataclass
class G1VelocityActorObs(ObsGroupCfg):
  enable_corruption: bool = True
  base_ang_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.base_ang_vel, noise=UniformNoiseCfg(-0.2, 0.2))
  projected_gravity: ObsTermCfg = term(ObsTermCfg, func=mdp.projected_gravity, noise=UniformNoiseCfg(-0.05, 0.05))
  velocity_command: ObsTermCfg = term(ObsTermCfg, func=mdp.generated_commands, params={"command": "base_velocity"})
  arm_command: ObsTermCfg = term(ObsTermCfg, func=mdp.generated_commands, params={"command": "arm_targets"})
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, noise=UniformNoiseCfg(-0.01, 0.01))
  joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, noise=UniformNoiseCfg(-1.5, 1.5))
  actions: ObsTermCfg = term(ObsTermCfg, func=mdp.last_action)


@dataclass
class G1VelocityCriticObs(ObsGroupCfg):
  base_lin_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.base_lin_vel)
  base_ang_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.base_ang_vel)
  projected_gravity: ObsTermCfg = term(ObsTermCfg, func=mdp.projected_gravity)
  velocity_command: ObsTermCfg = term(ObsTermCfg, func=mdp.generated_commands, params={"command": "base_velocity"})
  arm_command: ObsTermCfg = term(ObsTermCfg, func=mdp.generated_commands, params={"command": "arm_targets"})
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel)
  joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel)
  actions: ObsTermCfg = term(ObsTermCfg, func=mdp.last_action)


@dataclass
class G1VelocityObservations:
  actor: G1VelocityActorObs = field(default_factory=G1VelocityActorObs)
  critic: G1VelocityCriticObs = field(default_factory=G1VelocityCriticObs)


@dataclass
class G1VelocityRewards:
  track_lin_vel_xy: RewardTermCfg = term(RewardTermCfg, func=mdp.track_lin_vel_xy_exp, weight=1.0, params={"std": 0.5})
  track_ang_vel_z: RewardTermCfg = term(RewardTermCfg, func=mdp.track_ang_vel_z_exp, weight=0.5, params={"std": 0.5})
  lin_vel_z: RewardTermCfg = term(RewardTermCfg, func=mdp.lin_vel_z_l2, weight=-0.2)
  ang_vel_xy: RewardTermCfg = term(RewardTermCfg, func=mdp.ang_vel_xy_l2, weight=-0.05)
  flat_orientation: RewardTermCfg = term(RewardTermCfg, func=mdp.flat_orientation_l2, weight=-1.0)
  action_rate: RewardTermCfg = term(RewardTermCfg, func=mdp.action_rate_l2, weight=-0.01)
  joint_pos_limits: RewardTermCfg = term(RewardTermCfg, func=mdp.joint_pos_limits, weight=-1.0)
  joint_torques: RewardTermCfg = term(RewardTermCfg, func=mdp.joint_torques_l2, weight=-1.0e-5)
  joint_acc: RewardTermCfg = term(RewardTermCfg, func=mdp.joint_acc_l2, weight=-1.25e-7)
  feet_air_time: RewardTermCfg = term(
    RewardTermCfg, func=mdp.FeetAirTime, weight=0.25, params={"sensors": FEET_SENSORS, "threshold": 0.4}
  )
  joint_deviation: RewardTermCfg = term(
    RewardTermCfg, func=mdp.joint_deviation_l1, weight=-0.1,
    params={"joint_names": (*G1_WAIST_JOINTS, ".*_hip_yaw_joint", ".*_hip_roll_joint")},
  )
  terminated: RewardTermCfg = term(RewardTermCfg, func=mdp.is_terminated, weight=-200.0)


@dataclass
class G1VelocityTerminations:
  time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)
  bad_orientation: TerminationTermCfg = term(TerminationTermCfg, func=mdp.bad_orientation, params={"limit_angle": 1.0})
  base_too_low: TerminationTermCfg = term(
    TerminationTermCfg, func=mdp.root_height_below, params={"minimum_height": 0.4}
  )
  torso_contact: TerminationTermCfg = term(
    TerminationTermCfg, func=mdp.illegal_contact, params={"sensors": ("torso_contact",)}
  )


@dataclass
class G1VelocityEvents:
  foot_friction: EventTermCfg = term(
    EventTermCfg, func=mdp.randomize_friction, mode="startup",
    params={"friction_range": (0.3, 1.2), "geom_names": _FOOT_GEOMS},
  )
  reset_base: EventTermCfg = term(
    EventTermCfg, func=mdp.reset_root_state_uniform, mode="reset",
    params={"pose_range": {"x": (-0.5, 0.5), "y": (-0.5, 0.5), "yaw": (-3.14, 3.14)}},
  )
  reset_joints: EventTermCfg = term(
    EventTermCfg, func=mdp.reset_joints_by_offset, mode="reset", params={"position_range": (-0.05, 0.05)}
  )
  push_robot: EventTermCfg = term(
    EventTermCfg, func=mdp.push_by_setting_velocity, mode="interval", interval_range_s=(5.0, 10.0),
    params={"velocity_range": {"x": (-0.5, 0.5), "y": (-0.5, 0.5)}},
  )


def _g1_velocity_sim() -> SimCfg:
  # Standing takes 28 contacts (7 foot capsules x 2 points x 2 feet); stumbling and falling peaked at
  # 32 contacts and 128 constraint rows per world (4 rows per pyramidal contact). The buffers leave
  # twice that, plus a limit row for each of the 29 joints.
  return SimCfg(
    timestep=1 / 240, iterations=10, ls_iterations=20, nconmax=64, njmax=4 * 64 + 29,
    per_world_fields=("geom_friction",),
    # Every observation term reads qpos/qvel, commands or actions only: no kinematics after a reset.
    reset_forward="none",
  )


def _g1_velocity_agent() -> PpoRunnerCfg:
  return PpoRunnerCfg(
    num_steps_per_env=24, max_iterations=3000, save_interval=100, experiment_name="g1_velocity",
    actor=MlpCfg(hidden_dims=(512, 256, 128)), critic=MlpCfg(hidden_dims=(512, 256, 128)),
    algorithm=PpoAlgorithmCfg(entropy_coef=0.008),
  )


@dataclass
class G1VelocityCfg(TaskCfg, task="G1Velocity"):
  scene: SceneCfg = field(default_factory=g1_velocity_scene)
  sim: SimCfg = field(default_factory=_g1_velocity_sim)
  decimation: int = 4
  episode_length_s: float = 20.0
  commands: G1VelocityCommands = field(default_factory=G1VelocityCommands)
  actions: G1VelocityActions = field(default_factory=G1VelocityActions)
  observations: G1VelocityObservations = field(default_factory=G1VelocityObservations)
  rewards: G1VelocityRewards = field(default_factory=G1VelocityRewards)
  terminations: G1VelocityTerminations = field(default_factory=G1VelocityTerminations)
  events: G1VelocityEvents = field(default_factory=G1VelocityEvents)
  agent: PpoRunnerCfg = field(default_factory=_g1_velocity_agent)
