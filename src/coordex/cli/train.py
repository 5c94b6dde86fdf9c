"""coordex-train task=NAME [key=value ...] [resume=RUN_DIR] [init=RUN_OR_CHECKPOINT] [log_root=logs] [max_minutes=M]
coordex-train list
coordex-train task=NAME --show-config       every config key of the task with its value (then exits)

max_minutes stops after the iteration in which that much wall clock has passed, saving a checkpoint:
train in slices and continue each with resume=RUN_DIR.
init starts a new run from the actor and critic of another run (or shipped policy) with the same
observation and action sizes, e.g. init=assets/policies/g1_velocity; the optimizer starts fresh.
"""

from __future__ import annotations

import sys
from pathlib import Path

from coordex.cli.args import (
  UsageError, build_task_cfg, entry_point, flag, load_run, load_run_task, minutes_arg, output_folder, split_args,
  user_errors,
)
from coordex.envs.registry import list_tasks
from coordex.train.agent_cfg import DistillationRunnerCfg
from coordex.train.checkpoint import require_training_state

USAGE = __doc__


@entry_point
def main(argv: list[str] | None = None) -> None:
  argv = sys.argv[1:] if argv is None else argv
  if not argv or argv[0] in ("-h", "--help"):
    print(USAGE)
    print("tasks:", ", ".join(list_tasks()))
    return
  if argv[0] in ("list", "--list"):
    print("\n".join(list_tasks()))
    return
  if "--show-config" in argv:
    _show_config([a for a in argv if a != "--show-config"])
    return
  opts, overrides = split_args(argv, {
    "task": None, "resume": None, "init": None, "log_root": "logs", "onnx": "true", "max_minutes": None,
  }, usage=USAGE)
  max_minutes, export_onnx = minutes_arg(opts["max_minutes"]), flag(opts, "onnx")
  log_root = output_folder("log_root", opts["log_root"])
  resume = Path(opts["resume"]) if opts["resume"] else None
  init = None
  if opts["init"]:
    if resume is not None:
      raise UsageError("give resume= (continue a run) or init= (start a new run from weights), not both")
    init, _ = load_run("init", opts["init"])
  task = opts["task"]
  if resume is not None:
    checkpoint, _, task, overrides = load_run_task("resume", opts["resume"], task, overrides, shipped=False)
    try:
      with user_errors():
        require_training_state(checkpoint)
    except ValueError as err:
      raise SystemExit(f"error: {err}") from None
  cfg = build_task_cfg(task, overrides)
  if init is not None and isinstance(cfg.agent, DistillationRunnerCfg):
    raise UsageError(f"init= starts a PPO run from weights; {task} distills a student from its agent.teacher "
                     "(leave init= out)")

  from coordex.train.runner import IncompatibleInit, Terminated, train  # slow imports: only after the args are valid

  try:
    with user_errors():
      train(cfg, overrides, log_root=log_root, resume=resume, export_onnx=export_onnx, max_minutes=max_minutes,
            init=init)
  except IncompatibleInit as err:
    raise SystemExit(f"error: {err}") from None
  except Terminated:
    raise SystemExit(143) from None  # 128 + SIGTERM, after the checkpoint
  except KeyboardInterrupt:
    raise SystemExit(130) from None


def _show_config(argv: list[str]) -> None:
  """Print every leaf key of the task's config (overrides applied) as key=value, the form overrides take."""
  import dataclasses

  from coordex.train.checkpoint import to_jsonable
  from coordex.train.overrides import all_keys

  opts, overrides = split_args(argv, {"task": None}, usage=USAGE)
  cfg = build_task_cfg(opts["task"], overrides)
  for key in all_keys(cfg):
    node = cfg
    for part in key.split("."):
      node = getattr(node, part)
    if not dataclasses.is_dataclass(node):
      print(f"{key}={to_jsonable(node)}")


if __name__ == "__main__":
  main()
