"""Roll out a trained policy: headless, into an mp4, or in the interactive viewer."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import torch

from coordex.envs.registry import TaskCfg
from coordex.envs.rl_env import ManagerBasedRlEnv
from coordex.envs.rsl_rl_wrapper import RslRlVecEnv
from coordex.train.agent_cfg import DistillationRunnerCfg
from coordex.train.checkpoint import check_compatible
from coordex.train.runner import CoordexRunner


def load_runner(env: ManagerBasedRlEnv, cfg: TaskCfg, checkpoint: Path, info: dict[str, Any]):
  """A runner holding the policy of `checkpoint`, after checking it fits this env."""
  vec_env = RslRlVecEnv(env)
  check_compatible(info, env.observation_manager.group_dims, vec_env.num_actions, cfg.task_name)
  runner = CoordexRunner(vec_env, cfg.agent.to_rsl_rl(), log_dir=None, device=str(env.device))
  # The policy alone (a PPO actor, a distilled student): shipped policies leave out the optimizer state.
  load_cfg = {"student": True} if isinstance(cfg.agent, DistillationRunnerCfg) else {"actor": True}
  runner.load(str(checkpoint), load_cfg=load_cfg, map_location=str(env.device))
  return vec_env, runner


def load_policy(env: ManagerBasedRlEnv, cfg: TaskCfg, checkpoint: Path, info: dict[str, Any]):
  """The inference policy of `checkpoint`, after checking it fits this env."""
  vec_env, runner = load_runner(env, cfg, checkpoint, info)
  return vec_env, runner.get_inference_policy(device=str(env.device))


def play(cfg: TaskCfg, checkpoint: Path, info: dict, steps: int, video: str | None = None, viewer: bool = False):
  env = ManagerBasedRlEnv(cfg)
  vec_env, policy = load_policy(env, cfg, checkpoint, info)
  from coordex.utils.render import WorldRenderer

  frames, renderer, handle = [], None, None
  if video:
    renderer = WorldRenderer(env)
  if viewer:
    import mujoco.viewer

    mirror = WorldRenderer(env)
    handle = mujoco.viewer.launch_passive(mirror.model, mirror.data)
  returns, running = [], torch.zeros(env.num_envs, device=env.device)
  obs = vec_env.get_observations()
  fps_every = max(1, round(1 / (30 * env.step_dt)))
  with torch.inference_mode():
    for step in range(steps):
      obs, reward, dones, _ = vec_env.step(policy(obs))
      running += reward
      for i in dones.nonzero(as_tuple=False).squeeze(-1).tolist():
        returns.append(float(running[i]))
        running[i] = 0.0
      if renderer is not None and step % fps_every == 0:
        frames.append(renderer.render())
      if handle is not None:
        if not handle.is_running():
          break
        mirror.sync()
        handle.sync()
        time.sleep(env.step_dt)
  if renderer is not None:
    from coordex.utils.render import save_video

    save_video(video, frames, fps=round(1 / (env.step_dt * fps_every)))
    print(f"wrote {video} ({len(frames)} frames)")
  return returns


def export_checkpoint(cfg: TaskCfg, checkpoint: Path, info: dict, out: Path) -> Path:
  """Write the checkpoint's policy as a deployable ONNX file (coordex.train.export), without training."""
  from coordex.train.export import export_policy_onnx

  env = ManagerBasedRlEnv(cfg)
  _, runner = load_runner(env, cfg, checkpoint, info)
  return export_policy_onnx(env, cfg.task_name, runner.alg.get_policy(), out)


def export_trajectory(cfg: TaskCfg, checkpoint: Path, info: dict, steps: int, out: Path):
  """Record world 0's joint targets and positions over `steps` control steps into `out` (.npz or .csv)."""
  from coordex.train.trajectory import record_trajectory, save_trajectory

  env = ManagerBasedRlEnv(cfg)
  vec_env, policy = load_policy(env, cfg, checkpoint, info)
  traj = record_trajectory(env, policy, vec_env, steps)
  save_trajectory(traj, out)
  return traj
