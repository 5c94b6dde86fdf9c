"""Evaluate a trained policy over many episodes: returns (and what each reward term gave), failure rate
and every logged metric.

Every ended episode is recorded on its own: its start step, return, length, outcome, and the values
the env's managers keep for the world's last ended episode (each metric as it logs it under
`Metrics/...`, the velocity command's tracking error among them; each reward term's sum; each
termination term). The results are means over the counted episodes. What a command's reset logs beside
its per-world metrics (e.g. WalkPickTurn's stage statistics, one value for all worlds) is a training
report entry, not a per-episode metric, and is not among them. A task's `profiles` are recorded
over every step of every running episode. A task that tracks reference motions (a `MotionCommand` named
`motion`) also gets each clip's episodes and completion rate (1 - its failure rate), by the clip an
episode tracked.
"""

from __future__ import annotations

import copy
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch

from coordex.envs.registry import TaskCfg
from coordex.envs.rl_env import ManagerBasedRlEnv
from coordex.envs.rsl_rl_wrapper import RslRlVecEnv
from coordex.managers.profile import ProfileRecorder
from coordex.mdp.motion_command import MotionCommand
from coordex.train.overrides import apply_overrides
from coordex.train.play import load_policy


class NoEpisodeEnded(RuntimeError):
  """The rollout ended (steps or time spent) before any episode did."""


@dataclass
class EvalResult:
  episodes: int
  """Episodes counted (failure, success or time-out): the first `requested` to start, or, after a stop that
  came first (`time_limited`), those that started before the earliest one still running."""
  failure_rate: float
  """Fraction of episodes ended by a failure termination (falls), not by the time limit or a success."""
  success_rate: float | None
  """Fraction of successful episodes: ended by a success termination, or, for a task without one, the
  mean of its per-episode `success` metric; None when the task defines neither."""
  mean_return: float
  mean_length_s: float
  metrics: dict[str, float] = field(default_factory=dict)
  """Per-episode means of the env's Metrics/ logs."""
  reward_terms: dict[str, float] = field(default_factory=dict)
  """Per-episode mean return of each reward term (weight x value x dt summed over the episode); they add
  up to mean_return."""
  terminations: dict[str, float] = field(default_factory=dict)
  """Share of the episodes that each termination term ended (several may end one episode)."""
  profiles: dict[str, dict] = field(default_factory=dict)
  """The task's binned profiles (coordex.managers.profile), by name."""
  clips: dict[str, dict] = field(default_factory=dict)
  """For a motion-tracking task, by clip file name: {"episodes": ended episodes that tracked it, "completion":
  the share of them not ended by a failure (None for a clip no episode tracked)}."""
  requested: int | None = None
  """The episodes asked for; fewer are counted when the time budget ran out first (`time_limited`)."""
  time_limited: bool = False
  """True when max_seconds passed before the first `requested` episodes to start had all ended; the result
  then counts those that started before the earliest one still running (all of which ended), not the
  first to end."""
  ended: int = 0
  """Episodes that ended in the rollout, counted or not."""
  steps: int = 0
  """Env steps run (each over all worlds)."""
  max_episode_steps: int = 0
  """The task's episode limit in steps: no episode runs longer."""

  def to_dict(self) -> dict:
    return asdict(self)


def evaluate(cfg: TaskCfg, checkpoint: Path | None, info: dict | None, episodes: int,
             max_steps: int | None = None, progress_every_s: float | None = None,
             max_seconds: float | None = None) -> EvalResult:
  """Run the policy deterministically until the first `episodes` episodes to start (by start step, then
  world) have all ended, and count those: a set fixed by when its episodes started, whatever their
  outcome. Counting the first to end instead would weigh the short ones (falls, drops) more, since the
  worlds run side by side. It costs at most one episode length of steps past the last start.

  A stop before then, by max_seconds (`time_limited`) or max_steps, counts the episodes that started
  before the earliest one still running, every one of which has ended: at least those that started one
  episode length (`max_episode_steps`) before the stop. A stop while a world still runs its first
  episode counts none and is an error. The profiles hold every step run, those of the
  unfinished episodes too. Give a budget the count fits in; the flag says when it did not. With
  progress_every_s, a line on stderr says how many have ended, at most that often.

  Without a checkpoint every action is zero: the home pose for joint-position actions, the prior
  mean for a frozen-prior latent action (what a prior does on its own). The task's `eval_overrides`
  are applied first."""
  if cfg.eval_overrides:
    cfg = apply_overrides(copy.deepcopy(cfg), list(cfg.eval_overrides))
  env = ManagerBasedRlEnv(cfg)
  if checkpoint is None:
    vec_env = RslRlVecEnv(env)
    zeros = torch.zeros(env.num_envs, env.action_manager.action_dim, device=env.device)

    def policy(obs):
      return zeros
  else:
    vec_env, policy = load_policy(env, cfg, checkpoint, info)
  max_steps = max_steps or 10 * env.max_episode_length * max(1, episodes // env.num_envs + 1)
  running = torch.zeros(env.num_envs, device=env.device)
  ended: list[dict[str, torch.Tensor]] = []  # per step, the episodes that ended in it, one row each
  n_ended, n_started = 0, env.num_envs  # every world starts an episode in step 0
  current_start = torch.zeros(env.num_envs, dtype=torch.long, device=env.device)
  last_start = 0 if n_started >= episodes else None
  """Once `episodes` episodes have started: the step in which the last of the first `episodes` started."""
  profiles = ProfileRecorder(cfg.profiles, env)
  motion = env.command_manager.terms.get("motion")
  if not isinstance(motion, MotionCommand):
    motion = None
  obs = vec_env.get_observations()
  started = last_report = time.monotonic()
  time_limited = complete = False
  with torch.inference_mode():
    for step in range(max_steps):
      if max_seconds is not None and time.monotonic() - started >= max_seconds:
        time_limited = True
        break
      if progress_every_s is not None and time.monotonic() - last_report >= progress_every_s:
        last_report = time.monotonic()
        waiting = "" if last_start is None else f", the last of the first {episodes} to start began in step {last_start}"
        print(f"evaluating: {n_ended} episodes ended after {step} steps ({last_report - started:.0f} s){waiting}",
              file=sys.stderr, flush=True)
      tracked = motion.clip.clone() if motion is not None else None  # a finished world resamples in the step
      obs, reward, dones, extras = vec_env.step(policy(obs))
      running += reward
      if profiles.terms:  # the state of finished worlds is already the next episode's
        profiles.record(~dones.bool())
      done = dones.nonzero(as_tuple=False).squeeze(-1)
      if done.numel() == 0:
        continue
      succeeded = (env.termination_manager.successes & dones.bool())[done]
      row = {
        "world": done,
        "start": current_start[done].clone(),  # the step in which the episode's first action was taken
        "length_s": (step + 1 - current_start[done]).float() * env.step_dt,
        "return": running[done].clone(),
        "success": succeeded,
        "failure": ~extras["time_outs"][done] & ~succeeded,
        "metrics": torch.cat([env.metrics_manager.ended[done],
                              *(v[done, None] for v in env.command_manager.ended_metrics().values())], dim=1),
        "rewards": env.reward_manager.ended[done],
        "terminations": torch.stack([env.termination_manager.term_values[t.name][done]
                                     for t in env.termination_manager.terms], dim=1).float()
                        if env.termination_manager.terms else reward.new_zeros(done.numel(), 0),
      }
      if motion is not None:
        row["clip"] = tracked[done]
      ended.append(row)
      running[done] = 0.0
      current_start[done] = step + 1
      n_ended += done.numel()
      n_started += done.numel()
      if last_start is None and n_started >= episodes:
        last_start = step + 1
      if last_start is not None and not bool((current_start <= last_start).any()):
        complete = True  # the first `episodes` to start have all ended
        break
  steps = step + (not time_limited)
  if n_ended == 0 and time_limited:
    raise NoEpisodeEnded(f"no episode ended within the time budget of {max_seconds / 60:.2f} min ({step} steps); "
                         "raise max_minutes")
  if n_ended == 0:
    raise NoEpisodeEnded(f"no episode ended within {max_steps} steps; raise max_steps or lower episode_length_s")
  rows = {k: torch.cat([r[k] for r in ended]) for k in ended[0]}
  if complete:
    # The first `episodes` to start, by start step and then world: chosen by when they started, not by how
    # soon they ended, which would weigh the short ones (falls, drops) more.
    order = torch.argsort(rows["start"] * env.num_envs + rows["world"])[:episodes]
    rows = {k: v[order] for k, v in rows.items()}
  else:
    # Stopped first: the episodes that started before the earliest one still running, every one of which
    # has ended (at least those that started one episode length before the stop).
    counted = rows["start"] < int(current_start.min())
    if not bool(counted.any()) and not time_limited:
      raise NoEpisodeEnded(f"in the rollout's {max_steps} steps no episode ended that started before every world's "
                           f"running one ({n_ended} ended); raise max_steps")
    if not bool(counted.any()):
      raise NoEpisodeEnded(
        f"the time budget of {max_seconds / 60:.2f} min ran out after {steps} steps, while a world still ran its "
        f"first episode (they last up to {int(env.max_episode_length)} steps), so no episode counts without "
        f"favouring the short ones ({n_ended} had ended); raise max_minutes")
    rows = {k: v[counted] for k, v in rows.items()}
  n = int(rows["start"].numel())
  metric_names = [t.name for t in env.metrics_manager.terms] + list(env.command_manager.ended_metrics())
  metrics = dict(zip(metric_names, rows["metrics"].mean(dim=0).tolist()))
  if any(t.cfg.success for t in env.termination_manager.terms):
    success_rate = float(rows["success"].float().mean())
  else:
    success_rate = metrics.get("success")
  return EvalResult(
    episodes=n, failure_rate=float(rows["failure"].float().mean()), success_rate=success_rate,
    mean_return=float(rows["return"].mean()), mean_length_s=float(rows["length_s"].mean()), metrics=metrics,
    reward_terms=dict(zip([t.name for t in env.reward_manager.terms], rows["rewards"].mean(dim=0).tolist())),
    terminations=dict(zip([t.name for t in env.termination_manager.terms],
                          rows["terminations"].mean(dim=0).tolist())),
    profiles=profiles.results(),
    clips={} if motion is None else _clip_completion(motion, rows["clip"], rows["failure"]),
    requested=episodes, time_limited=time_limited, ended=n_ended, steps=steps,
    max_episode_steps=int(env.max_episode_length),
  )


def _clip_completion(motion: MotionCommand, clips: torch.Tensor, failures: torch.Tensor) -> dict[str, dict]:
  """Per clip file: the counted episodes that tracked it and the share of them not ended by a failure."""
  num_clips = motion.library.num_clips
  episodes = torch.bincount(clips, minlength=num_clips).tolist()
  failed = torch.bincount(clips, weights=failures.float(), minlength=num_clips).tolist()
  return {path.name: {"episodes": n, "completion": None if n == 0 else 1.0 - f / n}
          for path, n, f in zip(motion.library.files, episodes, failed)}
