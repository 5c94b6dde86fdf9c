"""Time what a step with resets pays after them: MuJoCo's full forward against the kinematics pass
(`sim.reset_forward`), beside the control step itself, all over every world of a task's scene.

    python tools/bench_reset_forward.py --task BodyTracking --num-envs 64 --device cpu [key=value ...]

Trailing key=value arguments override the task's config as on coordex-train's command line.
"""

from __future__ import annotations

import argparse
import time

import torch

from coordex.cli.args import build_task_cfg
from coordex.envs import ManagerBasedRlEnv


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("--task", default="BodyTracking")
  parser.add_argument("--num-envs", type=int, default=64)
  parser.add_argument("--device", default="cpu")
  parser.add_argument("--repeats", type=int, default=10)
  parser.add_argument("overrides", nargs="*", help="key=value overrides of the task's config")
  args = parser.parse_args()
  if args.num_envs < 1 or args.repeats < 1:
    parser.error(f"--num-envs={args.num_envs} and --repeats={args.repeats} must be at least 1")
  cfg = build_task_cfg(args.task, [f"device={args.device}", f"scene.num_envs={args.num_envs}", *args.overrides])
  env = ManagerBasedRlEnv(cfg)
  env.reset(seed=0)
  for _ in range(3):  # off the written start states, into the states the physics visits
    env.step(torch.zeros(args.num_envs, env.action_manager.action_dim, device=env.device))
  sync = torch.cuda.synchronize if env.device.type == "cuda" else (lambda: None)
  print(f"{args.task}, {args.num_envs} worlds on {env.device}")
  for name, fn in (("control step", env.sim.step), ("full forward", env.sim.forward),
                   ("kinematics pass", env.sim.forward_kinematics)):
    fn()
    fn()  # the first call runs and captures; time replays
    sync()
    start = time.perf_counter()
    for _ in range(args.repeats):
      fn()
    sync()
    print(f"  {name:16s} {(time.perf_counter() - start) / args.repeats * 1e3:8.2f} ms")


if __name__ == "__main__":
  main()
