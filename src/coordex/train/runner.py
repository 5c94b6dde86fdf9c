"""Train a registered task with rsl-rl's OnPolicyRunner: logs, checkpoints, resume, ONNX export."""

from __future__ import annotations

import contextlib
import datetime
import os
import random
import shutil
import signal
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner

from coordex.envs.registry import TaskCfg
from coordex.envs.rl_env import ManagerBasedRlEnv
from coordex.envs.rsl_rl_wrapper import RslRlVecEnv
from coordex.train.checkpoint import (
  check_compatible,
  latest_checkpoint,
  read_run_info,
  require_training_state,
  write_run_files,
)
from coordex.policies.bounded_gaussian import reparametrized_std
from coordex.train.agent_cfg import DistillationRunnerCfg
from coordex.train.compact import CheckpointError, read_checkpoint
from coordex.train.train_log import INVOCATION_MARK
from coordex.train.distributed import rank_info


def seed_everything(seed: int) -> None:
  random.seed(seed)
  np.random.seed(seed)
  torch.manual_seed(seed)


class IncompatibleInit(ValueError):
  """The init= checkpoint does not fit the run's actor and critic, or the teacher does not fit the env."""


class Terminated(KeyboardInterrupt):
  """SIGTERM arrived (kill, a job scheduler, a container stop): handled like Ctrl-C, with a checkpoint."""


def _raise_terminated(signum, frame) -> None:
  signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a second SIGTERM ends the process at once
  raise Terminated


class TimeBudgetReached(Exception):
  """Raised after the iteration during which a run's wall-clock budget ran out."""


class CoordexRunner(OnPolicyRunner):
  """OnPolicyRunner that prints one progress line per iteration (the full report goes to train.log)
  and can stop cleanly once a wall-clock budget is spent."""

  def __init__(
    self, env: RslRlVecEnv, train_cfg: dict, log_dir: str | None, device: str, max_seconds: float | None = None
  ):
    super().__init__(env, train_cfg, log_dir=log_dir, device=device)
    self._full_log = Path(log_dir) / "train.log" if log_dir else None
    self._deadline = time.time() + max_seconds if max_seconds is not None else None
    rsl_log = self.logger.log

    def log(**kwargs):
      if self._full_log is None:
        rsl_log(**kwargs)
      else:
        with open(self._full_log, "a") as sink, contextlib.redirect_stdout(sink):
          if kwargs["it"] == kwargs["start_it"]:  # where a resumed run's reports begin (coordex.train.train_log)
            print(f"{INVOCATION_MARK} {kwargs['it']}")
          rsl_log(**kwargs)
          print(f"{'Learning rate:':>40} {kwargs['learning_rate']:.4g}")  # rsl-rl sends it to tensorboard only
        self._print_progress(kwargs["it"], kwargs["start_it"], kwargs["total_it"])
      if self._time_is_up():
        raise TimeBudgetReached

    self.logger.log = log

  def load(self, path: str, load_cfg: dict | None = None, strict: bool = True, map_location: str | None = None) -> dict:
    """rsl-rl's load, reading compact checkpoints too and refusing unreadable files with their path."""
    saved = read_checkpoint(path, map_location or str(self.device))
    wants_optimizer = (load_cfg is None or load_cfg.get("optimizer", False)) and "optimizer_state_dict" in saved
    if wants_optimizer and reparametrized_std(saved.get("actor_state_dict", {}), self.alg.get_policy()):
      raise CheckpointError(
        f"{path}: its actor's std was trained unbounded and this run bounds it (agent.max_noise_std), so its "
        f"optimizer state does not fit: continue with init={Path(path).parent} (fresh optimizer), or resume with "
        f"agent.max_noise_std=None")
    try:
      resumed = self.alg.load(saved, load_cfg, strict)
    except (KeyError, RuntimeError) as err:
      # The checkpoint's own tensors against the models this env builds (a file copied into the wrong run).
      detail = str(err).strip().splitlines()
      raise CheckpointError(f"{path}: does not fit the models of this env ({detail[-1].strip() if detail else err})") from None
    if resumed:
      self.current_learning_iteration = saved["iter"]
    return saved.get("infos")

  def save(self, path: str, infos: dict | None = None) -> None:
    """rsl-rl's save, written atomically: a kill mid-write leaves the previous checkpoints and no half file.
    Its infos hold the event terms' state (a curriculum's progress), which a resumed run restores."""
    saved = self.alg.save()
    saved["iter"] = self.current_learning_iteration
    saved["infos"] = {**(infos or {}), "events": self.env.env.event_manager.state_dict()}
    tmp = f"{path}.tmp"
    torch.save(saved, tmp)
    os.replace(tmp, path)
    self.logger.save_model(path, self.current_learning_iteration)

  def _time_is_up(self) -> bool:
    if self._deadline is None:
      return False
    up = torch.tensor([time.time() > self._deadline], device=self.device)
    if self.is_distributed:  # every rank must stop after the same iteration, so rank 0 decides
      torch.distributed.broadcast(up, src=0)
    return bool(up.item())

  def _print_progress(self, it: int, start_it: int, total_it: int) -> None:
    lg = self.logger
    done = it + 1 - start_it
    steps = self.cfg["num_steps_per_env"] * self.env.num_envs * self.gpu_world_size * done
    rate = steps / max(lg.tot_time, 1e-9)
    eta = lg.tot_time / done * (total_it - it - 1)
    reward = f"{statistics.mean(lg.rewbuffer):9.2f}" if lg.rewbuffer else "      n/a"
    length = f"{statistics.mean(lg.lenbuffer):7.1f}" if lg.lenbuffer else "    n/a"
    print(
      f"it {it + 1:>5}/{total_it}  steps/s {rate:>9.0f}  mean reward {reward}  ep len {length}  "
      f"ETA {datetime.timedelta(seconds=int(eta))}",
      flush=True,
    )


def _save_for_resume(runner: CoordexRunner, run_dir: Path, ranks, reason: str) -> None:
  """Checkpoint the iteration just finished (rank 0 only) and say how to continue."""
  if ranks.is_main:
    path = run_dir / f"model_{runner.current_learning_iteration}.pt"
    runner.save(str(path))
    print(f"{reason}: saved {path}; continue with resume={run_dir}", flush=True)


def _checked_init(init: Path, obs_dims: dict[str, int], action_dim: int) -> tuple[Path, dict]:
  """The checkpoint init= names and its run info, refused unless its sizes are this env's."""
  checkpoint = latest_checkpoint(init)
  info = read_run_info(checkpoint)
  if info["action_dim"] != action_dim or info["obs_dims"] != obs_dims:
    raise IncompatibleInit(
      f"init={init}: its sizes (obs {info['obs_dims']}, actions {info['action_dim']}) differ from this env's "
      f"(obs {obs_dims}, actions {action_dim}); initialize from a run with the same observation and action sizes"
    )
  return checkpoint, info


@contextlib.contextmanager
def _removed_if_setup_fails(run_dir: Path | None):
  """A new run folder is removed again when the run cannot start (weights that do not load, a teacher
  that does not fit), so no empty run is left for a later resume= or coordex-eval to pick up."""
  made = None  # the outermost folder this run will create (the experiment folder on a first run)
  if run_dir is not None and not run_dir.exists():
    made = run_dir
    while not made.parent.exists():
      made = made.parent
  try:
    yield
  except BaseException:
    if made is not None and run_dir.exists():
      shutil.rmtree(run_dir)
      # The folders made above it go too, but only while empty: another run may have started there.
      for parent in run_dir.parents:
        if parent == made.parent:
          break
        try:
          parent.rmdir()
        except OSError:
          break
    raise


def _init_weights(runner: CoordexRunner, init: Path, checkpoint: Path, info: dict, learning_rate: float | None) -> None:
  saved = read_checkpoint(checkpoint, runner.device)
  critic = "critic_state_dict" in saved  # a finished stage may ship its actor alone
  try:
    runner.alg.load(saved, load_cfg={"actor": True, "critic": critic}, strict=True)
  except (KeyError, RuntimeError) as err:
    raise IncompatibleInit(f"init={init}: {checkpoint} does not fit this run's actor and critic ({err})") from None
  loaded = "actor and critic" if critic else "actor (the checkpoint holds no critic: it starts fresh)"
  lr = ""
  if learning_rate is not None and runner.alg.schedule == "adaptive" and runner.alg.desired_kl is not None:
    runner.alg.learning_rate = learning_rate
    for group in runner.alg.optimizer.param_groups:
      group["lr"] = learning_rate
    lr = f", the adaptive learning rate at {learning_rate:g} (agent.init_learning_rate)"
  print(f"initialized {loaded} from {checkpoint} ({info['task']}); optimizer and iterations start fresh{lr}")


def _load_teacher(runner: CoordexRunner, agent: DistillationRunnerCfg, obs_dims: dict[str, int], action_dim: int) -> None:
  """Load the frozen teacher, checked by what it reads and writes: its actor's input size (from its run
  file and from the checkpoint's first layer) against this env's teacher groups, and its action size."""
  checkpoint = agent.teacher_checkpoint()
  info = read_run_info(checkpoint)
  missing = [g for g in agent.teacher_obs_groups if g not in obs_dims]
  if missing:
    raise IncompatibleInit(f"agent.teacher_obs_groups {missing} are not observation groups of this env {sorted(obs_dims)}")
  want = sum(obs_dims[g] for g in agent.teacher_obs_groups)
  saved = read_checkpoint(checkpoint, runner.device)
  first = saved["actor_state_dict"].get("mlp.0.weight")
  reads = None if first is None else int(first.shape[1])
  writes = info.get("action_dim")
  if reads != want or writes != action_dim:
    raise IncompatibleInit(
      f"agent.teacher={agent.teacher}: its actor reads {reads} observations and writes {writes} actions "
      f"({info['task']}), this env gives {want} from {list(agent.teacher_obs_groups)} and takes {action_dim}"
    )
  try:
    runner.alg.load(saved, load_cfg={"teacher": True}, strict=True)
  except (KeyError, RuntimeError) as err:
    raise IncompatibleInit(f"agent.teacher={agent.teacher}: {checkpoint} does not fit agent.teacher_model ({err})") from None
  print(f"teacher: {checkpoint} ({info['task']}), frozen", flush=True)


def _write_prior(env: ManagerBasedRlEnv, cfg: TaskCfg, runner: CoordexRunner, run_dir: Path) -> None:
  from coordex.train.prior_export import write_prior

  # <experiment>/<run>, not the machine's path: the folder is shipped with the prior.
  source = {"task": cfg.task_name, "run": f"{run_dir.parent.name}/{run_dir.name}",
            "iteration": runner.current_learning_iteration, "teacher": cfg.agent.teacher}
  out = write_prior(env, cfg.agent, runner.alg.get_policy(), run_dir / "prior", source)
  print(f"prior: {out} (prior and decoder, frozen; load with coordex.priors.artifact.load_prior)", flush=True)


def _main_thread() -> bool:
  import threading

  return threading.current_thread() is threading.main_thread()


def make_run_dir(cfg: TaskCfg, log_root: Path) -> Path:
  name = cfg.agent.experiment_name or cfg.task_name
  stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")
  suffix = f"_{cfg.agent.run_name}" if cfg.agent.run_name else ""
  return log_root / name / f"{stamp}{suffix}"



def train(
  cfg: TaskCfg,
  overrides: list[str],
  log_root: Path = Path("logs"),
  resume: Path | None = None,
  export_onnx: bool = True,
  max_minutes: float | None = None,
  init: Path | None = None,
) -> Path:
  """Train until cfg.agent.max_iterations (counting a resumed run's earlier iterations), or until
  max_minutes of wall clock have passed, saving a checkpoint to resume from. Returns the run folder.

  `init` starts a new run from another run's actor and critic weights (with their normalizers), for
  example a related task's policy with the same observation and action sizes; the optimizer and the
  iteration count start fresh."""
  distilling = isinstance(cfg.agent, DistillationRunnerCfg)
  if init is not None and distilling:
    raise IncompatibleInit("init= starts a PPO run from weights; a distillation run starts from its agent.teacher")
  seed_everything(cfg.seed)
  env = ManagerBasedRlEnv(cfg)
  print(env.describe(), flush=True)
  vec_env = RslRlVecEnv(env)
  obs_dims = env.observation_manager.group_dims
  checkpoint = None
  # init='s sizes are checked before any file is written
  init_from = _checked_init(init, obs_dims, vec_env.num_actions) if init is not None else None
  started_from = None if init_from is None else {"checkpoint": str(init_from[0]), "task": init_from[1]["task"]}
  if resume is not None:
    checkpoint = latest_checkpoint(resume)
    run_info = read_run_info(checkpoint)
    check_compatible(run_info, obs_dims, vec_env.num_actions, cfg.task_name)
    run_dir = checkpoint.parent
    started_from = run_info.get("init")  # a resumed run keeps the weights it was started from on record
  else:
    run_dir = make_run_dir(cfg, log_root)
  ranks = rank_info()
  with _removed_if_setup_fails(run_dir if checkpoint is None and ranks.is_main else None):
    if ranks.is_main:  # under torchrun only rank 0 writes; the others train silently
      write_run_files(run_dir, cfg.task_name, overrides, cfg, obs_dims, vec_env.num_actions, init=started_from)
    log_dir = str(run_dir) if ranks.is_main else None
    max_seconds = 60.0 * max_minutes if max_minutes is not None else None
    runner = CoordexRunner(vec_env, cfg.agent.to_rsl_rl(), log_dir=log_dir, device=str(env.device),
                           max_seconds=max_seconds)
    if checkpoint is not None:
      require_training_state(checkpoint)
      infos = runner.load(str(checkpoint), map_location=str(env.device)) or {}
      for note in env.event_manager.load_state_dict(infos.get("events", {})):
        print(note, flush=True)
      if infos.get("events"):
        env.reset()  # the first episodes start from the restored state too (e.g. the curriculum's window)
      # A checkpoint saved as iteration k holds the policy after iterations 0..k: continue with k + 1.
      runner.current_learning_iteration += 1
      print(f"resumed from {checkpoint}: {runner.current_learning_iteration} iterations done", flush=True)
    if init_from is not None:
      _init_weights(runner, init, *init_from, learning_rate=cfg.agent.init_learning_rate)
    if distilling and checkpoint is None:  # a resumed distillation run has its teacher in the checkpoint
      _load_teacher(runner, cfg.agent, obs_dims, vec_env.num_actions)
  first_it = runner.current_learning_iteration
  remaining = cfg.agent.max_iterations - first_it
  start = time.time()
  previous = signal.signal(signal.SIGTERM, _raise_terminated) if _main_thread() else None
  try:
    if distilling and not runner.alg.teacher_loaded:
      raise IncompatibleInit("the distillation run has no teacher loaded; give agent.teacher")
    if remaining > 0:
      runner.learn(num_learning_iterations=remaining, init_at_random_ep_len=checkpoint is None)
    else:
      print(f"nothing to do: already at iteration {runner.current_learning_iteration} of {cfg.agent.max_iterations}")
  except TimeBudgetReached:
    _save_for_resume(runner, run_dir, ranks, f"time budget of {max_minutes} min spent")
  except KeyboardInterrupt as err:  # Ctrl-C, or SIGTERM (Terminated)
    _save_for_resume(runner, run_dir, ranks, "\nterminated (SIGTERM)" if isinstance(err, Terminated) else "\ninterrupted")
    if distilling and ranks.is_main:  # a stopped distillation's student is a usable prior (it says its iteration)
      _write_prior(env, cfg, runner, run_dir)
    raise
  finally:
    if previous is not None:
      signal.signal(signal.SIGTERM, previous)
  done = runner.current_learning_iteration + 1 - first_it if remaining > 0 else 0
  print(f"trained {done} iterations in {time.time() - start:.0f} s; run folder {run_dir}", flush=True)
  if distilling and ranks.is_main:
    _write_prior(env, cfg, runner, run_dir)
  if export_onnx and ranks.is_main and not distilling:  # a student is exported as its prior artifact
    from coordex.train.export import export_policy_onnx

    export_policy_onnx(env, cfg.task_name, runner.alg.get_policy(), run_dir / "exported" / "policy.onnx")
  return run_dir
