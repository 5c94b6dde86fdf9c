"""What is saved beside checkpoints so that play and evaluation rebuild the very same env.

A run folder holds `task.json` (task name, the overrides applied, observation and action sizes, and
the checkpoint an `init=` run started from) and `config.json` (the fully resolved config, readable;
functions by qualified name). Rebuilding is `make_task_cfg(task)` + the same overrides; the resolved
dump shows what that produced at training time.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path
from typing import Any

from coordex.train.overrides import task_overrides

RUN_FILE = "task.json"
CONFIG_FILE = "config.json"


def to_jsonable(value: Any) -> Any:
  if dataclasses.is_dataclass(value) and not isinstance(value, type):
    return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
  if isinstance(value, dict):
    return {str(k): to_jsonable(v) for k, v in value.items()}
  if isinstance(value, (list, tuple)):
    return [to_jsonable(v) for v in value]
  if isinstance(value, (str, Path)):
    return _package_relative(str(value))
  if isinstance(value, (int, float, bool)) or value is None:
    return value
  if callable(value):
    return f"{getattr(value, '__module__', '?')}:{getattr(value, '__qualname__', repr(value))}"
  return repr(value)


def _package_relative(text: str) -> str:
  """An absolute path inside the package's assets folder, written as 'assets/...' (run files carry no
  paths of the machine that trained them); any other string as it is."""
  from coordex.assets import assets_dir

  if not text.startswith("/"):
    return text
  try:
    root = assets_dir()
    return str(Path("assets") / Path(text).resolve().relative_to(root.resolve()))
  except (ValueError, FileNotFoundError, OSError):
    return text


def write_run_files(run_dir: Path, task: str, overrides: list[str], cfg: Any, obs_dims: dict, action_dim: int,
                    init: dict[str, str] | None = None) -> None:
  """`init`: the checkpoint (and its task) whose weights started this run, recorded as `init`."""
  run_dir.mkdir(parents=True, exist_ok=True)
  info = {"task": task, "overrides": task_overrides(overrides), "obs_dims": obs_dims, "action_dim": action_dim}
  if init is not None:
    info["init"] = to_jsonable(init)
  (run_dir / RUN_FILE).write_text(json.dumps(info, indent=2))
  (run_dir / CONFIG_FILE).write_text(json.dumps(to_jsonable(cfg), indent=2))


def read_run_info(checkpoint: Path) -> dict[str, Any]:
  run_file = checkpoint.parent / RUN_FILE
  if not run_file.is_file():
    raise FileNotFoundError(
      f"{run_file} is missing: a checkpoint needs the {RUN_FILE} written beside it by coordex-train "
      "to know which task and overrides rebuild its environment"
    )
  return json.loads(run_file.read_text())


def latest_checkpoint(run_dir: Path) -> Path:
  """The model_<iteration>.pt with the highest iteration in run_dir."""
  if run_dir.is_file():
    return run_dir
  candidates = sorted(run_dir.glob("model_*.pt"), key=lambda p: int(re.findall(r"\d+", p.stem)[-1]))
  if not candidates:
    raise FileNotFoundError(f"no model_<iteration>.pt checkpoint in {run_dir}")
  return candidates[-1]


def check_compatible(info: dict[str, Any], obs_dims: dict[str, int], action_dim: int, task: str) -> None:
  """Refuse a checkpoint whose task or tensor sizes differ from the env it is loaded into."""
  if info["task"] != task:
    raise ValueError(f"checkpoint was trained on task {info['task']!r}, not {task!r}")
  if info["action_dim"] != action_dim or info["obs_dims"] != obs_dims:
    raise ValueError(
      f"checkpoint sizes (obs {info['obs_dims']}, actions {info['action_dim']}) do not match this env "
      f"(obs {obs_dims}, actions {action_dim}); rebuild it with the checkpoint's own overrides {info['overrides']}"
    )


def require_training_state(checkpoint: Path) -> None:
  """Refuse to resume from a checkpoint without optimizer state (the shipped, play-only policies)."""
  from coordex.train.compact import read_checkpoint

  saved = read_checkpoint(checkpoint)
  if "optimizer_state_dict" not in saved:
    raise ValueError(
      f"{checkpoint} holds no optimizer state (a shipped policy, for coordex-play and coordex-eval): "
      "resume from a checkpoint that coordex-train wrote, or start a new run from its weights with "
      f"init={checkpoint.parent}"
    )
