"""HandTracking: the privileged hand-tracking teacher (floating WUJI hand, kinematic wrist; paper App. A.2).
HandTrackingDex3 is the same task on the Dex3-1 hand (`hand_tracking_parts(DEX3)`).

The wrist (the hand's free root) is written from the reference every control step, so the policy
drives only the fingers (20 on the WUJI; target = default + 0.5 rad x action, kept inside the joint
ranges). The
references are the hand motion library (`coordex-demos hand_library=demos/hand` makes it from the
demonstrations; `commands.motion.motions=` points at it). Rewards and terminations follow ManipTrans
(PIPELINE-FACTS 3) without its wrist and object terms: the wrist is kinematic and the paper's hand
teacher has no object.

Keypoints (`HandSpec.keypoints`): the palm and links 2-4 of each finger (bodies) and the five fingertip
sites. Groups: tips (one each), level 1 = the proximal links (link2), level 2 = links 3 and 4. The
Dex3-1 has 3 fingers: palm, 3 proximal and 3 distal links, 3 tips, and its tips keep ManipTrans'
thumb, index and middle weights and thresholds.

Actor layout (186 on the WUJI, 87 on the Dex3-1): keypoint targets in the wrist frame (21 x 3),
reference body velocities in the wrist frame (16 x 3), the reference wrist pose relative to the
simulated wrist (3 + 6), then the hand prior's 66: wrist linear and angular velocity in the wrist frame
(6), finger positions relative to default (20), finger velocities (20), last action (20).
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
from coordex_tasks.robots import DEX3, WUJI, HandSpec, grasp_sim_cfg
from coordex_tasks.tracking_body.body_tracking_env_cfg import body_tracking_agent

KEYPOINTS = WUJI.keypoints
"""The WUJI hand's keypoints: bodies then fingertip sites."""

TIP_TERMS = {"thumb": (100.0, 0.9, 0.04), "index": (90.0, 0.8, 0.045), "middle": (80.0, 0.75, 0.05),
             "ring": (60.0, 0.6, 0.06), "little": (60.0, 0.6, 0.06)}
"""ManipTrans' fingertip terms by finger: (k, reward weight, failure threshold [m] before the tightening)."""
LEVEL_TERMS = {"level1": (50.0, 0.5, 0.07), "level2": (40.0, 0.3, 0.08)}
"""The same for the proximal (level1) and distal (level2) link groups."""


def group_thresholds(hand: HandSpec) -> dict[str, tuple[float, tuple[str, ...]]]:
  """ManipTrans' failure thresholds [m] of each keypoint group's mean error (before the tightening)."""
  tips = {f: (TIP_TERMS[f][2], (site,)) for f, site in zip(hand.finger_names, hand.fingertip_sites)}
  return {**tips, "level1": (LEVEL_TERMS["level1"][2], hand.proximal_bodies),
          "level2": (LEVEL_TERMS["level2"][2], hand.distal_bodies)}


GROUP_THRESHOLDS = group_thresholds(WUJI)


def hand_tracking_scene(hand_spec: HandSpec = WUJI) -> SceneCfg:
  return SceneCfg(num_envs=8192, entities={"robot": hand_spec.floating()}, ground=False)


def hand_motion_command(hand_spec: HandSpec, motions: str = "demos/hand") -> mdp.MotionCommandCfg:
  return mdp.MotionCommandCfg(
    motions=motions, body_names=hand_spec.keypoint_bodies, site_names=hand_spec.fingertip_sites,
    anchor_body=hand_spec.palm_body, command_joints=hand_spec.joint_names,
  )


@dataclass
class HandTrackingCommands:
  motion: mdp.MotionCommandCfg = field(default_factory=lambda: hand_motion_command(WUJI))


def finger_action(hand_spec: HandSpec) -> mdp.JointPositionActionCfg:
  return mdp.JointPositionActionCfg(joint_names=hand_spec.joint_names, scale=0.5, clip_to_joint_range=True)


@dataclass
class HandTrackingActions:
  fingers: mdp.JointPositionActionCfg = field(default_factory=lambda: finger_action(WUJI))
  wrist: hand.KinematicRootActionCfg = term(hand.KinematicRootActionCfg, command="motion")


_MOTION = {"command": "motion"}


@dataclass
class HandGoalObs(ObsGroupCfg):
  """The actor's goal part (120 on the WUJI): keypoint and keypoint-velocity targets, the reference wrist."""

  enable_corruption: bool = True
  keypoint_targets: ObsTermCfg = term(ObsTermCfg, func=hand.keypoint_targets_w, params=_MOTION)
  keypoint_velocity_targets: ObsTermCfg = term(ObsTermCfg, func=hand.keypoint_velocity_targets, params=_MOTION)
  reference_wrist: ObsTermCfg = term(ObsTermCfg, func=hand.reference_wrist_in_wrist, params=_MOTION)


@dataclass
class HandProprioObs(ObsGroupCfg):
  """The actor's proprioceptive part (66 on the WUJI): the hand prior's input."""

  enable_corruption: bool = True
  wrist_velocity: ObsTermCfg = term(ObsTermCfg, func=hand.wrist_velocity_b, noise=UniformNoiseCfg(-0.05, 0.05))
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, noise=UniformNoiseCfg(-0.01, 0.01))
  joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, noise=UniformNoiseCfg(-0.5, 0.5))
  actions: ObsTermCfg = term(ObsTermCfg, func=mdp.last_action)


@dataclass
class HandTrackingActorObs(HandProprioObs, HandGoalObs):
  """Goal then proprioception (186 on the WUJI); dataclass fields follow the bases from the last one."""


@dataclass
class HandTrackingCriticObs(HandTrackingActorObs):
  enable_corruption: bool = False
  keypoint_errors: ObsTermCfg = term(ObsTermCfg, func=hand.keypoint_errors, params=_MOTION)


@dataclass
class HandTrackingObservations:
  actor: HandTrackingActorObs = field(default_factory=HandTrackingActorObs)
  critic: HandTrackingCriticObs = field(default_factory=HandTrackingCriticObs)


def _group(names: tuple[str, ...], k: float, weight: float) -> RewardTermCfg:
  return RewardTermCfg(func=hand.keypoint_distance_exp, weight=weight, params={"names": names, "k": k})


def _tip(hand_spec: HandSpec, finger: str) -> RewardTermCfg | None:
  """The fingertip term of `finger`; None for a finger the hand lacks (the Dex3-1's ring and little)."""
  if finger not in hand_spec.finger_names:
    return None
  k, weight, _ = TIP_TERMS[finger]
  return _group((hand_spec.fingertip_sites[hand_spec.finger_names.index(finger)],), k, weight)


@dataclass
class HandTrackingRewards:
  """The hand's keypoint terms come from `hand_tracking_rewards(hand)` (a finger the hand lacks: None)."""

  thumb_tip: RewardTermCfg | None = None
  index_tip: RewardTermCfg | None = None
  middle_tip: RewardTermCfg | None = None
  ring_tip: RewardTermCfg | None = None
  little_tip: RewardTermCfg | None = None
  level1: RewardTermCfg | None = None
  """The proximal links (LEVEL_TERMS)."""
  level2: RewardTermCfg | None = None
  """The distal links (LEVEL_TERMS)."""
  keypoint_velocity: RewardTermCfg = term(RewardTermCfg, func=hand.keypoint_velocity_exp, weight=0.1, params=_MOTION)
  power: RewardTermCfg = term(RewardTermCfg, func=hand.power_exp, weight=0.5, params={"k": 10.0})
  action_rate: RewardTermCfg = term(RewardTermCfg, func=mdp.action_rate_l2, weight=-0.01)
  """The paper names an action-rate penalty without a weight: chosen."""


def hand_tracking_rewards(hand_spec: HandSpec) -> HandTrackingRewards:
  """The reward table on `hand_spec`'s fingertips and link levels."""
  return HandTrackingRewards(
    **{f"{f}_tip": _tip(hand_spec, f) for f in TIP_TERMS},
    level1=_group(hand_spec.proximal_bodies, *LEVEL_TERMS["level1"][:2]),
    level2=_group(hand_spec.distal_bodies, *LEVEL_TERMS["level2"][:2]),
  )


def _keypoint_error(hand_spec: HandSpec) -> TerminationTermCfg:
  return TerminationTermCfg(func=hand.KeypointGroupError, params={
    "groups": group_thresholds(hand_spec), "warmup": 20, "tighten_steps": 128000.0})


@dataclass
class HandTrackingTerminations:
  time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)
  motion_end: TerminationTermCfg = term(TerminationTermCfg, func=mdp.motion_ended, time_out=True)
  keypoint_error: TerminationTermCfg = field(default_factory=lambda: _keypoint_error(WUJI))
  unstable: TerminationTermCfg = term(TerminationTermCfg, func=hand.unstable_hand)


def hand_tracking_terminations(hand_spec: HandSpec) -> HandTrackingTerminations:
  """The terminations with `hand_spec`'s keypoint-error thresholds."""
  return HandTrackingTerminations(keypoint_error=_keypoint_error(hand_spec))


@dataclass
class HandTrackingEvents:
  reference_state: EventTermCfg = term(
    EventTermCfg, func=mdp.reset_to_motion, mode="reset", params={"command": "motion", "joint_position_range": (-0.05, 0.05)},
  )


def _error(names: tuple[str, ...]) -> MetricTermCfg:
  return MetricTermCfg(func=hand.keypoint_error_mm, params={"names": names})


def _tip_error(hand_spec: HandSpec, finger: str) -> MetricTermCfg | None:
  if finger not in hand_spec.finger_names:
    return None
  return _error((hand_spec.fingertip_sites[hand_spec.finger_names.index(finger)],))


@dataclass
class HandTrackingMetrics:
  """Per-episode mean keypoint errors [mm], as coordex-eval prints them; the completion rate (episodes
  that reach the clip end or the time limit) is 1 - the failure rate it prints. Built on a hand by
  `hand_tracking_metrics(hand)` (a finger the hand lacks: None)."""

  fingertips_mm: MetricTermCfg | None = None
  thumb_tip_mm: MetricTermCfg | None = None
  index_tip_mm: MetricTermCfg | None = None
  middle_tip_mm: MetricTermCfg | None = None
  ring_tip_mm: MetricTermCfg | None = None
  little_tip_mm: MetricTermCfg | None = None
  level1_mm: MetricTermCfg | None = None
  level2_mm: MetricTermCfg | None = None
  palm_mm: MetricTermCfg | None = None


def hand_tracking_metrics(hand_spec: HandSpec) -> HandTrackingMetrics:
  return HandTrackingMetrics(
    fingertips_mm=_error(hand_spec.fingertip_sites), **{f"{f}_tip_mm": _tip_error(hand_spec, f) for f in TIP_TERMS},
    level1_mm=_error(hand_spec.proximal_bodies), level2_mm=_error(hand_spec.distal_bodies),
    palm_mm=_error((hand_spec.palm_body,)),
  )


def _hand_tracking_sim() -> SimCfg:
  # Finger-on-finger contacts only; keypoint terms read poses and velocities right after a reset, and
  # nothing else the forward computes: kinematics suffice (tests/test_hand_tracking.py).
  return grasp_sim_cfg(nconmax=32, njmax=128, reset_forward="kinematics")


def hand_tracking_agent(experiment_name: str = "hand_tracking") -> PpoRunnerCfg:
  agent = body_tracking_agent()  # the paper: PPO as for the body teacher
  agent.experiment_name = experiment_name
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
  rewards: HandTrackingRewards = field(default_factory=lambda: hand_tracking_rewards(WUJI))
  terminations: HandTrackingTerminations = field(default_factory=HandTrackingTerminations)
  events: HandTrackingEvents = field(default_factory=HandTrackingEvents)
  metrics: HandTrackingMetrics = field(default_factory=lambda: hand_tracking_metrics(WUJI))
  agent: PpoRunnerCfg = field(default_factory=hand_tracking_agent)
  cpu_num_envs: int = 16


@dataclass
class HandTrackingDex3Cfg(HandTrackingCfg, task="HandTrackingDex3"):
  """HandTracking on the floating Dex3-1 hand (7 joints, 3 fingers), from a Dex3-1 hand library
  (`coordex-demos hand_library=demos/hand_dex3 hand=dex3`)."""

  scene: SceneCfg = field(default_factory=lambda: hand_tracking_scene(DEX3))
  commands: HandTrackingCommands = field(
    default_factory=lambda: HandTrackingCommands(motion=hand_motion_command(DEX3, "demos/hand_dex3")))
  actions: HandTrackingActions = field(default_factory=lambda: HandTrackingActions(fingers=finger_action(DEX3)))
  rewards: HandTrackingRewards = field(default_factory=lambda: hand_tracking_rewards(DEX3))
  terminations: HandTrackingTerminations = field(default_factory=lambda: hand_tracking_terminations(DEX3))
  metrics: HandTrackingMetrics = field(default_factory=lambda: hand_tracking_metrics(DEX3))
  agent: PpoRunnerCfg = field(default_factory=lambda: hand_tracking_agent("hand_tracking_dex3"))
