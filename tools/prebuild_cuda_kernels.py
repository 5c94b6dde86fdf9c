"""Compile a task's CUDA kernels ahead of time, on a machine without a GPU, into an archive of Warp's
kernel cache, so that the first run on a fresh GPU machine loads them instead of compiling them.

    python tools/prebuild_cuda_kernels.py --task WalkGrab --out kernels.tar.xz [--arch 90] [key=value ...]
    tar -xJf kernels.tar.xz -C ~/.cache/warp        # on the GPU machine, before the run

A fresh machine compiles every Warp module a task uses the first time it runs it (MuJoCo-Warp's
collision, constraint and solver kernels for the task's model, and coordex's own); on an H100 WalkGrab's
first iteration came about six minutes after the command (docs/benchmarks.md). Warp names a module's
binary by a hash of its code, its options and the block size it is launched with. The tool builds the
task's env on the CPU (two worlds by default), resets and steps it while recording every kernel launch,
then compiles each launched module, at the block size a CUDA launch of the same call uses (the call's
block_dim, else the module's default of 256), for sm_<arch> with the NVRTC that ships inside Warp: as
CUBIN and as PTX, since Warp picks one or the other by the GPU driver's version. The archive holds those
modules' folders of the cache, paths relative to ~/.cache/warp, and matches one Warp version (the cache
folder is named after it). Not covered: kernels that only a CUDA run builds or launches (MuJoCo-Warp
chooses some by device), and launches whose block size is chosen by device; the GPU compiles those as
before. Give the training run's key=value settings where they change the model or the events (e.g.
events.demo_start.share=0.3 loads the demonstration-start reset); the tool's own device=cpu and world
count come after them.
"""

from __future__ import annotations

import argparse
import contextlib
import tarfile
import time
from pathlib import Path

import torch
import warp as wp
import warp._src.context as wp_context

from coordex.cli.args import build_task_cfg
from coordex.envs import ManagerBasedRlEnv

_CUDA_SUFFIXES = (".cu", ".meta")


@contextlib.contextmanager
def recorded_launches():
  """Yields a set that collects (module, CUDA block size) for every wp.launch / wp.launch_tiled inside:
  the block_dim the call asks for (launch_tiled's before Warp resolves it to 1 on the CPU), else the
  module's default."""
  seen: set[tuple[object, int]] = set()
  launch, launch_tiled = wp_context.launch, wp_context.launch_tiled
  inside_tiled = False

  def record(kernel, block_dim) -> None:
    size = int(block_dim) if block_dim is not None and int(block_dim) > 0 else kernel.module.options["block_dim"]
    seen.add((kernel.module, size))

  def recording_launch(kernel, *args, block_dim=None, **kwargs):
    if not inside_tiled:
      record(kernel, block_dim)
    return launch(kernel, *args, block_dim=block_dim, **kwargs)

  def recording_launch_tiled(kernel, *args, **kwargs):
    nonlocal inside_tiled
    record(kernel, kwargs.get("block_dim"))
    inside_tiled = True
    try:
      return launch_tiled(kernel, *args, **kwargs)
    finally:
      inside_tiled = False

  wp.launch = wp_context.launch = recording_launch  # launch_tiled calls the module-level launch
  wp.launch_tiled = wp_context.launch_tiled = recording_launch_tiled
  try:
    yield seen
  finally:
    wp.launch, wp.launch_tiled = wp_context.launch, wp_context.launch_tiled = launch, launch_tiled


def compile_variant(module, block_dim: int, arch: int) -> Path:
  """Compile one module at one block size for sm_<arch>, as CUBIN and PTX; returns its cache folder."""
  default = module.options["block_dim"]
  module.options["block_dim"] = block_dim
  try:
    paths = [wp.compile_aot_module(module, arch=arch, use_ptx=use_ptx)[0] for use_ptx in (False, True)]
  finally:
    module.options["block_dim"] = default
  assert paths[0].parent == paths[1].parent
  return paths[0].parent


def prebuild(task: str, overrides: list[str], arch: int, out: Path, num_envs: int = 2, steps: int = 3):
  """Run the task on the CPU, compile what it launched for sm_<arch> and archive it at `out`.
  Returns the (module, block size) variants, the cache folders archived and the variants that did not
  compile here (name, block size, error), which the GPU compiles on its first run as before."""
  cfg = build_task_cfg(task, [*overrides, "device=cpu", f"scene.num_envs={num_envs}"])
  with recorded_launches() as variants:
    env = ManagerBasedRlEnv(cfg)
    env.reset(seed=0)
    zeros = torch.zeros(env.num_envs, env.action_manager.action_dim, device=env.device)
    for _ in range(steps):
      env.step(zeros)
    env.reset(seed=1)  # a second reset of every world, after the physics ran
  variants = sorted(variants, key=lambda v: (v[0].name, v[1]))
  dirs, failed = set(), []
  for module, size in variants:
    try:
      dirs.add(compile_variant(module, size, arch))
    except RuntimeError as err:  # e.g. a MathDx (cuSOLVER/cuBLASDx) LTO that does not build offline
      failed.append((module.name, size, str(err).strip().splitlines()[-1]))
  dirs = sorted(dirs)
  cache = Path(wp.config.kernel_cache_dir)
  out.parent.mkdir(parents=True, exist_ok=True)
  with tarfile.open(out, "w:xz") as tar:
    for d in dirs:
      for f in sorted(d.iterdir()):
        if f.suffix in _CUDA_SUFFIXES or f".sm{arch}." in f.name:
          tar.add(f, arcname=str(f.relative_to(cache.parent)))
  return variants, dirs, failed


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
  wp.init()
  if not wp_context.runtime.nvrtc_supported_archs:
    raise SystemExit("error: this Warp build has no NVRTC to compile CUDA kernels with; install warp-lang's "
                     "CUDA-enabled wheel")
  start = time.perf_counter()
  variants, dirs, failed = prebuild(args.task, args.overrides, args.arch, args.out, args.num_envs, args.steps)
  for name, size, err in failed:
    print(f"not prebuilt (the GPU compiles it): {name} at block size {size}: {err}")
  print(f"{len(variants) - len(failed)} of {len(variants)} module variants of {args.task} ({len({m for m, _ in variants})} modules) compiled for "
        f"sm_{args.arch} (CUBIN and PTX) in {time.perf_counter() - start:.0f} s; {len(dirs)} cache folders -> "
        f"{args.out} ({args.out.stat().st_size / 1e6:.1f} MB); unpack with: tar -xJf {args.out.name} -C ~/.cache/warp")


if __name__ == "__main__":
  main()
