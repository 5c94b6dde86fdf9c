"""tools/prebuild_cuda_kernels.py: every module a CPU run of the task launched is compiled for the GPU's
arch at the block size a CUDA launch of the same call asks for, and archived under the folder and file
names that Warp's loader looks up."""

from __future__ import annotations

import sys
import tarfile
from pathlib import Path

import pytest
import warp as wp
import warp._src.context as wp_context

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

from prebuild_cuda_kernels import prebuild  # noqa: E402


def test_the_archive_holds_each_launched_variant_where_a_cuda_load_looks(tmp_path):
  wp.init()
  if not wp_context.runtime.nvrtc_supported_archs:
    pytest.skip("this Warp build has no NVRTC")
  out = tmp_path / "k.tar.xz"
  variants, dirs, failed = prebuild("Cartpole", [], 90, out)
  assert not failed, failed
  assert wp.launch is wp_context.launch and wp.launch.__name__ == "launch"  # the recording is undone
  with tarfile.open(out) as tar:
    names = set(tar.getnames())
  sizes = {size for _, size in variants}
  assert 256 in sizes and len(sizes) > 1, sizes  # module defaults and the solver's explicit block sizes
  assert 1 not in sizes, sizes  # launch_tiled's size as asked for, not as resolved for the CPU
  for module, size in variants:
    folder = f"{wp.config.version}/{module.get_module_identifier(block_dim=size)}"
    name = folder.split("/")[1]
    assert {f"{folder}/{name}{suffix}" for suffix in (".cu", ".meta", ".sm90.cubin", ".sm90.ptx")} <= names, folder
  assert len(dirs) == len(variants) and len(names) == 4 * len(variants)
