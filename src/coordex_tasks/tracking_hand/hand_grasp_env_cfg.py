"""HandGraspTracking: the hand tracking teacher with the demonstrations' bottle in its hand.

HandTracking's floating hand never meets an object, so at rest its targets sit on its joints; a prior
distilled from it cannot put a finger's target past a joint stalled on an object, and that gap is
the grip (docs/walkgrab.md, "The hand prior does not squeeze"). The paper's hand teacher learns from
hand-object motions; here the object comes along: the library keeps each demonstration's bottle
(`coordex-demos hand_library=demos/hand_grasp objects=true`), and the bottle is written from the
clip every control step, as the wrist is (`KinematicRootAction` with `object`). It does not fall,
and within a step the fingers move it by a millimetre or two at most: the hand closes on it where
the demonstration's did.

The reference stays the recorded fingers, which lie on (and a little inside) the bottle where the
demonstration pressed it: reaching them needs targets past the contact. One reward term is added,
the fingertips' mean force on the bottle, each fingertip's clipped at 2 N (`tip_force`, weight 0.5;
chosen: at most 1 per step, a fifth of the positive tracking weights' sum of 5.05), which pays every
fingertip pressing rather than one pressing hard. Synthetic clips park the bottle 1 m below the
palm. Observations are HandTracking's, so the teacher's and the prior's inputs do not see the bottle.

HandGraspTrackingDex3 is the same task on the Dex3-1 hand, from a Dex3-1 library with the bottle made
from the demonstrations recorded with the G1 + Dex3-1 (`coordex-demos hand_library=demos/hand_grasp_dex3
hand=dex3 objects=true source=demos/walkgrab_dex3`): their palm holds the bottle where the Dex3-1 grips
it. (A library retargeted from the WUJI demonstrations puts the bottle where the WUJI palm held it, out
of the Dex3-1 fingers' reach: docs/hands.md.)
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import TypeVar

from coordex import mdp
from coordex.managers import MetricTermCfg, RewardTermCfg, term
from coordex.mdp import hand_object as ho
from coordex.mdp import hand_tracking as hand
from coordex.mdp.hand_object import HandObjectCfg
from coordex.scene import SceneCfg
from coordex.sim import SimCfg
from coordex.train.agent_cfg import PpoRunnerCfg
from coordex_tasks.objects import BOTTLE_HEIGHT, SIDE_TABLE_HEIGHT, bottle
from coordex_tasks.robots import DEX3, WUJI, HandSpec, grasp_sim_cfg
from coordex_tasks.tracking_hand.hand_tracking_env_cfg import (
  HandTrackingActions,
  HandTrackingCfg,
  HandTrackingCommands,
  HandTrackingMetrics,
  HandTrackingRewards,
  HandTrackingTerminations,
  finger_action,
  hand_motion_command,
  hand_tracking_agent,
  hand_tracking_metrics,
  hand_tracking_rewards,
  hand_tracking_scene,
  hand_tracking_terminations,
)

T = TypeVar("T")

GRASP_OBJECT = "bottle"
GRASP_LIBRARY = "demos/hand_grasp"
"""Where `coordex-demos hand_library=demos/hand_grasp objects=true` writes the library."""
DEX3_GRASP_LIBRARY = "demos/hand_grasp_dex3"
"""Where `coordex-demos hand_library=demos/hand_grasp_dex3 hand=dex3 objects=true source=demos/walkgrab_dex3`
writes the Dex3-1's."""
GRASP_SOURCES = {"dex3": "demos/walkgrab_dex3"}
"""The demonstrations a hand's grasp library is made from, where they are not coordex-demos' default
source (demos/walkgrab, the WUJI robot's)."""


def hand_grasp_scene(hand_spec: HandSpec = WUJI) -> SceneCfg:
  """The floating hand, the bottle and one contact sensor per fingertip against it."""
  scene = hand_tracking_scene(hand_spec)
  scene.entities = {**scene.entities, GRASP_OBJECT: bottle()}
  scene.contact_sensors = (*scene.contact_sensors, *hand_spec.contact_sensors(f"{GRASP_OBJECT}/body"))
  return scene


def grasp_hand_object(hand_spec: HandSpec = WUJI) -> HandObjectCfg:
  """The hand and the bottle, for the force terms. (rest_height, which HandObjectCfg asks of a free
  object, is the demonstrations' table top; no term here measures lift.)"""
  return HandObjectCfg(
    object=GRASP_OBJECT, tip_sites=hand_spec.fingertip_sites, tip_sensors=hand_spec.tip_sensors,
    palm_site=hand_spec.palm_site, palm_body=hand_spec.palm_body, palm_normal=hand_spec.palm_normal,
    rest_height=SIDE_TABLE_HEIGHT + BOTTLE_HEIGHT / 2,
  )


def _grasp_command(hand_spec: HandSpec, library: str = GRASP_LIBRARY) -> mdp.MotionCommandCfg:
  command = hand_motion_command(hand_spec, library)
  command.objects = (GRASP_OBJECT,)
  which = "" if hand_spec is WUJI else f" hand={hand_spec.name}"
  source = f" source={GRASP_SOURCES[hand_spec.name]}" if hand_spec.name in GRASP_SOURCES else ""
  command.make_hint = f"coordex-demos hand_library={library}{which} objects=true{source} makes them, with the bottle"
  return command


@dataclass
class HandGraspCommands(HandTrackingCommands):
  motion: mdp.MotionCommandCfg = field(default_factory=lambda: _grasp_command(WUJI))


@dataclass
class HandGraspActions(HandTrackingActions):
  bottle: hand.KinematicRootActionCfg = term(hand.KinematicRootActionCfg, command="motion", object=GRASP_OBJECT)
  """Writes the bottle from the clip, like the wrist."""


def _extended(cls: type[T], base, **extra) -> T:
  """`cls` (a subclass of base's dataclass) holding base's fields and `extra`."""
  return cls(**{f.name: getattr(base, f.name) for f in fields(base)}, **extra)


@dataclass
class HandGraspRewards(HandTrackingRewards):
  grasp_force: RewardTermCfg | None = None
  """The fingertips' mean force on the bottle, each clipped at 2 N [N] (weight 0.5, chosen)."""


def hand_grasp_rewards(hand_spec: HandSpec) -> HandGraspRewards:
  return _extended(HandGraspRewards, hand_tracking_rewards(hand_spec), grasp_force=RewardTermCfg(
    func=ho.tip_force, weight=0.5, params={"hand": grasp_hand_object(hand_spec), "max_force": 2.0}))


@dataclass
class HandGraspMetrics(HandTrackingMetrics):
  tip_force_n: MetricTermCfg | None = None
  """The fingertips' mean force on the bottle [N] (each clipped at 10 N), per episode."""


def hand_grasp_metrics(hand_spec: HandSpec) -> HandGraspMetrics:
  return _extended(HandGraspMetrics, hand_tracking_metrics(hand_spec), tip_force_n=MetricTermCfg(
    func=ho.tip_force, params={"hand": grasp_hand_object(hand_spec), "max_force": 10.0}))


def _hand_grasp_sim() -> SimCfg:
  # The bottle adds up to five fingertip and a palm contact to HandTracking's finger-on-finger ones.
  return grasp_sim_cfg(nconmax=48, njmax=192, reset_forward="kinematics")


@dataclass
class HandGraspTrackingCfg(HandTrackingCfg, task="HandGraspTracking"):
  """HandTracking with the demonstrations' bottle in the hand (module docstring); start it from a hand
  teacher: a HandTracking run, as the shipped one started from the free-space teacher (docs/results.md,
  "Retired artifacts"), or the shipped grasp teacher, `init=policies/hand_grasp_tracking_wuji` (an init=
  run starts at agent.init_learning_rate)."""

  scene: SceneCfg = field(default_factory=hand_grasp_scene)
  sim: SimCfg = field(default_factory=_hand_grasp_sim)
  commands: HandGraspCommands = field(default_factory=HandGraspCommands)
  actions: HandGraspActions = field(default_factory=lambda: HandGraspActions(fingers=finger_action(WUJI)))
  rewards: HandGraspRewards = field(default_factory=lambda: hand_grasp_rewards(WUJI))
  metrics: HandGraspMetrics = field(default_factory=lambda: hand_grasp_metrics(WUJI))
  agent: PpoRunnerCfg = field(default_factory=lambda: hand_tracking_agent("hand_grasp_tracking"))


@dataclass
class HandGraspTrackingDex3Cfg(HandGraspTrackingCfg, task="HandGraspTrackingDex3"):
  """HandGraspTracking on the floating Dex3-1 hand (module docstring); start it from a Dex3-1 hand teacher
  (a HandTrackingDex3 run, or `init=policies/hand_grasp_tracking_dex3`)."""

  scene: SceneCfg = field(default_factory=lambda: hand_grasp_scene(DEX3))
  commands: HandGraspCommands = field(
    default_factory=lambda: HandGraspCommands(motion=_grasp_command(DEX3, DEX3_GRASP_LIBRARY)))
  actions: HandGraspActions = field(default_factory=lambda: HandGraspActions(fingers=finger_action(DEX3)))
  rewards: HandGraspRewards = field(default_factory=lambda: hand_grasp_rewards(DEX3))
  terminations: HandTrackingTerminations = field(default_factory=lambda: hand_tracking_terminations(DEX3))
  metrics: HandGraspMetrics = field(default_factory=lambda: hand_grasp_metrics(DEX3))
  agent: PpoRunnerCfg = field(default_factory=lambda: hand_tracking_agent("hand_grasp_tracking_dex3"))
