"""Count the torch operations one env step issues: a device-independent measure of framework overhead.

    python tools/count_torch_ops.py [--task G1Velocity] [--num-envs 64] [--steps 20]

On a GPU each operation is at least one kernel launch, so this count bounds the launch overhead the
managers add on top of physics. Only top-level aten ops are counted (not the ops they call).
"""

from __future__ import annotations

import argparse
import collections

import torch
from torch.profiler import ProfilerActivity, profile

from coordex.envs import ManagerBasedRlEnv, make_task_cfg


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("--task", default="G1Velocity")
  parser.add_argument("--num-envs", type=int, default=64)
  parser.add_argument("--steps", type=int, default=20)
  args = parser.parse_args()
  cfg = make_task_cfg(args.task)
  cfg.scene.num_envs = args.num_envs
  cfg.device = "cpu"
  env = ManagerBasedRlEnv(cfg)
  action = torch.zeros(env.num_envs, env.action_manager.action_dim)
  for _ in range(30):
    env.step(action)
  with profile(activities=[ProfilerActivity.CPU]) as prof:
    for _ in range(args.steps):
      env.step(action)
  top = [
    e for e in prof.events()
    if e.name.startswith("aten::") and (e.cpu_parent is None or not e.cpu_parent.name.startswith("aten::"))
  ]
  print(f"{args.task}, {args.num_envs} worlds: {len(top) / args.steps:.0f} top-level torch ops per env step")
  for name, count in collections.Counter(e.name for e in top).most_common(10):
    print(f"  {name:<28} {count / args.steps:.1f}")


if __name__ == "__main__":
  main()
