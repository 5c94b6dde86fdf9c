"""Compile a task's CUDA kernels ahead of time, on a machine without a GPU, into an archive of Warp's
kernel cache, so that the first run on a fresh GPU machine loads them instead of compiling them.

    python tools/prebuild_cuda_kernels.py --task WalkGrab --out kernels.tar.xz [--arch 90] [key=value ...]
    tar -xJf kernels.tar.xz -C ~/.cache/warp        # on the GPU machine, before the run

A fresh machine compiles every Warp module a task uses the first time it runs it (MuJoCo-Warp's
collision, constraint and solver kernels for the task's model, and coordex's own), which on an H100
took about six minutes before WalkGrab's first iteration (docs/benchmarks.md). Warp names each module's
binary by a hash of its code and options, not of the device, so the modules a CPU run of the task loads
can be compiled here for the GPU's architecture with NVRTC, which ships inside Warp. The tool builds the
task's env on the CPU (two worlds by default), resets and steps it, then compiles every module that run
loaded for sm_<arch>, as CUBIN and as PTX (Warp takes PTX where the GPU's driver is older than its
compiler), and archives those modules' folders of the cache, paths relative to ~/.cache/warp. Modules
that only a CUDA run builds (kernels chosen by device) are not in it; the GPU compiles those as before.
Give the same key=value settings as the training run where they change the model or the events
(e.g. events.demo_start.share=0.3 loads the demonstration-start reset). The archive matches one Warp
version: the cache folder is named after it.
"""

from __future__ import annotations

import argparse
import tarfile
import time
from pathlib import Path

import torch
import warp as wp

from coordex.cli.args import build_task_cfg
from coordex.envs import ManagerBasedRlEnv

_CUDA_SUFFIXES = (".cu", ".meta")


def loaded_modules() -> list:
  """The Warp modules that have been loaded on some device in this process."""
  from warp._src.context import user_modules
  return [m for m in user_modules.values() if m.execs]


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("--task", required=True)
  parser.add_argument("--out", type=Path, required=True, help="the archive to write (.tar.xz)")
  parser.add_argument("--arch", type=int, default=90, help="the GPU's compute capability: 90 for H100/H200, 80 for A100")
  parser.add_argument("--num-envs", type=int, default=2)
  parser.add_argument("--steps", type=int, default=3)
  parser.add_argument("overrides", nargs="*", help="key=value overrides of the task's config, as the training run's")
  args = parser.parse_args()
  if not args.out.name.endswith(".tar.xz"):
    parser.error(f"--out {args.out}: give a .tar.xz file name")
  if args.arch < 75:
    parser.error(f"--arch {args.arch}: Warp compiles for compute capability 75 (sm_75) and up")
  if args.num_envs < 1 or args.steps < 1:
    parser.error(f"--num-envs {args.num_envs} and --steps {args.steps} must be at least 1")
  cfg = build_task_cfg(args.task, ["device=cpu", f"scene.num_envs={args.num_envs}", *args.overrides])
  wp.init()
  env = ManagerBasedRlEnv(cfg)
  env.reset(seed=0)
  zeros = torch.zeros(env.num_envs, env.action_manager.action_dim, device=env.device)
  for _ in range(args.steps):
    env.step(zeros)
  env.reset(seed=1)  # a second reset of every world, after the physics ran
  modules = loaded_modules()
  cache = Path(wp.config.kernel_cache_dir)
  start = time.perf_counter()
  dirs = sorted({Path(path).parent for module in modules for use_ptx in (False, True)
                 for path in wp.compile_aot_module(module, arch=args.arch, use_ptx=use_ptx)})
  compiled = time.perf_counter() - start
  args.out.parent.mkdir(parents=True, exist_ok=True)
  with tarfile.open(args.out, "w:xz") as tar:
    for d in dirs:
      for f in sorted(d.iterdir()):
        if f.suffix in _CUDA_SUFFIXES or f".sm{args.arch}." in f.name:
          tar.add(f, arcname=str(f.relative_to(cache.parent)))
  print(f"{len(modules)} modules of {args.task} compiled for sm_{args.arch} (CUBIN and PTX) in {compiled:.0f} s; "
        f"{len(dirs)} cache folders -> {args.out} ({args.out.stat().st_size / 1e6:.1f} MB); "
        f"unpack with: tar -xJf {args.out.name} -C ~/.cache/warp")


if __name__ == "__main__":
  main()
