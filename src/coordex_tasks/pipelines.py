"""The CoorDex pipeline of each task, stage by stage (coordex-pipeline task=NAME).

WalkGrab: the leg controller walks the scripted operator's demonstrations; the body teacher tracks
them and the hand teacher tracks the hand library made from them; both are distilled into priors;
WalkGrab trains on the frozen priors and is evaluated as in the paper. WalkPickTurn and OpenFridge
run the same chain (their own demonstrations are not recorded yet, so they use the WalkGrab body
prior, as their task configs do) and end with their own task. The shipped leg controller
and demonstrations stand in for stage 1 by default (`shipped=`), and the shipped teachers and priors
can stand in for theirs. The "tiny" preset runs every stage with a few worlds and iterations on the
CPU (the chain CI runs end to end).
"""

from __future__ import annotations

from coordex.train.pipeline import DemosStage, EvalStage, HandLibraryStage, PipelineCfg, TrainStage, register_pipeline
from coordex_tasks.tracking_hand.hand_library import build_hand_library

_TINY = ("scene.num_envs=2", "agent.max_iterations=1", "agent.num_steps_per_env=4")


def _tiny(*names: str) -> dict[str, tuple[str, ...]]:
  return {name: _TINY for name in names}


def _prior_stages() -> tuple:
  """Stage 1 to 4: leg controller, demonstrations, hand library, both teachers, both priors."""
  return (
    TrainStage("leg_controller", task="G1WujiVelocity", init="policies/g1_velocity",
               shipped="policies/g1_wuji_velocity"),
    DemosStage("demos", demo="WalkGrab", num=50, seed=0, leg_policy="{leg_controller}", shipped="demos/walkgrab"),
    HandLibraryStage("hand_library", source="{demos}", build=build_hand_library),
    TrainStage("body_teacher", task="BodyTracking", overrides=("commands.motion.motions={demos}",),
               shipped="policies/body_tracking_walkgrab"),
    TrainStage("hand_teacher", task="HandTracking", overrides=("commands.motion.motions={hand_library}",),
               shipped="policies/hand_tracking_wuji"),
    TrainStage("body_prior", task="BodyPrior",
               overrides=("commands.motion.motions={demos}", "agent.teacher={body_teacher}"),
               shipped="priors/body_walkgrab"),
    TrainStage("hand_prior", task="HandPrior",
               overrides=("commands.motion.motions={hand_library}", "agent.teacher={hand_teacher}"),
               shipped="priors/hand_wuji"),
  )


def _task_pipeline(task: str, stage: str) -> PipelineCfg:
  """The prior stages, then `task` on the frozen priors (stage `stage`) and its 50,000-episode evaluation."""
  return PipelineCfg(
    stages=(
      *_prior_stages(),
      TrainStage(stage, task=task,
                 overrides=("actions.body.prior={body_prior}/prior", "actions.hand.prior={hand_prior}/prior")),
      EvalStage("eval", checkpoint=f"{{{stage}}}", episodes=50000, overrides=("scene.num_envs=10000",)),
    ),
    default_shipped=("leg_controller", "demos"),
    presets={"tiny": {
      **_tiny("leg_controller", "body_teacher", "hand_teacher", "body_prior", "hand_prior", stage),
      "demos": ("num=1", "num_worlds=1"),
      "hand_library": ("synthetic=1",),
      "eval": ("episodes=2", "scene.num_envs=2", "episode_length_s=0.5"),
    }},
  )


def walkgrab_pipeline() -> PipelineCfg:
  return _task_pipeline("WalkGrab", "walkgrab")


def walkpickturn_pipeline() -> PipelineCfg:
  return _task_pipeline("WalkPickTurn", "walkpickturn")


def openfridge_pipeline() -> PipelineCfg:
  return _task_pipeline("OpenFridge", "openfridge")


register_pipeline("WalkGrab", walkgrab_pipeline)
register_pipeline("WalkPickTurn", walkpickturn_pipeline)
register_pipeline("OpenFridge", openfridge_pipeline)
