"""The CoorDex pipeline of each task, stage by stage (coordex-pipeline task=NAME).

WalkGrab: the leg controller walks the scripted operator's demonstrations; the body teacher tracks
them and the hand teacher tracks the hand library made from them, closing on the demonstrations'
bottle (HandGraspTracking; preset `free_hand`: the free-space HandTracking); both are distilled into
priors; WalkGrab trains on the frozen priors and is
evaluated as in the paper. OpenFridge and WalkPickTurn run the same chain on their own demonstrations
(the paper's task-specific body priors; no body teacher or prior of theirs is shipped, so those two
stages always train), with the free-space hand stages: the fridge's handle is jointed, which a grasp
library cannot keep, and a cube library has not been tried. No free-space hand teacher or prior is shipped
either, so those stages always train too. Every hand teacher starts from the shipped grasp teacher of its
hand (the hand teachers of both kinds read the same observations), as the other tasks' body teachers start
from WalkGrab's. The shipped leg controller
and demonstrations stand in for stage 1 by default (`shipped=`), and the shipped teachers and priors
can stand in for theirs. WalkGrabDex3 runs WalkGrab's chain with the Dex3-1 hand stages (its hand library
from the demonstrations recorded with the G1 + Dex3-1, `hand_demos`; its own hand teacher and prior) and
WalkGrab's body teacher and prior, which read the body joints only. The "tiny" preset runs every stage with a few worlds and iterations on the
CPU (the chain CI runs end to end).
"""

from __future__ import annotations

from functools import partial

from coordex.train.pipeline import DemosStage, EvalStage, HandLibraryStage, PipelineCfg, TrainStage, register_pipeline
from coordex_tasks.robots import DEX3, WUJI, HandSpec
from coordex_tasks.tracking_hand.hand_library import build_hand_library

_TINY = ("scene.num_envs=2", "agent.max_iterations=1", "agent.num_steps_per_env=4")


def _tiny(*names: str) -> dict[str, tuple[str, ...]]:
  return {name: _TINY for name in names}


_HAND_STAGES = {
  # (hand, grasp): teacher task, prior task, their shipped stand-ins (none of the free-space stages:
  # docs/results.md, "Retired artifacts")
  ("wuji", False): ("HandTracking", "HandPrior", None, None),
  ("dex3", False): ("HandTrackingDex3", "HandPriorDex3", None, None),
  ("wuji", True): ("HandGraspTracking", "HandGraspPrior", "policies/hand_grasp_tracking_wuji",
                   "priors/hand_wuji_grasp"),
  ("dex3", True): ("HandGraspTrackingDex3", "HandGraspPriorDex3", "policies/hand_grasp_tracking_dex3",
                   "priors/hand_dex3_grasp"),
}
"""The hand stages of each hand, free-space or closing on the demonstrations' objects (grasp)."""


def _shipped_demos(demo: str) -> str:
  from coordex.motion.demo_cfg import make_demo_cfg

  return make_demo_cfg(demo).shipped


def _prior_stages(demo: str = "WalkGrab", body: str | None = "walkgrab", hand: HandSpec = WUJI,
                  attempts: int = 50, hand_demo: str | None = None, grasp: bool = False) -> tuple:
  """Stage 1 to 4: leg controller, demonstrations, hand library, both teachers, both priors. `demo` names
  the demonstrations the body teacher and prior learn from (`attempts` of its operator when they are
  recorded); `body` the shipped body teacher and prior made from them (policies/body_tracking_<body>,
  priors/body_<body>), None where none is shipped: that body teacher then starts from the shipped
  WalkGrab teacher, which walks and already follows most of the other tasks' clips; `hand` the hand of
  the hand stages; `hand_demo` the demonstrations of the robot carrying that hand, recorded by stage
  `hand_demos` for the hand library (None: the hand library comes from `demo`'s); `grasp` the hand stages
  that close on the demonstrations' objects (HandGraspTracking, then HandGraspPrior) instead of the
  free-space ones. The hand teacher starts from the shipped grasp teacher of `hand` either way."""
  teacher_task, prior_task, shipped_teacher, shipped_prior = _HAND_STAGES[hand.name, grasp]
  return (
    TrainStage("leg_controller", task="G1WujiVelocity", init="policies/g1_velocity",
               shipped="policies/g1_wuji_velocity"),
    DemosStage("demos", demo=demo, num=attempts, seed=0, leg_policy="{leg_controller}", shipped=_shipped_demos(demo)),
    *([DemosStage("hand_demos", demo=hand_demo, num=attempts, seed=0, leg_policy="{leg_controller}",
                  shipped=_shipped_demos(hand_demo))] if hand_demo else []),
    HandLibraryStage("hand_library", source="{hand_demos}" if hand_demo else "{demos}", objects=grasp,
                     build=partial(build_hand_library, hand=hand)),
    TrainStage("body_teacher", task="BodyTracking", overrides=("commands.motion.motions={demos}",),
               shipped=body and f"policies/body_tracking_{body}",
               init=None if body else "policies/body_tracking_walkgrab"),
    TrainStage("hand_teacher", task=teacher_task, overrides=("commands.motion.motions={hand_library}",),
               shipped=shipped_teacher, init=_HAND_STAGES[hand.name, True][2]),
    TrainStage("body_prior", task="BodyPrior",
               overrides=("commands.motion.motions={demos}", "agent.teacher={body_teacher}"),
               shipped=body and f"priors/body_{body}"),
    TrainStage("hand_prior", task=prior_task,
               overrides=("commands.motion.motions={hand_library}", "agent.teacher={hand_teacher}"),
               shipped=shipped_prior),
  )


def _task_pipeline(task: str, stage: str, demo: str = "WalkGrab", body: str | None = "walkgrab",
                   hand: HandSpec = WUJI, attempts: int = 50, hand_demo: str | None = None,
                   grasp: bool = False) -> PipelineCfg:
  """The prior stages (`_prior_stages(demo, body, hand, attempts, hand_demo, grasp)`), then `task` on the
  frozen priors (stage `stage`) and its 50,000-episode evaluation. With `grasp`, preset `free_hand` puts
  the free-space hand stages back."""
  presets = {"free_hand": _free_hand(hand)} if grasp else {}
  return PipelineCfg(
    stages=(
      *_prior_stages(demo, body, hand, attempts, hand_demo, grasp),
      TrainStage(stage, task=task,
                 overrides=("actions.body.prior={body_prior}/prior", "actions.hand.prior={hand_prior}/prior")),
      EvalStage("eval", checkpoint=f"{{{stage}}}", episodes=50000, overrides=("scene.num_envs=10000",)),
    ),
    default_shipped=("leg_controller", "demos", *(("hand_demos",) if hand_demo else ())),
    presets={**presets, "tiny": {
      **_tiny("leg_controller", "body_teacher", "hand_teacher", "body_prior", "hand_prior", stage),
      "demos": ("num=1", "num_worlds=1"),
      # attempt 0 of seed 1 succeeds alone (tests/test_demos.py); seed 0's does not
      **({"hand_demos": ("num=1", "num_worlds=1", "seed=1")} if hand_demo else {}),
      "hand_library": ("synthetic=1",),
      "eval": ("episodes=2", "scene.num_envs=2", "episode_length_s=0.5"),
    }},
  )


def _free_hand(hand: HandSpec) -> dict[str, tuple[str, ...]]:
  """The free-space hand stages: the hand library without its objects, `HandTracking` and `HandPrior` (for the
  Dex3-1 their Dex3 tasks). No stand-in of theirs is shipped; changing a stage's task drops the grasp one."""
  teacher_task, prior_task, _, _ = _HAND_STAGES[hand.name, False]
  return {
    "hand_library": ("objects=false",),
    "hand_teacher": (f"task={teacher_task}",),
    "hand_prior": (f"task={prior_task}",),
  }


def walkgrab_pipeline() -> PipelineCfg:
  """WalkGrab's hand stages close on the bottle by default: within the residual's bound only a prior
  distilled from that teacher grips (docs/walkgrab.md), and WalkGrab's own default hand prior is the
  shipped one of them (priors/hand_wuji_grasp)."""
  return _task_pipeline("WalkGrab", "walkgrab", grasp=True)


def walkpickturn_pipeline() -> PipelineCfg:
  # Its operator succeeds in 20% of attempts: 100 give the 20 clips of the shipped set.
  return _task_pipeline("WalkPickTurn", "walkpickturn", demo="WalkPickTurn", body=None, attempts=100)


def openfridge_pipeline() -> PipelineCfg:
  return _task_pipeline("OpenFridge", "openfridge", demo="OpenFridge", body=None)


def walkgrab_dex3_pipeline() -> PipelineCfg:
  """WalkGrab's chain with the Dex3-1 hand stages, which close on the bottle as WalkGrab's do."""
  return _task_pipeline("WalkGrabDex3", "walkgrab_dex3", hand=DEX3, hand_demo="WalkGrabDex3", grasp=True)


register_pipeline("WalkGrab", walkgrab_pipeline)
register_pipeline("WalkGrabDex3", walkgrab_dex3_pipeline)
register_pipeline("WalkPickTurn", walkpickturn_pipeline)
register_pipeline("OpenFridge", openfridge_pipeline)
