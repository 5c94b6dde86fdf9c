"""coordex-pipeline task=NAME [root=pipelines/NAME] [max_minutes=M] [shipped=STAGES|all|none] [preset=tiny]
                 [device=cpu|cuda] [<stage>.<key>=value ...]
coordex-pipeline list

Runs the task's whole pipeline (demonstrations -> leg controller -> teachers -> priors -> the task ->
evaluation), each stage writing its artifact into root. A stage whose artifact exists and validates
is skipped, an unfinished training stage resumes from its checkpoint, and max_minutes bounds one
invocation: run the same line again to continue. shipped= names the stages whose artifact under
assets/ stands in (default: the task's stage-1 data; `all`: every stage that has one). Prints the
stage table and writes it to root/stages.json. preset=tiny runs every stage with a few worlds and
iterations (minutes on a CPU); presets combine (preset=tiny,free_hand). WalkGrab's hand stages are
HandGraspTracking and HandGraspPrior, on a library that keeps the bottle; its free_hand preset makes
them the free-space HandTracking and HandPrior.
Stage settings: body_teacher.scene.num_envs=8, demos.num=10, hand_teacher.task=..., ...
"""

from __future__ import annotations

import json
import sys

from coordex.cli.args import (
  UsageError, build_task_cfg, check_device, entry_point, minutes_arg, output_folder, split_args, user_errors,
)

USAGE = __doc__


@entry_point
def main(argv: list[str] | None = None) -> None:
  argv = sys.argv[1:] if argv is None else argv
  if not argv or argv[0] in ("-h", "--help"):
    print(USAGE)
    return
  from coordex.train.pipeline import (
    Pipeline, PipelineError, apply_stage_settings, check_stage_settings, list_pipelines, make_pipeline,
  )

  if argv[0] in ("list", "--list"):
    print("\n".join(list_pipelines()))
    return
  opts, settings = split_args(argv, {"task": None, "root": None, "max_minutes": None, "shipped": None,
                                     "preset": None, "device": None}, usage=USAGE, may_be_empty=("shipped",))
  task = opts["task"]
  if not task:
    raise UsageError(f"give task=NAME; pipelines: {', '.join(list_pipelines())}")
  max_minutes = minutes_arg(opts["max_minutes"])
  device = opts["device"]
  if device is not None:
    check_device(device)
  pipeline = None
  root = output_folder("root", opts["root"] or f"pipelines/{task}")
  try:
    cfg = make_pipeline(task)
    for name in filter(None, (opts["preset"] or "").split(",")):
      if name not in cfg.presets:
        raise PipelineError(f"preset={name!r}: the {task} pipeline has presets {sorted(cfg.presets)}")
      apply_stage_settings(cfg, [f"{stage}.{item}" for stage, items in cfg.presets[name].items() for item in items])
    apply_stage_settings(cfg, settings)
    check_stage_settings(cfg)
    shipped = _shipped(opts["shipped"], cfg)
    pipeline = Pipeline(cfg, root, task, _task_cfg_factory(device), shipped=shipped, device=device)
  except PipelineError as err:
    raise UsageError(str(err)) from None
  try:
    with user_errors():
      finished = pipeline.run(max_minutes=max_minutes)
  except PipelineError as err:
    raise SystemExit(f"error: {err}") from None
  except KeyboardInterrupt as stop:  # Ctrl-C or SIGTERM: the stage saved its checkpoint
    if pipeline is not None:
      print(pipeline.format_table())
    print(f"stopped: run `coordex-pipeline task={task} root={root}` again to continue")
    raise SystemExit(143 if type(stop).__name__ == "Terminated" else 130) from None
  print(pipeline.format_table())
  (root / "stages.json").write_text(json.dumps(pipeline.table(), indent=2))
  print(f"stage table: {root / 'stages.json'}")
  if not finished:
    print(f"unfinished: run `coordex-pipeline task={task} root={root}` again to continue")


def _shipped(text: str | None, cfg) -> tuple[str, ...]:
  if text is None:
    return cfg.default_shipped
  if not text.strip(","):
    raise UsageError("shipped= is empty: give stage names (comma-separated), all, or none for no shipped stage")
  if text == "none":
    return ()
  if text == "all":
    return tuple(s.name for s in cfg.stages if s.shipped)
  return tuple(s for s in text.split(",") if s)


def _task_cfg_factory(device: str | None):
  def make(task: str, overrides: list[str]):
    extra = [f"device={device}"] if device and not any(o.startswith("device=") for o in overrides) else []
    return build_task_cfg(task, [*overrides, *extra])

  return make


if __name__ == "__main__":
  main()
