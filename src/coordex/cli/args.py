"""Shared parsing of `name=value` command lines into CLI options and config overrides."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
from pathlib import Path

from coordex.envs.registry import TaskCfg, list_tasks, make_task_cfg
from coordex.sim.devices import default_device
from coordex.train.checkpoint import latest_checkpoint, read_run_info
from coordex.train.distributed import rank_device, rank_info, rank_seed
from coordex.train.overrides import OverrideError, apply_overrides, parse_value



def split_args(argv: list[str], options: dict[str, str | None]) -> tuple[dict[str, str | None], list[str]]:
  """Pull the CLI's own `name=value` options out of argv; the rest are config overrides."""
  found = dict(options)
  overrides = []
  for arg in argv:
    if arg in ("-h", "--help"):
      raise SystemExit(0)
    if "=" not in arg:
      raise SystemExit(f"error: argument {arg!r} is not name=value (options: {sorted(options)}, or a config key)")
    name, value = arg.split("=", 1)
    if name in options:
      found[name] = value
    else:
      overrides.append(arg)
  return found, overrides


def positive_int(name: str, text: str | None) -> int:
  """A count option (worlds, episodes, steps): a whole number of at least 1, else a one-line error."""
  try:
    value = int(text or "")
  except ValueError:
    raise SystemExit(f"error: {name}={text!r}: expected a whole number") from None
  if value < 1:
    raise SystemExit(f"error: {name}={text!r}: must be at least 1")
  return value


def load_run(option: str, value: str | None) -> tuple[Path, dict]:
  """The checkpoint that a checkpoint=/resume= option names (a model_<it>.pt or its run folder) and its run info."""
  if not value:
    raise SystemExit(f"error: give {option}=PATH (a model_<it>.pt or its run folder)")
  path = Path(value)
  if not path.exists():
    raise SystemExit(f"error: {option}={path} does not exist; give a run folder or a model_<it>.pt file")
  checkpoint = latest_checkpoint(path)
  return checkpoint, read_run_info(checkpoint)


def load_run_task(option: str, value: str, task: str | None, overrides: list[str]) -> tuple[Path, dict, str, list[str]]:
  """load_run, plus the task and overrides that rebuild the run's env: the run's own settings first,
  then the command line's. A task= given beside it must be the run's."""
  checkpoint, info = load_run(option, value)
  if task and task != info["task"]:
    raise SystemExit(f"error: {option}={value} is a {info['task']!r} run, not {task!r}")
  return checkpoint, info, info["task"], info["overrides"] + overrides


def minutes_arg(text: str | None) -> float | None:
  """max_minutes=: None, or a positive number of minutes (else a one-line error)."""
  if text is None:
    return None
  try:
    minutes = float(text)
  except ValueError:
    raise SystemExit(f"error: max_minutes={text!r}: expected a number of minutes") from None
  if minutes <= 0:
    raise SystemExit(f"error: max_minutes={text!r}: must be positive")
  return minutes


def flag(options: dict[str, str | None], name: str) -> bool:
  """A true/false CLI option; anything else is an error, not a silent false."""
  value = parse_value(options[name] or "")
  if not isinstance(value, bool):
    raise SystemExit(f"error: {name}={options[name]!r}: expected true or false")
  return value


def build_task_cfg(task: str | None, overrides: list[str]) -> TaskCfg:
  """The task's config with overrides applied and the device chosen; exits with a clear message on bad input."""
  if not task:
    raise SystemExit(f"error: give task=NAME; registered tasks: {', '.join(list_tasks())}")
  try:
    cfg = make_task_cfg(task)
    cfg = apply_overrides(cfg, overrides)
  except (KeyError, OverrideError, ValueError) as err:
    raise SystemExit(f"error: {err.args[0] if err.args else err}") from None
  with user_errors():
    preflight(cfg)
  keys = {o.split("=", 1)[0] for o in overrides}
  ranks = rank_info()
  if ranks.distributed:
    try:
      cfg.device = rank_device(ranks, cfg.device if "device" in keys else None)
    except ValueError as err:
      raise SystemExit(f"error: {err}") from None
    cfg.seed = rank_seed(cfg.seed, ranks)
  elif "device" not in keys:
    cfg.device = default_device()
    if cfg.device == "cpu":
      message = "no CUDA GPU found: running on the cpu"
      if "scene.num_envs" not in keys and cfg.scene.num_envs > cfg.cpu_num_envs:
        cfg.scene.num_envs = cfg.cpu_num_envs
        message += f" with {cfg.cpu_num_envs} worlds (set scene.num_envs=N and device=... to choose)"
      print(message, file=sys.stderr, flush=True)
  return cfg


def preflight(cfg: TaskCfg) -> None:
  """Run the cheap input checks of the config's terms (a `preflight()` method, e.g. that the motion
  files exist) before any env is built."""
  for group in (cfg.commands, cfg.events, cfg.actions):
    if group is None or not dataclasses.is_dataclass(group):
      continue
    for f in dataclasses.fields(group):
      term = getattr(group, f.name)
      check = getattr(term, "preflight", None)
      if callable(check):
        check()
  check = getattr(cfg.agent, "preflight", None)
  if callable(check):
    try:
      check()
    except ValueError as err:
      raise SystemExit(f"error: {err}") from None


@contextlib.contextmanager
def user_errors():
  """Turn errors in what the user gave (a bad motion file, an unreadable checkpoint) into one
  `error: ...` line and exit code 1; COORDEX_DEBUG=1 shows the traceback instead."""
  from coordex.motion.clip import MotionFormatError
  from coordex.priors.artifact import PriorArtifactError
  from coordex.train.compact import CheckpointError

  try:
    yield
  except (MotionFormatError, CheckpointError, PriorArtifactError) as err:
    if os.environ.get("COORDEX_DEBUG") == "1":
      raise
    raise SystemExit(f"error: {err}") from None
