"""What the loco-manipulation tasks on the frozen priors share (WalkGrab, WalkPickTurn): the latent
actions on the two priors, the last-action group, the robot-table contact sensors, the grasp physics
settings and the residual PPO runner (tab:hp-shared)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from coordex import mdp
from coordex.managers import ObsGroupCfg, ObsTermCfg, term
from coordex.mdp import hand_tracking
from coordex.mdp.latent_action import LatentPriorActionCfg, decoded_action
from coordex.scene import ContactSensorCfg
from coordex.sim import SimCfg
from coordex.train.agent_cfg import CoordinatedActorCfg, MlpCfg, PpoRunnerCfg
from coordex.mdp.hand_object import HandObjectCfg
from coordex_tasks.robots import G1_JOINT_NAMES, WUJI_JOINT_NAMES, WUJI_PALM_BODY, HandSpec, grasp_sim_cfg

ACTOR_GROUPS = ("task", "body_prior", "hand_prior", "last_action", "hand_object", "objects", "body_prior_mean",
                "hand_prior_mean")
"""The actor's observation groups, in tab:obs-all's order but for one term: the object's pose in the palm
frame sits in `hand_object` with the fingertip forces (the hand head reads that group whole), not after
the base-frame poses in `objects`."""

TABLE_PARTS = {"pelvis": False, "torso_link": False, "left_hip_pitch_link": True, "right_hip_pitch_link": True,
               "left_shoulder_pitch_link": True, "right_shoulder_pitch_link": True}
"""Robot parts whose table contact is penalized (True: with their subtree, e.g. the arm with its hand)."""
TABLE_CONTACT_SENSORS = tuple(f"{body}_table" for body in TABLE_PARTS)

TABLE_PARTS_BUT_RIGHT_HAND = {
  **{k: v for k, v in TABLE_PARTS.items() if k != "right_shoulder_pitch_link"},
  **{f"right_{link}_link": False for link in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll",
                                              "wrist_pitch", "wrist_yaw")},
}
"""As TABLE_PARTS, with the right arm's links one by one and without the hand: for a task whose hand
works on the table top (WalkPickTurn's pick)."""


def table_contact_sensors(table_body: str, parts: dict[str, bool] | None = None) -> tuple[ContactSensorCfg, ...]:
  """One sensor per part (default TABLE_PARTS) against `table_body` ('<entity>/<body>'), named '<part>_table'."""
  parts = TABLE_PARTS if parts is None else parts
  return tuple(ContactSensorCfg(name=f"{body}_table", body=f"robot/{body}", subtree=subtree, other_body=table_body)
               for body, subtree in parts.items())


FEET = ("left_ankle_roll_link", "right_ankle_roll_link")
FOOT_SENSORS = ("left_foot_contact", "right_foot_contact")


def foot_contact_sensors() -> tuple[ContactSensorCfg, ...]:
  """Each foot against the floor (FOOT_SENSORS, in the order of FEET)."""
  return tuple(ContactSensorCfg(name=name, body=f"robot/{body}", other_body="world", other_subtree=False)
               for name, body in zip(FOOT_SENSORS, FEET))


@dataclass
class PriorLatentActions:
  """28 actions: the body prior's 16-d residual, then the hand prior's 12-d one (EMA 0.4). The priors
  default to the shipped ones under assets/priors; the hand's is the one distilled from the teacher that
  closes on the bottle (priors/hand_wuji_grasp), since within the residual's bound only it grips
  (docs/walkgrab.md). The one before it, from the free-space teacher, is in the history (docs/results.md,
  "Retired artifacts")."""

  body: LatentPriorActionCfg = term(LatentPriorActionCfg, prior="priors/body_walkgrab/prior", obs_group="body_prior")
  hand: LatentPriorActionCfg = term(LatentPriorActionCfg, prior="priors/hand_wuji_grasp/prior", obs_group="hand_prior",
                                    ema=0.4)


@dataclass
class LastActionObs(ObsGroupCfg):
  actions: ObsTermCfg = term(ObsTermCfg, func=mdp.last_action)


_BODY_JOINTS = {"joint_names": G1_JOINT_NAMES}
_FINGERS = {"entity": "robot", "joint_names": WUJI_JOINT_NAMES}


@dataclass
class PriorCriticObs(ObsGroupCfg):
  """The first terms of the actor's vector, in its order and without noise: the task group's stage and
  gravity, both priors' inputs and the last action. A task's critic extends it with its hand-object and
  object terms, then `body_prior_mean` and `hand_prior_mean`, so that it reads the actor's terms in the
  actor's order (a staged task redeclares `stage`)."""

  stage: ObsTermCfg = term(ObsTermCfg, func=mdp.single_stage_one_hot)
  projected_gravity: ObsTermCfg = term(ObsTermCfg, func=mdp.projected_gravity)
  base_ang_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.base_ang_vel, history_length=5)
  body_joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, params=_BODY_JOINTS, history_length=5)
  body_joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, params=_BODY_JOINTS, history_length=5)
  body_actions: ObsTermCfg = term(ObsTermCfg, func=decoded_action, params={"term": "body"}, history_length=5)
  wrist_velocity: ObsTermCfg = term(ObsTermCfg, func=hand_tracking.wrist_velocity_b, params={"body": WUJI_PALM_BODY})
  finger_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, params=_FINGERS)
  finger_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, params=_FINGERS)
  hand_actions: ObsTermCfg = term(ObsTermCfg, func=decoded_action, params={"term": "hand"})
  last_action: ObsTermCfg = term(ObsTermCfg, func=mdp.last_action)


def on_hand(critic: PriorCriticObs, hand: HandSpec) -> PriorCriticObs:
  """`critic` with its hand-prior terms reading `hand`'s palm and joints (in place; returned)."""
  critic.wrist_velocity.params["body"] = hand.palm_body
  critic.finger_pos.params["joint_names"] = critic.finger_vel.params["joint_names"] = hand.joint_names
  return critic


def with_hand_object(terms, hand_object: HandObjectCfg):
  """`terms` (a rewards, terminations, metrics or profiles collection) with every term that takes a `hand`
  parameter given `hand_object` instead (in place; returned): how a task's variant swaps the hand."""
  for f in fields(terms):
    cfg = getattr(terms, f.name)
    if cfg is not None and "hand" in getattr(cfg, "params", {}):
      cfg.params["hand"] = hand_object
  return terms


def grasp_task_sim() -> SimCfg:
  # Observations read site and body poses right after a reset: the forward stays on. A grasp on the
  # walking robot needs more constraint rows than the standing robot's estimate.
  return grasp_sim_cfg(reset_forward="full", nconmax=96, njmax=384)


def residual_agent(experiment_name: str) -> PpoRunnerCfg:
  """PPO over the priors (tab:hp-shared): the coordinated actor, critic [1024, 512, 256], 24 steps, std 0.22.

  The std is bounded below e^-1 = 0.37, the fixed std of PULSE's downstream policies in their latent space
  (the paper gives only the initial 0.22). Unbounded, WalkGrab's std grew in every one of the 28 dimensions
  from 0.22 to 0.83-1.19 over its first 685 iterations (H200), while reach stayed near 0: residual noise of
  a whole prior std drowns the precision a grasp needs (docs/walkgrab.md)."""
  return PpoRunnerCfg(
    num_steps_per_env=24, max_iterations=20000, save_interval=100, experiment_name=experiment_name,
    init_noise_std=0.22, max_noise_std=math.exp(-1.0), actor=CoordinatedActorCfg(),
    critic=MlpCfg(hidden_dims=(1024, 512, 256)),
    actor_obs_groups=ACTOR_GROUPS, critic_obs_groups=("critic",),
  )
