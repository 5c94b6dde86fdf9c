"""The leg controller of the demonstrations: G1 + WUJI right hand walking on base-velocity commands.

AGILE-style like G1Velocity: the policy drives legs and waist (15 joints) while the 14 arm joints and
the 20 finger joints follow external targets: wandering ones in training, the scripted operator's IK
and grasp targets when demonstrations are recorded. The hand's mass sits on the right wrist.

What changes from G1Velocity, and why:
- the physics are the grasping settings (elliptic cones, impratio 10) of every hand task, so the
  gait learned here is the gait that later carries objects;
- fit for a real robot: link masses, the torso's centre of mass, PD gains and encoder offsets are
  drawn per world, and the targets reach the motors one or two control steps late;
- joint targets stay inside the joint ranges (a bounded action), and asking past a range is
  penalized, so the policy does not lean on the clip;
- yaw-rate tracking weighs twice as much as linear tracking and is sharper (std 0.35 rad/s), and hip yaw
  is no longer held at home by the deviation penalty (turning needs it).
The observation and action layout is G1Velocity's, so its walking policy can start this training
(`coordex-train task=G1WujiVelocity init=assets/policies/g1_velocity`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from coordex import mdp
from coordex.managers import EventTermCfg, MetricTermCfg, ObsTermCfg, RewardTermCfg, UniformNoiseCfg, term
from coordex.scene import SceneCfg
from coordex.sim import SimCfg
from coordex.train.agent_cfg import PpoRunnerCfg
from coordex_tasks.robots import (
  G1_JOINT_NAMES,
  G1_WAIST_JOINTS,
  WUJI_JOINT_NAMES,
  g1_action_scale,
  g1_wuji_entity,
  grasp_sim_cfg,
)
from coordex_tasks.velocity.velocity_env_cfg import (
  POLICY_JOINTS,
  G1VelocityActorObs,
  G1VelocityCfg,
  G1VelocityCommands,
  G1VelocityCriticObs,
  G1VelocityEvents,
  G1VelocityRewards,
  _FOOT_GEOMS,
  _g1_velocity_agent,
  _ground_contact,
)

DELAY_STEPS = (1, 2)
"""Control steps (60 Hz) between the policy's target and the motors, drawn per episode."""


def g1_wuji_velocity_scene() -> SceneCfg:
  return SceneCfg(
    num_envs=4096,
    entities={"robot": g1_wuji_entity()},
    contact_sensors=(
      _ground_contact("left_foot_contact", "left_ankle_roll_link"),
      _ground_contact("right_foot_contact", "right_ankle_roll_link"),
      _ground_contact("torso_contact", "torso_link"),
    ),
  )


@dataclass
class G1WujiVelocityCommands(G1VelocityCommands):
  base_velocity: mdp.UniformVelocityCommandCfg = term(
    mdp.UniformVelocityCommandCfg, resampling_time_range=(4.0, 8.0),
    lin_vel_x=(-0.5, 1.0), lin_vel_y=(-0.5, 0.5), ang_vel_z=(-1.0, 1.0),
  )
  finger_targets: mdp.JointTargetCommandCfg = term(
    mdp.JointTargetCommandCfg, resampling_time_range=(0.5, 2.0), joint_names=WUJI_JOINT_NAMES,
    range_fraction=2.0, max_speed=3.0,
  )
  """Goals anywhere in the finger ranges (home is the open end, so half the goals close the hand)."""


@dataclass
class G1WujiVelocityActions:
  joint_pos: mdp.JointPositionActionCfg = term(
    mdp.JointPositionActionCfg, joint_names=POLICY_JOINTS, scale=g1_action_scale(POLICY_JOINTS),
    clip_to_joint_range=True, delay_steps=DELAY_STEPS,
  )
  arms: mdp.CommandedJointPositionActionCfg = term(mdp.CommandedJointPositionActionCfg, command="arm_targets")
  fingers: mdp.CommandedJointPositionActionCfg = term(mdp.CommandedJointPositionActionCfg, command="finger_targets")


_BODY = {"joint_names": G1_JOINT_NAMES}  # the fingers stay out of the policy's inputs


@dataclass
class G1WujiVelocityActorObs(G1VelocityActorObs):
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, params=_BODY, noise=UniformNoiseCfg(-0.01, 0.01))
  joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, params=_BODY, noise=UniformNoiseCfg(-1.5, 1.5))


@dataclass
class G1WujiVelocityCriticObs(G1VelocityCriticObs):
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, params=_BODY)
  joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, params=_BODY)


@dataclass
class G1WujiVelocityObservations:
  actor: G1WujiVelocityActorObs = field(default_factory=G1WujiVelocityActorObs)
  critic: G1WujiVelocityCriticObs = field(default_factory=G1WujiVelocityCriticObs)


@dataclass
class G1WujiVelocityRewards(G1VelocityRewards):
  track_ang_vel_z: RewardTermCfg = term(RewardTermCfg, func=mdp.track_ang_vel_z_exp, weight=2.0, params={"std": 0.35})
  joint_acc: RewardTermCfg = term(RewardTermCfg, func=mdp.joint_acc_l2, weight=-1.25e-7, params=_BODY)
  joint_deviation: RewardTermCfg = term(
    RewardTermCfg, func=mdp.joint_deviation_l1, weight=-0.1,
    params={"joint_names": (*G1_WAIST_JOINTS, ".*_hip_roll_joint")},
  )
  target_out_of_range: RewardTermCfg = term(RewardTermCfg, func=mdp.action_target_out_of_range, weight=-2.0)


@dataclass
class G1WujiVelocityEvents(G1VelocityEvents):
  link_mass: EventTermCfg = term(
    EventTermCfg, func=mdp.randomize_body_mass, mode="startup", params={"scale_range": (0.9, 1.1)},
  )
  torso_com: EventTermCfg = term(
    EventTermCfg, func=mdp.randomize_com_offset, mode="startup",
    params={"offset_range": {"x": (-0.025, 0.025), "y": (-0.05, 0.05), "z": (-0.05, 0.05)}},
  )
  pd_gains: EventTermCfg = term(
    EventTermCfg, func=mdp.randomize_actuator_gains, mode="startup",
    params={"stiffness_scale": (0.9, 1.1), "damping_scale": (0.9, 1.1)},
  )
  encoder_offset: EventTermCfg = term(
    EventTermCfg, func=mdp.randomize_joint_default_offset, mode="startup",
    params={"offset_range": (-0.01, 0.01), "joint_names": G1_JOINT_NAMES},
  )
  foot_friction: EventTermCfg = term(
    EventTermCfg, func=mdp.randomize_friction, mode="startup",
    params={"friction_range": (0.3, 1.2), "geom_names": _FOOT_GEOMS},
  )


@dataclass
class G1WujiVelocityMetrics:
  target_out_of_range: MetricTermCfg = term(MetricTermCfg, func=mdp.action_target_out_of_range_fraction)
  """Share of policy joints whose requested target lies past the joint range (the clip acted)."""


def _g1_wuji_velocity_sim() -> SimCfg:
  return grasp_sim_cfg(
    per_world_fields=("geom_friction", "body_mass", "body_ipos", "actuator_gainprm", "actuator_biasprm"),
    reset_forward="none",  # observations read qpos/qvel, commands and actions only
  )


def _g1_wuji_velocity_agent() -> PpoRunnerCfg:
  agent = _g1_velocity_agent()
  agent.experiment_name = "g1_wuji_velocity"
  return agent


@dataclass
class G1WujiVelocityCfg(G1VelocityCfg, task="G1WujiVelocity"):
  scene: SceneCfg = field(default_factory=g1_wuji_velocity_scene)
  sim: SimCfg = field(default_factory=_g1_wuji_velocity_sim)
  commands: G1WujiVelocityCommands = field(default_factory=G1WujiVelocityCommands)
  actions: G1WujiVelocityActions = field(default_factory=G1WujiVelocityActions)
  observations: G1WujiVelocityObservations = field(default_factory=G1WujiVelocityObservations)
  rewards: G1WujiVelocityRewards = field(default_factory=G1WujiVelocityRewards)
  events: G1WujiVelocityEvents = field(default_factory=G1WujiVelocityEvents)
  metrics: G1WujiVelocityMetrics = field(default_factory=G1WujiVelocityMetrics)

  agent: PpoRunnerCfg = field(default_factory=_g1_wuji_velocity_agent)
