"""Shared parsing of `name=value` command lines into CLI options and config overrides.

Every check here runs before an environment is built. A bad argument raises `UsageError`: one
`error: ...` line naming the argument, the value and what would be valid. Run from a shell (the
console scripts and `python -m`), `entry_point` prints it on stderr and exits with code 2; errors
found while running (a corrupted checkpoint, a motion file of another robot) exit with code 1.
`COORDEX_DEBUG=1` shows the traceback instead.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import functools
import math
import os
import sys
import traceback
from collections.abc import Callable, Iterable
from pathlib import Path

from coordex.assets import resolve_asset_path
from coordex.envs.registry import TaskCfg, list_tasks, make_task_cfg
from coordex.sim.devices import default_device
from coordex.train.checkpoint import latest_checkpoint, read_run_info
from coordex.train.distributed import rank_device, rank_info, rank_seed
from coordex.train.overrides import OverrideError, apply_overrides, parse_value



class UsageError(SystemExit):
  """A bad command-line argument: its code is the one-line `error: ...` message (exit status 2 from a shell)."""

  def __init__(self, message: str):
    super().__init__(message if message.startswith("error: ") else f"error: {message}")


def entry_point(main: Callable[[list[str] | None], None]) -> Callable[[list[str] | None], None]:
  """Wrap a CLI's main: called from a shell (argv None), a UsageError prints its line on stderr and
  exits with 2; called with an argv (tests, scripts), it propagates as it is."""

  @functools.wraps(main)
  def run(argv: list[str] | None = None) -> None:
    if argv is not None:
      return main(argv)
    try:
      return main(None)
    except UsageError as err:
      if os.environ.get("COORDEX_DEBUG") == "1":
        traceback.print_exc()
      print(err.code, file=sys.stderr)
      raise SystemExit(2) from None

  return run


VALID = {
  "checkpoint": "a run folder or a model_<it>.pt", "resume": "a run folder or a model_<it>.pt",
  "init": "a run folder or a model_<it>.pt", "policy": "a run folder or a model_<it>.pt",
  "task": "a task name", "json": "a .json file", "onnx": "a .onnx file", "export": "a .npz or .csv file",
  "video": "a .mp4, .gif or .webm file", "frames": "a .png file", "log_root": "a folder", "root": "a folder",
  "plots": "a folder", "out": "a folder", "hand_library": "a folder", "source": "a clip or a folder of clips",
}
"""What a path-like option takes, for the message that refuses it empty."""

VIDEO_SUFFIXES = (".mp4", ".gif", ".webm")


def split_args(argv: list[str], options: dict[str, str | None], usage: str | None = None,
               config_keys: bool = True, may_be_empty: Iterable[str] = ()) -> tuple[dict[str, str | None], list[str]]:
  """Pull the CLI's own `name=value` options out of argv; the rest are config overrides.

  -h/--help anywhere prints `usage` and exits 0. An option given twice, or empty (`resume=`) unless
  it is in `may_be_empty`, is refused; a config key given twice keeps the last value, as overrides do.
  A name that is no option but spelled like one (`episode=` for `episodes=`) is refused with the
  option named, unless it is a field of a task config; with `config_keys` false every other name is."""
  if {"-h", "--help"} & set(argv):
    if usage:
      print(usage)
    raise SystemExit(0)
  found = dict(options)
  seen: dict[str, str] = {}
  overrides = []
  for arg in argv:
    if "=" not in arg:
      where = f"options: {', '.join(sorted(options))}" + (", or a config key=value" if config_keys else "")
      raise UsageError(f"argument {arg!r} is not name=value ({where})")
    name, value = arg.split("=", 1)
    if name in options:
      if name in seen:
        raise UsageError(f"{name}= is given twice ({seen[name]!r} and {value!r}); give it once")
      seen[name] = value
      if value == "" and name not in may_be_empty:
        what = f"give {VALID[name]}" if name in VALID else "give a value"
        raise UsageError(f"{name}= is empty: {what}, or leave {name}= out")
      found[name] = value
      continue
    if "." not in name and name not in _task_fields():
      close = difflib.get_close_matches(name, list(options), n=1, cutoff=0.7)
      if close or not config_keys:
        hint = f"; did you mean {close[0]}=?" if close else ""
        raise UsageError(f"unknown option {name!r}{hint} (options: {', '.join(sorted(options))})")
    overrides.append(arg)
  return found, overrides


@functools.cache
def _task_fields() -> frozenset[str]:
  """The top-level keys of the registered task configs (device, seed, scene, ...): overrides, not options."""
  from coordex.envs.registry import task_cfg_class

  return frozenset(f.name for task in list_tasks() for f in dataclasses.fields(task_cfg_class(task)))


def positive_int(name: str, text: str | None) -> int:
  """A count option (worlds, episodes, steps): a whole number of at least 1, else a one-line error."""
  value = whole_number(name, text)
  if value < 1:
    raise UsageError(f"{name}={text!r}: must be at least 1")
  return value


def count_list(name: str, text: str) -> list[int]:
  """A comma-separated list of counts (num_envs=1024,4096), each a whole number of at least 1."""
  try:
    counts = [int(p) for p in text.split(",")]
  except ValueError:
    counts = []
  if not counts or min(counts) < 1:
    raise UsageError(f"{name}={text!r}: give whole numbers of at least 1 separated by commas, e.g. {name}=1024,4096")
  return counts


def whole_number(name: str, text: str | None) -> int:
  """An integer option that may be zero or negative (a seed)."""
  try:
    return int(text or "")
  except ValueError:
    raise UsageError(f"{name}={text!r}: expected a whole number") from None


def output_file(name: str, text: str, suffixes: tuple[str, ...]) -> Path:
  """A file an option writes: one of `suffixes`, not a folder, in a folder that exists."""
  path = Path(text)
  _check_name_lengths(name, text, path)
  if path.suffix not in suffixes:
    raise UsageError(f"{name}={text}: give a {' or '.join(suffixes)} file")
  if path.is_dir():
    raise UsageError(f"{name}={text} is a folder; give a {' or '.join(suffixes)} file inside one")
  if not path.parent.is_dir():
    raise UsageError(f"{name}={text}: the folder {path.parent} does not exist; create it first")
  _check_writable(name, text, path.parent)
  return path


def _check_name_lengths(name: str, text: str, path: Path) -> None:
  """Each part of the path within the file system's limit (255 bytes on Linux and macOS)."""
  long = next((part for part in path.parts if len(part.encode()) > 255), None)
  if long is not None:
    raise UsageError(f"{name}=...{long[-20:]}: a name of {len(long.encode())} bytes; file systems take at most 255")


def _check_writable(name: str, text: str, folder: Path) -> None:
  """Make and remove a scratch file in folder: permissions alone do not tell (root, read-only mounts, /proc)."""
  import tempfile

  try:
    with tempfile.TemporaryFile(dir=folder):
      pass
  except OSError as err:
    raise UsageError(f"{name}={text}: cannot write in {folder} ({err.strerror}); give a path in a writable folder") from None


def output_folder(name: str, text: str) -> Path:
  """A folder an option writes into (created when missing): neither an existing file nor inside one."""
  path = Path(text)
  _check_name_lengths(name, text, path)
  if path.exists() and not path.is_dir():
    raise UsageError(f"{name}={text} is a file; give a folder")
  above = next((p for p in path.parents if p.exists()), None)
  if above is not None and not above.is_dir():
    raise UsageError(f"{name}={text}: {above} is a file, so no folder can be made inside it; give another folder")
  if above is not None:
    _check_writable(name, text, above)
  return path


def check_device(text: str) -> None:
  """device=: cpu, cuda or cuda:N that this machine has; anything else is a one-line error."""
  from coordex.sim.devices import resolve_device

  try:
    resolve_device(text)
  except (RuntimeError, ValueError) as err:  # its message names device= and what is valid
    raise UsageError(str(err)) from None


def load_run(option: str, value: str | None, shipped: bool = True) -> tuple[Path, dict]:
  """The checkpoint that a checkpoint=/resume=/init= option names (a model_<it>.pt or its run folder, or,
  with `shipped`, a shipped one by its name under assets/, e.g. policies/g1_velocity) and its run info.
  resume= passes shipped=False: a resumed run writes into its folder, which is never one under assets/."""
  if not value:
    raise UsageError(f"give {option}=PATH (a model_<it>.pt or its run folder)")
  path = resolve_asset_path(value) if shipped else Path(value)
  if not path.exists():
    if not shipped:
      raise UsageError(f"{option}={value} does not exist; give a run folder or a model_<it>.pt file")
    raise UsageError(f"{option}={value} does not exist here or under assets/; give a run folder, a model_<it>.pt "
                     "file or a shipped policy (policies/...)")
  if path.is_file() and path.suffix != ".pt":
    hint = " (an exported .onnx policy runs outside coordex)" if path.suffix == ".onnx" else ""
    raise UsageError(f"{option}={path} is a {path.suffix or 'suffix-less'} file, not a checkpoint; give its run folder "
                     f"or a model_<it>.pt in one{hint}")
  try:
    checkpoint = latest_checkpoint(path)
    return checkpoint, read_run_info(checkpoint)
  except (FileNotFoundError, ValueError) as err:  # no model_<it>.pt there, or no task.json beside it
    raise UsageError(f"{option}={path}: {err}; give a coordex-train run folder or a model_<it>.pt in one") from None


def load_run_task(option: str, value: str, task: str | None, overrides: list[str],
                  shipped: bool = True) -> tuple[Path, dict, str, list[str]]:
  """load_run, plus the task and overrides that rebuild the run's env: the run's own settings first,
  then the command line's. A task= given beside it must be the run's."""
  checkpoint, info = load_run(option, value, shipped)
  if task and task != info["task"]:
    raise UsageError(f"{option}={value} is a {info['task']!r} run, not {task!r}")
  return checkpoint, info, info["task"], info["overrides"] + overrides


def minutes_arg(text: str | None) -> float | None:
  """max_minutes=: None, or a positive number of minutes (else a one-line error)."""
  if text is None:
    return None
  try:
    minutes = float(text)
  except ValueError:
    raise UsageError(f"max_minutes={text!r}: expected a number of minutes") from None
  if not math.isfinite(minutes) or minutes <= 0:
    raise UsageError(f"max_minutes={text!r}: must be a positive, finite number of minutes")
  return minutes


def flag(options: dict[str, str | None], name: str) -> bool:
  """A true/false CLI option; anything else is an error, not a silent false."""
  value = parse_value(options[name] or "")
  if not isinstance(value, bool):
    raise UsageError(f"{name}={options[name]!r}: expected true or false")
  return value


def build_task_cfg(task: str | None, overrides: list[str]) -> TaskCfg:
  """The task's config with overrides applied and the device chosen; exits with a clear message on bad input."""
  if not task:
    raise UsageError(f"give task=NAME; registered tasks: {', '.join(list_tasks())}")
  try:
    cfg = make_task_cfg(task)
    cfg = apply_overrides(cfg, overrides)
  except (KeyError, OverrideError, ValueError) as err:
    raise UsageError(f"{err.args[0] if err.args else err}") from None
  keys = {o.split("=", 1)[0] for o in overrides}
  if "device" in keys:
    check_device(cfg.device)
  preflight(cfg)
  ranks = rank_info()
  if ranks.distributed:
    try:
      cfg.device = rank_device(ranks, cfg.device if "device" in keys else None)
    except ValueError as err:
      raise UsageError(str(err)) from None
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
  """Run the cheap input checks of the config's terms before any env is built: a term config's
  `preflight(task)` (e.g. that the motion files exist; `task` is the whole config, for a check that needs
  the rest of it, as one of its metrics); what they refuse was named on the command line (UsageError)."""
  from coordex.motion.clip import MotionFormatError
  from coordex.priors.artifact import PriorArtifactError
  from coordex.train.compact import CheckpointError

  for group in (cfg.commands, cfg.events, cfg.actions):
    if group is None or not dataclasses.is_dataclass(group):
      continue
    for f in dataclasses.fields(group):
      term = getattr(group, f.name)
      check = getattr(term, "preflight", None)
      if callable(check):
        try:
          check(cfg)
        except (MotionFormatError, CheckpointError, PriorArtifactError, ValueError) as err:
          if os.environ.get("COORDEX_DEBUG") == "1":
            raise  # the traceback where the check failed, once
          raise UsageError(str(err)) from None
  check = getattr(cfg.agent, "preflight", None)
  if callable(check):
    try:
      check()
    except ValueError as err:
      raise UsageError(str(err)) from None


@contextlib.contextmanager
def user_errors():
  """Turn errors in what the user gave (a bad motion file, an unreadable checkpoint) into one
  `error: ...` line and exit code 1; COORDEX_DEBUG=1 shows the traceback instead."""
  from coordex.motion.clip import MotionFormatError
  from coordex.priors.artifact import PriorArtifactError
  from coordex.scene.names import UnknownName
  from coordex.train.compact import CheckpointError

  try:
    yield
  except (MotionFormatError, CheckpointError, PriorArtifactError, UnknownName) as err:
    if os.environ.get("COORDEX_DEBUG") == "1":
      raise
    raise SystemExit(f"error: {err}") from None
