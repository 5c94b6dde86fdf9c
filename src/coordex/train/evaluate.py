"""Evaluate a trained policy over many episodes: returns (and what each reward term gave), failure rate
and every logged metric.

Metrics come from what the env logs as episodes end (`Metrics/...`, e.g. the velocity command's
tracking error; `Episode_Termination/...`, the share of episodes each termination ended): each is
the mean over the episodes that ended in a step, so it is weighted by their count here to give a
per-episode mean. A task's `profiles` are recorded over every step of every running episode. A task
that tracks reference motions (a `MotionCommand` named `motion`) also gets each clip's episodes and
completion rate (1 - its failure rate), by the clip an episode tracked.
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
  """Episodes that ended (failure or time-out)."""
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
  """The episodes asked for; fewer ended when the time budget ran out first (`time_limited`)."""
  time_limited: bool = False
  """True when max_seconds passed before `requested` episodes had ended: the result covers those that had."""
  steps: int = 0
  """Env steps run (each over all worlds)."""
  max_episode_steps: int = 0
  """The task's episode limit in steps: a time-limited result of fewer steps holds only early endings."""

  def to_dict(self) -> dict:
    return asdict(self)


def evaluate(cfg: TaskCfg, checkpoint: Path | None, info: dict | None, episodes: int,
             max_steps: int | None = None, progress_every_s: float | None = None,
             max_seconds: float | None = None) -> EvalResult:
  """Run the policy deterministically until `episodes` episodes have ended (or max_steps env steps, or
  max_seconds of wall clock from the first step). With progress_every_s, a line on stderr says how many
  have ended, at most that often.

  A stop by max_seconds (`time_limited`) covers the episodes that had ended by then: the first to end, so
  short ones (falls, drops) weigh more than over the full count, and a stop within the first episode
  length (`steps` < `max_episode_steps`) holds only episodes that ended early. The profiles hold every
  step run, those of the unfinished episodes too. Give a budget the count fits in; the flag says when it
  did not.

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
  returns, lengths, failures, successes = [], [], 0, 0
  weighted: dict[str, float] = {}
  profiles = ProfileRecorder(cfg.profiles, env)
  motion = env.command_manager.terms.get("motion")
  if not isinstance(motion, MotionCommand):
    motion = None
  else:
    clip_episodes = torch.zeros(motion.library.num_clips, device=env.device)
    clip_failures = torch.zeros_like(clip_episodes)
  obs = vec_env.get_observations()
  started = last_report = time.monotonic()
  time_limited = False
  with torch.inference_mode():
    for step in range(max_steps):
      if max_seconds is not None and time.monotonic() - started >= max_seconds:
        time_limited = True
        break
      if progress_every_s is not None and time.monotonic() - last_report >= progress_every_s:
        last_report = time.monotonic()
        print(f"evaluating: {len(returns)}/{episodes} episodes ended after {step} steps "
              f"({last_report - started:.0f} s)", file=sys.stderr, flush=True)
      lengths_before = env.episode_length_buf.clone()
      tracked = motion.clip.clone() if motion is not None else None  # a finished world resamples in the step
      obs, reward, dones, extras = vec_env.step(policy(obs))
      succeeded = env.termination_manager.successes & dones.bool()
      terminated = dones.bool() & ~extras["time_outs"] & ~succeeded
      running += reward
      if profiles.terms:  # the state of finished worlds is already the next episode's
        profiles.record(~dones.bool())
      done = dones.nonzero(as_tuple=False).squeeze(-1)
      if done.numel() == 0:
        continue
      count = done.numel()
      failures += int(terminated[done].sum())
      if motion is not None:
        clip_episodes.index_add_(0, tracked[done], torch.ones(count, device=env.device))
        clip_failures.index_add_(0, tracked[done], terminated[done].float())
      successes += int(succeeded[done].sum())
      returns += running[done].tolist()
      lengths += ((lengths_before[done] + 1).float() * env.step_dt).tolist()
      running[done] = 0.0
      for key, value in extras["log"].items():
        if key.startswith(("Metrics/", "Episode_Termination/", "Episode_Reward/")):
          weighted[key] = weighted.get(key, 0.0) + float(value) * count
      if len(returns) >= episodes:
        break
  n = len(returns)
  if n == 0 and time_limited:
    raise NoEpisodeEnded(f"no episode ended within the time budget of {max_seconds / 60:.2f} min ({step} steps); "
                         "raise max_minutes")
  if n == 0:
    raise NoEpisodeEnded(f"no episode ended within {max_steps} steps; raise max_steps or lower episode_length_s")
  metrics = {k.removeprefix("Metrics/"): total / n for k, total in weighted.items() if k.startswith("Metrics/")}
  if any(t.cfg.success for t in env.termination_manager.terms):
    success_rate = successes / n
  else:
    success_rate = metrics.get("success")
  return EvalResult(
    episodes=n, failure_rate=failures / n, success_rate=success_rate, mean_return=sum(returns) / n,
    mean_length_s=sum(lengths) / n, metrics=metrics,
    # Episode_Reward/ logs each term's episode sum per second of the episode limit
    reward_terms={k.removeprefix("Episode_Reward/"): total / n * env.max_episode_length_s
                  for k, total in weighted.items() if k.startswith("Episode_Reward/")},
    terminations={k.removeprefix("Episode_Termination/"): total / n for k, total in weighted.items()
                  if k.startswith("Episode_Termination/")},
    profiles=profiles.results(),
    clips={} if motion is None else _clip_completion(motion, clip_episodes, clip_failures),
    requested=episodes, time_limited=time_limited, steps=step + (not time_limited),
    max_episode_steps=int(env.max_episode_length),
  )


def _clip_completion(motion: MotionCommand, episodes: torch.Tensor, failures: torch.Tensor) -> dict[str, dict]:
  out = {}
  for k, path in enumerate(motion.library.files):
    n = int(episodes[k])
    out[path.name] = {"episodes": n, "completion": None if n == 0 else 1.0 - float(failures[k]) / n}
  return out
