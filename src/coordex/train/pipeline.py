"""A task's whole pipeline as one resumable run: each stage writes its artifact into one pipeline folder.

    <root>/pipeline.json          the stages' states, artifacts, iterations, minutes and headline numbers
    <root>/<stage>/...            each stage's output (a demonstration set, a run folder, an eval json)

A stage is skipped when its artifact exists and validates, an unfinished training stage resumes from
its last checkpoint, and a shipped artifact (under assets/) may stand in for a stage. Stages name
their inputs as `{stage}` in their settings (e.g. `agent.teacher={body_teacher}`), resolved to that
stage's artifact. `max_minutes` bounds one invocation: a training stage gets what is left and saves
a checkpoint when it runs out; the next invocation continues there.

Stage kinds: `DemosStage` (scripted-operator demonstrations), `HandLibraryStage` (the floating hand's
motion library), `TrainStage` (any coordex-train task: PPO or distillation) and `EvalStage`
(coordex-eval of a training stage). Pipelines are registered by task name (`register_pipeline`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import shutil
import time
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from coordex.assets import resolve_asset_path

STATE_FILE = "pipeline.json"
_REF = re.compile(r"\{(\w+)\}")


class PipelineError(ValueError):
  """A pipeline folder, artifact or setting that cannot be used; the message names it and why."""


@dataclass
class Stage:
  name: str
  shipped: str | None = None
  """An artifact under assets/ that can stand in for this stage (a demo set, a run folder, a prior)."""


@dataclass
class DemosStage(Stage):
  demo: str = ""
  """The demonstration recipe (coordex-demos task=)."""
  num: int = 50
  seed: int = 0
  num_worlds: int | None = None
  leg_policy: str | None = None
  """The leg controller that walks (a run folder or `{stage}`); None: the recipe's own."""


HandLibraryFingers = Literal["recorded", "commanded"]
"""Where a hand library's demonstration fingers come from (the builder's `fingers`)."""


@dataclass
class HandLibraryStage(Stage):
  source: str = ""
  """The demonstrations it is built from (`{demos}`)."""
  synthetic: int = 40
  seed: int = 0
  fingers: HandLibraryFingers = "recorded"
  """The demonstrations' finger joints as recorded, or the targets their operator commanded ("commanded")."""
  objects: bool = False
  """Keep the demonstrations' objects in the clips (HandGraspTracking's library)."""
  build: Callable[..., dict] | None = None
  """build(source, out, seed=, synthetic=, fingers=, objects=) -> summary with 'clips' and 'seconds' (the
  hand's library builder, given by the task's pipeline)."""


@dataclass
class TrainStage(Stage):
  task: str = ""
  overrides: tuple[str, ...] = ()
  """key=value settings of the task; `{stage}` names another stage's artifact."""
  init: str | None = None
  """Start from another run's weights (init=), e.g. a shipped policy."""


@dataclass
class EvalStage(Stage):
  checkpoint: str = ""
  """The run to evaluate (`{stage}`)."""
  episodes: int = 50000
  overrides: tuple[str, ...] = ()


@dataclass
class PipelineCfg:
  stages: tuple[Stage, ...]
  default_shipped: tuple[str, ...] = ()
  """Stages that their shipped artifact stands in for unless told otherwise (`shipped=`)."""
  presets: dict[str, dict[str, tuple[str, ...]]] = field(default_factory=dict)
  """Named sets of per-stage settings, e.g. "tiny": a few worlds and iterations per stage (the CPU chain)."""

  def stage(self, name: str) -> Stage:
    for s in self.stages:
      if s.name == name:
        return s
    raise PipelineError(f"the pipeline has no stage {name!r}; stages: {[s.name for s in self.stages]}")


_PIPELINES: dict[str, Callable[[], PipelineCfg]] = {}


def register_pipeline(task: str, factory: Callable[[], PipelineCfg]) -> None:
  _PIPELINES[task] = factory


def _load_bundled() -> None:
  import coordex_tasks  # noqa: F401  (importing registers the bundled pipelines)


def list_pipelines() -> list[str]:
  _load_bundled()
  return sorted(_PIPELINES)


def make_pipeline(task: str) -> PipelineCfg:
  _load_bundled()
  if task not in _PIPELINES:
    raise PipelineError(f"no pipeline for task {task!r}; pipelines: {', '.join(list_pipelines()) or 'none'}")
  return _PIPELINES[task]()


_RUN_SETTINGS = {
  "init": "a run, a shipped policy (policies/...) or none",
  "shipped": "a shipped run under assets/ (policies/..., priors/...) or none",
}
"""A training stage's settings that name a run (or none), with what they take."""


def apply_stage_settings(cfg: PipelineCfg, settings: list[str]) -> PipelineCfg:
  """`<stage>.<key>=<value>`: a field of a demo or hand-library stage (num, seed, ...), or a key=value
  of a training or evaluation stage's task (appended to its overrides; `episodes` for evaluation, `init`
  for training: the weights a new run starts from, `none` for none; `task` for training: the registered
  task the stage trains, e.g. hand_teacher.task=HandTracking, which drops a shipped stand-in of
  another task; `shipped` for training: the run under assets/ that `shipped=` puts in its place)."""
  stages = {s.name: s for s in cfg.stages}
  for item in settings:
    head, sep, value = item.partition("=")
    name, dot, key = head.partition(".")
    if not sep or not dot or not key:
      raise PipelineError(f"{item!r}: stage settings are <stage>.<key>=<value>, e.g. body_teacher.scene.num_envs=8")
    if name not in stages:
      raise PipelineError(f"{item!r}: no stage {name!r}; stages: {list(stages)}")
    stage = stages[name]
    if isinstance(stage, TrainStage) and key in _RUN_SETTINGS:
      if not value:
        raise PipelineError(f"{item!r}: {name}.{key} takes {_RUN_SETTINGS[key]}")
      setattr(stage, key, None if value == "none" else value)
      continue
    if isinstance(stage, TrainStage) and key == "task":
      from coordex.envs.registry import list_tasks

      if value not in list_tasks():
        raise PipelineError(f"{item!r}: no registered task {value!r}; tasks: {', '.join(list_tasks())}")
      if value != stage.task:
        stage.shipped = None  # its stand-in is a run of the task it had
      stage.task = value
      continue
    if isinstance(stage, (TrainStage, EvalStage)) and not (isinstance(stage, EvalStage) and key == "episodes"):
      stage.overrides = (*stage.overrides, f"{key}={value}")
      continue
    fields = {f.name: f for f in dataclasses.fields(stage) if f.name not in ("name", "overrides", "build")}
    if key not in fields:
      raise PipelineError(f"{item!r}: stage {name!r} ({type(stage).__name__}) has no setting {key!r}; it has "
                          f"{sorted(fields)}")
    current = getattr(stage, key)
    if isinstance(current, bool):
      if value not in ("true", "false"):
        raise PipelineError(f"{item!r}: {name}.{key} is true or false")
      setattr(stage, key, value == "true")
      continue
    hint = typing.get_type_hints(type(stage))[key]
    choices = typing.get_args(hint) if typing.get_origin(hint) is Literal else ()
    if choices and value not in choices:
      raise PipelineError(f"{item!r}: {name}.{key} is one of {', '.join(choices)}")
    try:
      setattr(stage, key, int(value) if isinstance(current, int) or key in ("num_worlds",) else value)
    except ValueError:
      raise PipelineError(f"{item!r}: {key} takes a whole number") from None
  return cfg


def check_stage_settings(cfg: PipelineCfg) -> None:
  """Apply each training and evaluation stage's settings to a fresh config of its task, so that a
  mistyped key or value stops the pipeline before any stage runs. Settings that name another stage's
  artifact (`{stage}`) are left to the run: those artifacts do not exist yet."""
  from coordex.envs.registry import make_task_cfg
  from coordex.train.overrides import OverrideError, apply_overrides

  trained = {s.name: s for s in cfg.stages if isinstance(s, TrainStage)}
  for stage in cfg.stages:
    if isinstance(stage, TrainStage):
      task, overrides = stage.task, stage.overrides
      if stage.init and not _REF.search(stage.init):
        _check_init(stage)
    elif isinstance(stage, EvalStage):
      source = trained.get(next(iter(_REF.findall(stage.checkpoint)), ""))
      if source is None:
        continue
      task, overrides = source.task, (*source.overrides, *stage.overrides)
    else:
      continue
    try:
      apply_overrides(make_task_cfg(task), [o for o in overrides if not _REF.search(o)])
    except (KeyError, OverrideError, ValueError) as err:
      own = f"; an evaluation stage's own setting is {stage.name}.episodes" if isinstance(stage, EvalStage) else ""
      raise PipelineError(f"stage {stage.name!r} ({task}): {err.args[0] if err.args else err}{own}") from None


def _check_init(stage: TrainStage) -> None:
  """A stage's init= must name a run folder or checkpoint with its run info (its sizes are checked
  against the task when the run starts)."""
  from coordex.train.checkpoint import latest_checkpoint, read_run_info

  path = resolve_asset_path(stage.init)
  try:
    read_run_info(latest_checkpoint(path))
  except (FileNotFoundError, ValueError) as err:
    raise PipelineError(f"stage {stage.name!r}: init={stage.init}: {err}; give a run folder, a model_<it>.pt "
                        "or a shipped policy (e.g. policies/body_tracking_walkgrab), or none") from None


# -- the run --------------------------------------------------------------------------------------------------


@dataclass
class StageRecord:
  state: str = "pending"
  """pending, running (unfinished: resumes), done, shipped."""
  artifact: str | None = None
  minutes: float = 0.0
  """Wall minutes this stage has run, over all invocations."""
  iterations: int | None = None
  metric: str = ""
  signature: str = ""
  """Hash of the stage's settings (its iteration target aside) and of its inputs' artifacts and
  iterations when it last ran: a stage whose signature changed runs again, and so do those after it."""


class Pipeline:
  """Runs a PipelineCfg in a folder. `make_task_cfg(task, overrides)` builds a training stage's config
  (the CLI's, with its device and CPU defaults)."""

  def __init__(self, cfg: PipelineCfg, root: Path, task: str, make_task_cfg: Callable[[str, list[str]], Any],
               shipped: tuple[str, ...], device: str | None = None):
    self.cfg, self.root, self.task = cfg, Path(root), task
    self._make_task_cfg = make_task_cfg
    self.device = device
    unknown = [s for s in shipped if s not in {st.name for st in cfg.stages}]
    if unknown:
      raise PipelineError(f"shipped={','.join(shipped)}: no stage {unknown}; stages: {[s.name for s in cfg.stages]}")
    no_asset = [s for s in shipped if not cfg.stage(s).shipped]
    if no_asset:
      raise PipelineError(f"shipped: stages {no_asset} have no shipped artifact to stand in")
    self.shipped = shipped
    self.records = self._load()

  # state file ------------------------------------------------------------------------------------------------
  def _load(self) -> dict[str, StageRecord]:
    path = self.root / STATE_FILE
    records = {s.name: StageRecord() for s in self.cfg.stages}
    if not path.is_file():
      return records
    try:
      saved = json.loads(path.read_text())
      if saved.get("task") != self.task:
        raise PipelineError(f"{path}: a pipeline of task {saved.get('task')!r}, not {self.task!r}; give another root=")
      for name, rec in saved["stages"].items():
        if name in records:
          records[name] = StageRecord(**rec)
    except (json.JSONDecodeError, KeyError, TypeError) as err:
      raise PipelineError(f"{path}: not a pipeline state file ({err}); move it away or give another root=") from None
    return records

  def _save(self) -> None:
    self.root.mkdir(parents=True, exist_ok=True)
    out = {"task": self.task, "stages": {n: dataclasses.asdict(r) for n, r in self.records.items()}}
    tmp = self.root / (STATE_FILE + ".tmp")
    tmp.write_text(json.dumps(out, indent=2))
    tmp.replace(self.root / STATE_FILE)

  # references ------------------------------------------------------------------------------------------------
  def resolve(self, text: str, stage: str) -> str:
    def artifact(match: re.Match) -> str:
      name = match.group(1)
      rec = self.records.get(name)
      if rec is None:
        raise PipelineError(f"stage {stage!r} names {{{name}}}, which is not a stage of this pipeline")
      if rec.state not in ("done", "shipped") or rec.artifact is None:
        raise PipelineError(f"stage {stage!r} needs stage {name!r}, which has no finished artifact yet")
      return rec.artifact

    return _REF.sub(artifact, text)

  # the run ---------------------------------------------------------------------------------------------------
  def run(self, max_minutes: float | None = None, log: Callable[[str], None] = print) -> bool:
    """Run or skip every stage in order; returns True when all are done (False: time ran out)."""
    deadline = None if max_minutes is None else time.time() + 60.0 * max_minutes
    for stage in self.cfg.stages:
      rec = self.records[stage.name]
      if stage.name in self.shipped:
        path = resolve_asset_path(stage.shipped)
        self._validate(stage, path, shipped=True)
        self.records[stage.name] = StageRecord(state="shipped", artifact=str(path))
        self._save()
        continue
      signature = self._signature(stage)
      fresh = rec.state == "shipped" or (rec.signature and rec.signature != signature)
      if fresh:  # it stood in for a shipped artifact, or its settings or inputs changed: it runs again
        if rec.state != "pending":
          log(f"stage {stage.name!r}: {'no longer shipped' if rec.state == 'shipped' else 'settings or inputs changed'}"
              "; it runs again")
        rec = self.records[stage.name] = StageRecord()
      if rec.state == "done" and rec.artifact:
        self._validate(stage, Path(rec.artifact))
        if not (isinstance(stage, TrainStage) and rec.iterations is not None
                and rec.iterations < self._max_iterations(stage)):
          continue  # done; a training stage asked for more iterations since then goes on below
      left = None if deadline is None else (deadline - time.time()) / 60.0
      if left is not None and left <= 0.0:
        log(f"time budget spent before stage {stage.name!r}; run again to continue")
        return False
      log(f"== stage {stage.name} ({type(stage).__name__})")
      start, finished = time.time(), False
      rec.signature = signature
      try:
        finished = self._run_stage(stage, rec, left, fresh=bool(fresh))
      finally:  # an interrupted stage keeps its minutes; its run folder is found again next time
        rec.minutes += (time.time() - start) / 60.0
        rec.state = "done" if finished else "running"
        self._save()
      if not finished:
        log(f"stage {stage.name!r} stopped with its time budget; run again to continue")
        return False
    return True

  def _signature(self, stage: Stage) -> str:
    settings: dict[str, Any] = {"kind": type(stage).__name__}
    inputs: dict[str, Any] = {}
    for f in dataclasses.fields(stage):
      if f.name in ("name", "shipped", "build"):
        continue
      value = getattr(stage, f.name)
      if f.name == "overrides":
        value = [o for o in value if not o.startswith("agent.max_iterations=")]
      settings[f.name] = value
      for text in (value if isinstance(value, (list, tuple)) else [value]):
        for ref in _REF.findall(text) if isinstance(text, str) else ():
          upstream = self.records.get(ref)
          inputs[ref] = None if upstream is None else (upstream.artifact, upstream.iterations)
    text = json.dumps({"settings": settings, "inputs": inputs}, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]

  def _run_stage(self, stage: Stage, rec: StageRecord, minutes: float | None, fresh: bool = False) -> bool:
    if isinstance(stage, DemosStage):
      return self._demos(stage, rec)
    if isinstance(stage, HandLibraryStage):
      return self._hand_library(stage, rec)
    if isinstance(stage, TrainStage):
      return self._train(stage, rec, minutes, fresh)
    if isinstance(stage, EvalStage):
      return self._eval(stage, rec)
    raise PipelineError(f"stage {stage.name!r}: unknown kind {type(stage).__name__}")

  def _fresh_folder(self, stage: Stage) -> Path:
    out = self.root / stage.name
    if out.exists():  # a recording or library that did not finish: made again from the start
      shutil.rmtree(out)
    return out

  def _demos(self, stage: DemosStage, rec: StageRecord) -> bool:
    from coordex.motion.collect import collect
    from coordex.motion.demo_cfg import make_demo_cfg

    demo = make_demo_cfg(stage.demo)
    if stage.num_worlds is not None:
      demo.num_worlds = stage.num_worlds
    if stage.leg_policy:
      demo.leg_policy = self.resolve(stage.leg_policy, stage.name)
    out = self._fresh_folder(stage)
    summary = collect(demo, stage.num, stage.seed, out, device=self.device or "cpu").summary()
    if summary["clips"] == 0:
      raise PipelineError(f"stage {stage.name!r}: none of {summary['attempts']} attempts succeeded; raise num")
    rec.artifact, rec.metric = str(out), f"{summary['clips']} of {summary['attempts']} attempts"
    return True

  def _hand_library(self, stage: HandLibraryStage, rec: StageRecord) -> bool:
    if stage.build is None:
      raise PipelineError(f"stage {stage.name!r} has no library builder (HandLibraryStage.build)")
    out = self._fresh_folder(stage)
    summary = stage.build(self.resolve(stage.source, stage.name), out, seed=stage.seed, synthetic=stage.synthetic,
                          fingers=stage.fingers, objects=stage.objects)
    rec.artifact, rec.metric = str(out), f"{summary['clips']} clips, {summary['seconds']:.0f} s"
    return True

  def _train(self, stage: TrainStage, rec: StageRecord, minutes: float | None, fresh: bool = False) -> bool:
    from coordex.train.runner import train

    overrides = [self.resolve(o, stage.name) for o in stage.overrides]
    cfg = self._make_task_cfg(stage.task, overrides)
    resume = None
    if rec.artifact and self._inside(Path(rec.artifact)):
      resume = Path(rec.artifact)
    elif not fresh:
      resume = self._existing_run(stage)
    if resume is not None:
      self._validate(stage, resume)
      rec.artifact, rec.iterations = str(resume), _iterations(resume)
      if rec.iterations >= cfg.agent.max_iterations:
        return True
    init = resolve_asset_path(self.resolve(stage.init, stage.name)) if stage.init and resume is None else None
    run = train(cfg, overrides, log_root=self.root / stage.name, resume=resume, max_minutes=minutes, init=init)
    rec.artifact = str(run)
    rec.iterations = _iterations(run)
    rec.metric = _train_metric(run)
    return rec.iterations >= cfg.agent.max_iterations

  def _inside(self, path: Path) -> bool:
    """Whether `path` lies in this pipeline's folder (a shipped artifact under assets/ never trains on)."""
    return path.is_dir() and path.resolve().is_relative_to(self.root.resolve())

  def _max_iterations(self, stage: TrainStage) -> int:
    return self._make_task_cfg(stage.task, [self.resolve(o, stage.name) for o in stage.overrides]).agent.max_iterations

  def _existing_run(self, stage: TrainStage) -> Path | None:
    """The newest run folder with a checkpoint under the stage's folder (one an interrupted invocation
    left before the state file named it), or None."""
    runs = [p.parent for p in (self.root / stage.name).glob("*/*/model_*.pt")]
    return max(runs, key=lambda p: p.name) if runs else None

  def _eval(self, stage: EvalStage, rec: StageRecord) -> bool:
    from coordex.train.checkpoint import latest_checkpoint, read_run_info
    from coordex.train.evaluate import evaluate

    run = Path(self.resolve(stage.checkpoint, stage.name))
    checkpoint = latest_checkpoint(run)
    info = read_run_info(checkpoint)
    cfg = self._make_task_cfg(info["task"], [*info["overrides"], *stage.overrides])
    result = evaluate(cfg, checkpoint, info, episodes=stage.episodes)
    out = self.root / stage.name
    out.mkdir(parents=True, exist_ok=True)
    (out / "eval.json").write_text(json.dumps({"checkpoint": str(checkpoint), **result.to_dict()}, indent=2))
    rec.artifact = str(out / "eval.json")
    success = "n/a" if result.success_rate is None else f"{result.success_rate:.3f}"
    rec.metric = f"success {success}, failure {result.failure_rate:.3f}, {result.episodes} episodes"
    return True

  # validation ------------------------------------------------------------------------------------------------
  def _validate(self, stage: Stage, path: Path, shipped: bool = False) -> None:
    what = f"stage {stage.name!r}'s {'shipped ' if shipped else ''}artifact {path}"
    if isinstance(stage, (DemosStage, HandLibraryStage)):
      from coordex.motion.clip import MotionFormatError
      from coordex.motion.library import motion_files

      try:
        motion_files(path)
      except MotionFormatError as err:
        raise PipelineError(f"{what}: {err}") from None
    elif isinstance(stage, TrainStage):
      from coordex.train.checkpoint import RUN_FILE, latest_checkpoint

      try:
        task = json.loads((path / RUN_FILE).read_text())["task"]
      except (OSError, json.JSONDecodeError, KeyError, TypeError):
        raise PipelineError(f"{what}: not a run folder (no readable {RUN_FILE})") from None
      if task != stage.task:
        raise PipelineError(f"{what}: a run of task {task!r}, but the stage trains {stage.task!r}")
      if (path / "prior").is_dir():  # a distillation: its product is the prior folder
        from coordex.priors.artifact import PriorArtifactError, load_prior

        try:
          load_prior(path / "prior")
        except PriorArtifactError as err:
          raise PipelineError(f"{what}: {err}") from None
      else:
        try:
          latest_checkpoint(path)
        except FileNotFoundError as err:
          raise PipelineError(f"{what}: {err}") from None
    elif isinstance(stage, EvalStage) and not path.is_file():
      raise PipelineError(f"{what}: missing")

  # report ----------------------------------------------------------------------------------------------------
  def table(self) -> list[dict[str, Any]]:
    unit = "GPU" if (self.device or "").startswith("cuda") else "wall"
    return [{"stage": s.name, "kind": type(s).__name__.removesuffix("Stage"), "state": self.records[s.name].state,
             "iterations": self.records[s.name].iterations, f"{unit}_minutes": round(self.records[s.name].minutes, 2),
             "metric": self.records[s.name].metric, "artifact": self.records[s.name].artifact} for s in self.cfg.stages]

  def format_table(self) -> str:
    rows = self.table()
    head = f"{'stage':<16} {'state':<8} {'iterations':>10} {'minutes':>8}  metric"
    lines = [head, "-" * len(head)]
    for r in rows:
      minutes = next(v for k, v in r.items() if k.endswith("_minutes"))
      its = "" if r["iterations"] is None else str(r["iterations"])
      lines.append(f"{r['stage']:<16} {r['state']:<8} {its:>10} {minutes:>8.2f}  {r['metric']}")
    return "\n".join(lines)


def _iterations(run: Path) -> int:
  """Iterations a run has done: its latest checkpoint's number + 1 (model_<k>.pt holds iterations 0..k)."""
  from coordex.train.checkpoint import latest_checkpoint

  try:
    return int(latest_checkpoint(run).stem.split("_")[1]) + 1
  except FileNotFoundError:
    return 0


def _train_metric(run: Path) -> str:
  from coordex.train.train_log import parse

  log = run / "train.log"
  rows = parse(log.read_text()) if log.is_file() else []
  if not rows:
    return ""
  last = rows[-1]
  parts = [f"{k.replace('_', ' ')} {last[k]:.3g}" for k in ("mean_reward", "mean_episode_length", "action_loss")
           if k in last]
  return ", ".join(parts)
