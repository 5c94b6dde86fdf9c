"""coordex-bench task=NAME [num_envs=8,1024,...] [steps=200] [warmup=20] [json=out.json] [key=value ...]
coordex-bench policy=RUN_OR_CHECKPOINT [num_envs=...] [...]

Env steps/s of the full environment (actions, physics, managers, resets, observations; zero
actions, or a trained policy's with policy= and its inference time left out) against the physics
inside it (the time its captured control-step graph took within those same env steps), both counted in control steps x worlds per second; their ratio is the
share of the env step that is physics, the rest being the framework's overhead. The graph replayed
alone afterwards, from wherever the worlds ended up, is printed too ("physics alone").
key=value sets any config key of the task (`coordex-train task=NAME --show-config` lists them all).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time

from coordex.cli.args import (
  build_task_cfg, count_list, entry_point, load_run_task, output_file, positive_int, split_args, user_errors,
)

USAGE = __doc__


def _sync(env) -> None:
  import torch
  import warp as wp

  if env.device.type == "cuda":
    torch.cuda.synchronize(env.device)
  wp.synchronize()


class _PhysicsClock:
  """Time spent in `sim.step` while the env runs: the physics share of each env step, measured on
  the very states the env visits (standing, falling, freshly reset), not on a replay of its own."""

  def __init__(self, env):
    self._sim = env.sim
    self._step = env.sim.step
    self._cuda = env.device.type == "cuda"
    self._seconds = 0.0
    self._events = []
    env.sim.step = self

  def __call__(self) -> None:
    if self._cuda:
      import torch

      start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
      start.record()
      self._step()
      end.record()
      self._events.append((start, end))
    else:  # Warp's cpu kernels run in the calling thread: the wall clock is the physics time
      start = time.perf_counter()
      self._step()
      self._seconds += time.perf_counter() - start

  def stop(self) -> float:
    """Put sim.step back; the physics seconds timed (read after a sync)."""
    self._sim.step = self._step
    return self._seconds + sum(start.elapsed_time(end) for start, end in self._events) / 1e3


def _time_policy_steps(env, next_action, steps: int) -> float:
  """Seconds spent in env.step alone while a policy acts: each step is timed between syncs, so the
  policy's inference (between the steps) is left out."""
  total = 0.0
  for _ in range(steps):
    action = next_action()
    _sync(env)
    start = time.perf_counter()
    env.step(action)
    _sync(env)
    total += time.perf_counter() - start
  return total


def measure(cfg, steps: int, warmup: int, checkpoint=None, info=None) -> dict:
  import torch

  from coordex.envs.rl_env import ManagerBasedRlEnv

  env = ManagerBasedRlEnv(cfg)
  if checkpoint is None:
    zeros = torch.zeros(env.num_envs, env.action_manager.action_dim, device=env.device)
    next_action = lambda: zeros  # noqa: E731
  else:
    from coordex.train.play import load_policy

    vec_env, policy = load_policy(env, cfg, checkpoint, info)
    next_action = lambda: policy(vec_env.get_observations())  # noqa: E731
    # As in training: spread the episodes' ages, so that time-outs do not all fall on one step.
    env.episode_length_buf.random_(0, env.max_episode_length)
  with torch.inference_mode():
    for _ in range(warmup):
      env.step(next_action())
    _sync(env)
    clock = _PhysicsClock(env)
    if checkpoint is not None:
      env_time = _time_policy_steps(env, next_action, steps)
    else:  # zero actions: no per-step sync of the bench's own, the env's launches run ahead
      start = time.perf_counter()
      for _ in range(steps):
        env.step(zeros)
      _sync(env)
      env_time = time.perf_counter() - start
  physics_in_env = clock.stop()
  # The graph replayed back to back, from wherever the worlds ended up (mostly lying down).
  for _ in range(warmup):
    env.sim.step()
  _sync(env)
  start = time.perf_counter()
  for _ in range(steps):
    env.sim.step()
  _sync(env)
  physics_time = time.perf_counter() - start
  n = env.num_envs
  return {
    "num_envs": n,
    "actions": "zero" if checkpoint is None else f"policy {checkpoint}",
    "env_steps_per_s": n * steps / env_time,
    "physics_steps_per_s": n * steps / physics_in_env,
    "physics_alone_steps_per_s": n * steps / physics_time,
    "ms_per_env_step": 1e3 * env_time / steps,
    "ms_physics_per_env_step": 1e3 * physics_in_env / steps,
    "ratio": physics_in_env / env_time,
    "sim_faults": env.sim_faults,
    "managers_captured": env.managers_captured,
    "resets": dict(env.reset_counts),
  }


def _cpu_name() -> str:
  try:
    with open("/proc/cpuinfo") as f:
      model = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), "cpu")
  except OSError:
    model = platform.processor() or "cpu"
  return f"{model}, {os.cpu_count()} cores"


def _commit() -> str:
  try:
    out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
  except OSError:
    out = ""
  return out or "unknown (not a git checkout)"


@entry_point
def main(argv: list[str] | None = None) -> None:
  argv = sys.argv[1:] if argv is None else argv
  if not argv or argv[0] in ("-h", "--help"):
    print(USAGE)
    return
  opts, overrides = split_args(
    argv, {"task": None, "policy": None, "num_envs": "8", "steps": "200", "warmup": "20", "json": None}, usage=USAGE
  )
  json_out = output_file("json", opts["json"], (".json",)) if opts["json"] else None
  checkpoint, info = None, None
  if opts["policy"]:
    checkpoint, info, opts["task"], overrides = load_run_task("policy", opts["policy"], opts["task"], overrides)
  counts = count_list("num_envs", opts["num_envs"])
  steps, warmup = positive_int("steps", opts["steps"]), positive_int("warmup", opts["warmup"])
  cfgs = [build_task_cfg(opts["task"], overrides + [f"scene.num_envs={n}"]) for n in counts]
  with user_errors():
    rows = [measure(cfg, steps, warmup, checkpoint, info) for cfg in cfgs]
  cfg = cfgs[-1]
  import torch

  device = cfg.device
  card = torch.cuda.get_device_name(torch.device(device)) if device.startswith("cuda") else _cpu_name()
  s = cfg.sim
  header = (
    f"task {opts['task']}  device {device} ({card})  commit {_commit()}  actions {rows[0]['actions']}\n"
    f"physics dt {s.timestep:.5f} s x decimation {cfg.decimation}; solver {s.solver} it {s.iterations} "
    f"ls {s.ls_iterations} cone {s.cone} nconmax {s.nconmax} njmax {s.njmax}"
  )
  print(header)
  print(
    f"{'nworld':>8} {'env steps/s':>12} {'physics steps/s':>16} {'env/physics':>12} {'ms/env step':>12} "
    f"{'ms physics':>11} {'physics alone':>14} {'managers':>9}"
  )
  for r in rows:
    print(
      f"{r['num_envs']:>8} {r['env_steps_per_s']:>12.0f} {r['physics_steps_per_s']:>16.0f} "
      f"{r['ratio']:>12.2f} {r['ms_per_env_step']:>12.2f} {r['ms_physics_per_env_step']:>11.2f} "
      f"{r['physics_alone_steps_per_s']:>14.0f} {'captured' if r['managers_captured'] else 'eager':>9}"
    )
  if json_out is not None:
    meta = {"task": opts["task"], "device": device, "card": card, "commit": _commit(), "sim": vars(s)}
    with open(json_out, "w") as f:
      json.dump({"meta": meta, "rows": rows}, f, indent=2, default=str)


if __name__ == "__main__":
  main()
