"""HandTracking: the privileged hand-tracking teacher (floating WUJI hand, kinematic wrist; paper App. A.2).

The wrist (the hand's free root) is written from the reference every control step, so the policy
drives only the 20 fingers (target = default + 0.5 rad x action, kept inside the joint ranges). The
references are the hand motion library (`coordex-demos hand_library=demos/hand` makes it from the
demonstrations; `commands.motion.motions=` points at it). Rewards and terminations follow ManipTrans
(PIPELINE-FACTS 3) without its wrist and object terms: the wrist is kinematic and the paper's hand
teacher has no object.

Keypoints: the palm and links 2-4 of each finger (bodies) and the five fingertip sites. Groups:
tips (one each), level 1 = the proximal links (link2), level 2 = links 3 and 4.

Actor layout (186): keypoint targets in the wrist frame (21 x 3), reference body velocities in the
wrist frame (16 x 3), the reference wrist pose relative to the simulated wrist (3 + 6), then the
hand prior's 66: wrist linear and angular velocity in the wrist frame (6), finger positions relative
to default (20), finger velocities (20), last action (20).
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
from coordex.mdp import hand_tracking as hand
from coordex.scene import SceneCfg
from coordex.sim import SimCfg
from coordex.train.agent_cfg import PpoRunnerCfg
from coordex_tasks.robots import WUJI_FINGERTIP_SITES, WUJI_JOINT_NAMES, WUJI_PALM_BODY, floating_wuji_hand_entity
from coordex_tasks.robots import grasp_sim_cfg
from coordex_tasks.tracking_body.body_tracking_env_cfg import body_tracking_agent

LEVEL1 = tuple(f"right_finger{f}_link2" for f in range(1, 6))
LEVEL2 = tuple(f"right_finger{f}_link{k}" for f in range(1, 6) for k in (3, 4))
KEYPOINT_BODIES = (WUJI_PALM_BODY, *LEVEL1, *LEVEL2)
KEYPOINTS = (*KEYPOINT_BODIES, *WUJI_FINGERTIP_SITES)
THUMB, INDEX, MIDDLE, RING, LITTLE = WUJI_FINGERTIP_SITES

GROUP_THRESHOLDS = {
  "thumb": (0.04, (THUMB,)), "index": (0.045, (INDEX,)), "middle": (0.05, (MIDDLE,)), "ring": (0.06, (RING,)),
  "little": (0.06, (LITTLE,)), "level1": (0.07, LEVEL1), "level2": (0.08, LEVEL2),
}
"""ManipTrans' failure thresholds [m] of each keypoint group's mean error (before the tightening)."""


def hand_tracking_scene() -> SceneCfg:
  return SceneCfg(num_envs=8192, entities={"robot": floating_wuji_hand_entity()}, ground=False)


@dataclass
class HandTrackingCommands:
  motion: mdp.MotionCommandCfg = term(
    mdp.MotionCommandCfg, motions="demos/hand", body_names=KEYPOINT_BODIES, site_names=WUJI_FINGERTIP_SITES,
    anchor_body=WUJI_PALM_BODY, command_joints=WUJI_JOINT_NAMES,
  )


@dataclass
class HandTrackingActions:
  fingers: mdp.JointPositionActionCfg = term(
    mdp.JointPositionActionCfg, joint_names=WUJI_JOINT_NAMES, scale=0.5, clip_to_joint_range=True,
  )
  wrist: hand.KinematicRootActionCfg = term(hand.KinematicRootActionCfg, command="motion")


_MOTION = {"command": "motion"}


@dataclass
class HandGoalObs(ObsGroupCfg):
  """The actor's goal part (120): keypoint and keypoint-velocity targets, the reference wrist."""

  enable_corruption: bool = True
  keypoint_targets: ObsTermCfg = term(ObsTermCfg, func=hand.keypoint_targets_w, params={"names": KEYPOINTS})
  keypoint_velocity_targets: ObsTermCfg = term(ObsTermCfg, func=hand.keypoint_velocity_targets, params=_MOTION)
  reference_wrist: ObsTermCfg = term(ObsTermCfg, func=hand.reference_wrist_in_wrist, params=_MOTION)


@dataclass
class HandProprioObs(ObsGroupCfg):
  """The actor's proprioceptive part (66): the hand prior's input."""

  enable_corruption: bool = True
  wrist_velocity: ObsTermCfg = term(ObsTermCfg, func=hand.wrist_velocity_b, noise=UniformNoiseCfg(-0.05, 0.05))
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, noise=UniformNoiseCfg(-0.01, 0.01))
  joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, noise=UniformNoiseCfg(-0.5, 0.5))
  actions: ObsTermCfg = term(ObsTermCfg, func=mdp.last_action)


@dataclass
class HandTrackingActorObs(HandProprioObs, HandGoalObs):
  """Goal then proprioception (186); dataclass fields follow the bases from the last one."""


@dataclass
class HandTrackingCriticObs(HandTrackingActorObs):
  enable_corruption: bool = False
  keypoint_errors: ObsTermCfg = term(ObsTermCfg, func=hand.keypoint_errors, params={"names": KEYPOINTS})


@dataclass
class HandTrackingObservations:
  actor: HandTrackingActorObs = field(default_factory=HandTrackingActorObs)
  critic: HandTrackingCriticObs = field(default_factory=HandTrackingCriticObs)


def _group(names: tuple[str, ...], k: float, weight: float) -> RewardTermCfg:
  return RewardTermCfg(func=hand.keypoint_distance_exp, weight=weight, params={"names": names, "k": k})


@dataclass
class HandTrackingRewards:
  thumb_tip: RewardTermCfg = field(default_factory=lambda: _group((THUMB,), 100.0, 0.9))
  index_tip: RewardTermCfg = field(default_factory=lambda: _group((INDEX,), 90.0, 0.8))
  middle_tip: RewardTermCfg = field(default_factory=lambda: _group((MIDDLE,), 80.0, 0.75))
  ring_tip: RewardTermCfg = field(default_factory=lambda: _group((RING,), 60.0, 0.6))
  little_tip: RewardTermCfg = field(default_factory=lambda: _group((LITTLE,), 60.0, 0.6))
  level1: RewardTermCfg = field(default_factory=lambda: _group(LEVEL1, 50.0, 0.5))
  level2: RewardTermCfg = field(default_factory=lambda: _group(LEVEL2, 40.0, 0.3))
  keypoint_velocity: RewardTermCfg = term(RewardTermCfg, func=hand.keypoint_velocity_exp, weight=0.1, params=_MOTION)
  power: RewardTermCfg = term(RewardTermCfg, func=hand.power_exp, weight=0.5, params={"k": 10.0})
  action_rate: RewardTermCfg = term(RewardTermCfg, func=mdp.action_rate_l2, weight=-0.01)
  """The paper names an action-rate penalty without a weight: chosen."""


@dataclass
class HandTrackingTerminations:
  time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)
  motion_end: TerminationTermCfg = term(TerminationTermCfg, func=mdp.motion_ended, time_out=True)
  keypoint_error: TerminationTermCfg = term(
    TerminationTermCfg, func=hand.KeypointGroupError,
    params={"groups": GROUP_THRESHOLDS, "warmup": 20, "tighten_steps": 128000.0},
  )
  unstable: TerminationTermCfg = term(TerminationTermCfg, func=hand.unstable_hand)


@dataclass
class HandTrackingEvents:
  reference_state: EventTermCfg = term(
    EventTermCfg, func=mdp.reset_to_motion, mode="reset", params={"command": "motion", "joint_position_range": (-0.05, 0.05)},
  )


def _error(names: tuple[str, ...]) -> MetricTermCfg:
  return MetricTermCfg(func=hand.keypoint_error_mm, params={"names": names})


@dataclass
class HandTrackingMetrics:
  """Per-episode mean keypoint errors [mm], as coordex-eval prints them; the completion rate (episodes
  that reach the clip end or the time limit) is 1 - the failure rate it prints."""

  fingertips_mm: MetricTermCfg = field(default_factory=lambda: _error(WUJI_FINGERTIP_SITES))
  thumb_tip_mm: MetricTermCfg = field(default_factory=lambda: _error((THUMB,)))
  index_tip_mm: MetricTermCfg = field(default_factory=lambda: _error((INDEX,)))
  middle_tip_mm: MetricTermCfg = field(default_factory=lambda: _error((MIDDLE,)))
  ring_tip_mm: MetricTermCfg = field(default_factory=lambda: _error((RING,)))
  little_tip_mm: MetricTermCfg = field(default_factory=lambda: _error((LITTLE,)))
  level1_mm: MetricTermCfg = field(default_factory=lambda: _error(LEVEL1))
  level2_mm: MetricTermCfg = field(default_factory=lambda: _error(LEVEL2))
  palm_mm: MetricTermCfg = field(default_factory=lambda: _error((WUJI_PALM_BODY,)))


def _hand_tracking_sim() -> SimCfg:
  # Finger-on-finger contacts only; keypoint terms read poses right after a reset.
  return grasp_sim_cfg(nconmax=32, njmax=128, forward_on_reset=True)


def _hand_tracking_agent() -> PpoRunnerCfg:
  agent = body_tracking_agent()  # the paper: PPO as for the body teacher
  agent.experiment_name = "hand_tracking"
  return agent


@dataclass
class HandTrackingCfg(TaskCfg, task="HandTracking"):
  scene: SceneCfg = field(default_factory=hand_tracking_scene)
  sim: SimCfg = field(default_factory=_hand_tracking_sim)
  decimation: int = 4
  episode_length_s: float = 10.0
  commands: HandTrackingCommands = field(default_factory=HandTrackingCommands)
  actions: HandTrackingActions = field(default_factory=HandTrackingActions)
  observations: HandTrackingObservations = field(default_factory=HandTrackingObservations)
  rewards: HandTrackingRewards = field(default_factory=HandTrackingRewards)
  terminations: HandTrackingTerminations = field(default_factory=HandTrackingTerminations)
  events: HandTrackingEvents = field(default_factory=HandTrackingEvents)
  metrics: HandTrackingMetrics = field(default_factory=HandTrackingMetrics)
  agent: PpoRunnerCfg = field(default_factory=_hand_tracking_agent)
  cpu_num_envs: int = 16
