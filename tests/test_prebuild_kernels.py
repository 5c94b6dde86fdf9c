"""tools/prebuild_cuda_kernels.py: a task's CUDA kernels compiled on the CPU machine, archived as
Warp's kernel cache lays them out."""

from __future__ import annotations

import subprocess
import sys
import tarfile
from collections import defaultdict
from pathlib import Path

import warp as wp

TOOL = Path(__file__).resolve().parents[1] / "tools" / "prebuild_cuda_kernels.py"


def test_every_module_of_the_task_comes_as_cubin_and_ptx_for_the_arch(tmp_path):
  out = tmp_path / "k.tar.xz"
  run = subprocess.run([sys.executable, str(TOOL), "--task", "Cartpole", "--out", str(out), "--arch", "80"],
                       capture_output=True, text=True)
  assert run.returncode == 0, run.stderr
  with tarfile.open(out) as tar:
    names = tar.getnames()
  folders = defaultdict(set)
  for name in names:
    version, folder, file = name.split("/")
    assert version == wp.config.version and file.startswith(folder)
    folders[folder].add(file[len(folder):])
  assert len(folders) >= 10  # MuJoCo-Warp's step alone spans more modules than that
  for files in folders.values():
    assert {".cu", ".meta", ".sm80.cubin", ".sm80.ptx"} <= files, files
    assert not any(f.endswith((".o", ".cpp")) for f in files)  # nothing of the CPU build
  assert f"{len(folders)} cache folders" in run.stdout
