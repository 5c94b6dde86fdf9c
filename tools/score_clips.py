"""Score recorded demonstrations with a task's reward: what each reward term pays along each clip.

    python tools/score_clips.py task=WalkGrab clips=demos/walkgrab [json=out.json] [key=value ...]

Each clip gets one world. Frame by frame, its robot and objects are written into the task's env
(positions and velocities as recorded), the forward pass runs, and the terminations and the reward
manager score the state, as after a physics step. No physics step runs, so the clip is what is
scored, not a policy tracking it. That answers whether the task's reward ranks a demonstrated
grasp above what a policy earns (compare `coordex-eval`'s per-term returns, per second).

Clips store no actuator targets. Contact forces need them: a closed hand squeezes the object only
through its servos' targets lying beyond the fingers' stalled joints. The fingers' targets are the
operator's command rebuilt from the clip (`coordex_tasks.demos.walkgrab.commanded_fingers`); every
other servo's target is its recorded joint position. Other tasks are refused (their
operators' finger commands are not rebuilt here).

The latent actions are zero throughout (action-rate terms pay 0), and a termination does not end
the scoring: its step is reported, and the clip is scored to its last frame.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch

from coordex.cli.args import build_task_cfg, split_args


def main(argv: list[str]) -> None:
  opts, overrides = split_args(argv, {"task": None, "clips": None, "json": None}, usage=__doc__)
  if opts["task"] != "WalkGrab":
    raise SystemExit(f"task={opts['task']}: only WalkGrab's operator finger command is rebuilt here; give task=WalkGrab")
  if opts["clips"] is None:
    raise SystemExit("clips= is missing: give a folder or file of the task's demonstrations, e.g. clips=demos/walkgrab")
  from coordex.envs import ManagerBasedRlEnv
  from coordex.motion.library import MotionLibrary, motion_files
  from coordex.mdp.clip_reset import write_clip_state
  from coordex_tasks.demos.walkgrab import commanded_fingers
  from coordex_tasks.robots import WUJI

  files = motion_files(opts["clips"])
  cfg = build_task_cfg(opts["task"], [f"scene.num_envs={len(files)}", "device=cpu", *overrides])
  env = ManagerBasedRlEnv(cfg)
  env.reset()
  robot = env.scene["robot"]
  lib = MotionLibrary(files, env.scene, (), fps=round(1.0 / env.step_dt), device=env.device, objects=("bottle",))
  fingers = [robot.joint_names.index(j) for j in WUJI.joint_names]
  n, T = lib.num_clips, int(lib.clip_length.max())
  targets = torch.zeros(n, T, len(robot.joint_names))
  for w, clip in enumerate(lib.clips):
    q = np.concatenate([clip.robot.joint_pos, np.repeat(clip.robot.joint_pos[-1:], T - clip.num_frames, 0)])
    targets[w] = torch.as_tensor(q)
    f = commanded_fingers(clip)
    targets[w, : clip.num_frames, fingers] = torch.as_tensor(f, dtype=torch.float32)
    targets[w, clip.num_frames :, fingers] = torch.as_tensor(f[-1], dtype=torch.float32)
  actuators = robot.joint_actuators(list(range(len(robot.joint_names))))

  everyone = torch.arange(n)
  env.termination_manager.reset(everyone)
  env.reward_manager.reset(everyone)
  env.episode_length_buf.zero_()
  names = [t.name for t in env.reward_manager.terms]
  sums = torch.zeros(n, len(names))
  before = torch.zeros(n, len(names))  # the part of sums earned before the first grasped frame
  first_grasp = torch.full((n,), -1)
  hold = names.index("hold_bottle")
  ended: list[dict[str, int]] = [{} for _ in range(n)]
  for k in range(T):
    rows = lib.clip_start + torch.minimum(torch.full((n,), k), lib.clip_length - 1)
    write_clip_state(env, everyone, lib, rows)
    env.sim.ctrl[:, actuators] = targets[:, k]
    env.sim.forward()
    env.state_cache.clear()
    env.episode_length_buf += 1
    env.termination_manager.compute()
    live = k < lib.clip_length
    for name, hit in env.termination_manager.term_values.items():
      for w in (hit & live).nonzero().flatten().tolist():
        ended[w].setdefault(name, k)
    env.reward_manager.compute(env.step_dt)
    step = env.reward_manager.weighted * live[:, None]
    first_grasp = torch.where((first_grasp < 0) & (step[:, hold] > 0), k, first_grasp)
    before += step * (first_grasp < 0)[:, None]
    sums += step
  seconds = lib.clip_length.float() / lib.fps
  per_s = sums / seconds[:, None]
  out = {"task": opts["task"], "clips": {}}
  order = sorted(range(len(names)), key=lambda i: -abs(float(per_s[:, i].mean())))
  print(f"{n} clips, {float(seconds.mean()):.2f} s on average; return per second of clip, by term (mean over clips):")
  for i in order:
    print(f"  {names[i]:<24} {float(per_s[:, i].mean()):9.2f}")
  print(f"  {'total':<24} {float(per_s.sum(1).mean()):9.2f}   (whole clip: {float(sums.sum(1).mean()):.1f})")
  reach_s = first_grasp.clamp(min=0).float() / lib.fps
  grasped = first_grasp >= 0
  rate_before = before.sum(1)[grasped] / reach_s[grasped]
  rate_after = (sums - before).sum(1)[grasped] / (seconds - reach_s)[grasped]
  print(f"  grasped in {int(grasped.sum())} of {n} clips, first after {float(reach_s[grasped].mean()):.2f} s on average; "
        f"return per second before the grasp {float(rate_before.mean()):.1f}, from it on {float(rate_after.mean()):.1f}")
  print("  before the grasp, by term: " + ", ".join(
    f"{names[i]} {float((before[grasped, i] / reach_s[grasped]).mean()):.1f}" for i in order
    if abs(float(before[grasped, i].mean())) > 1e-6))
  for w, f in enumerate(files):
    out["clips"][f.name] = {"seconds": float(seconds[w]), "return": float(sums[w].sum()),
                            "terms": {names[i]: float(sums[w, i]) for i in range(len(names))},
                            "first_grasp_frame": int(first_grasp[w]), "terminations_at_frame": ended[w]}
    print(f"  {f.name}: {float(seconds[w]):.2f} s, return {float(sums[w].sum()):.1f}, "
          f"{float(per_s[w].sum()):.1f}/s, terminations {ended[w] or 'none'}")
  if opts["json"]:
    Path(opts["json"]).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
  main(sys.argv[1:])
