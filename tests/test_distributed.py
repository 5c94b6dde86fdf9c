"""torchrun plumbing that can be checked without GPUs: ranks, devices, seeds, rank-0-only writing."""

from __future__ import annotations

from pathlib import Path

import pytest

from coordex.cli.args import build_task_cfg
from coordex.envs import make_task_cfg
from coordex.train import runner as runner_module
from coordex.train.distributed import RankInfo, rank_device, rank_info, rank_seed
from coordex.train.overrides import apply_overrides

TORCHRUN_RANK1 = {"WORLD_SIZE": "2", "RANK": "1", "LOCAL_RANK": "1"}


def test_rank_info_reads_torchrun_variables():
  assert rank_info({}) == RankInfo(1, 0, 0) and not rank_info({}).distributed
  info = rank_info(TORCHRUN_RANK1)
  assert info.distributed and not info.is_main and info.local_rank == 1
  with pytest.raises(ValueError, match="inconsistent"):
    rank_info({"WORLD_SIZE": "2", "RANK": "2", "LOCAL_RANK": "0"})
  with pytest.raises(ValueError, match="integers"):
    rank_info({"WORLD_SIZE": "two"})


def test_each_rank_gets_its_own_gpu_and_seed():
  info = RankInfo(world_size=4, rank=3, local_rank=3)
  assert rank_device(info, None) == "cuda:3" and rank_device(info, "cuda") == "cuda:3"
  with pytest.raises(ValueError, match="its own GPU cuda:3"):
    rank_device(info, "cpu")
  assert rank_device(RankInfo(), "cpu") == "cpu"
  assert {rank_seed(7, RankInfo(4, r, r)) for r in range(4)} == {7, 8, 9, 10}


def test_cli_config_under_torchrun(monkeypatch):
  for key, value in TORCHRUN_RANK1.items():
    monkeypatch.setenv(key, value)
  cfg = build_task_cfg("Cartpole", ["seed=5"])
  assert cfg.device == "cuda:1" and cfg.seed == 6
  with pytest.raises(SystemExit, match="own GPU"):
    build_task_cfg("Cartpole", ["device=cpu"])


@pytest.mark.parametrize("rank, writes", [(0, True), (1, False)])
def test_only_rank_zero_writes_run_files_and_checkpoints(tmp_path: Path, monkeypatch, rank, writes):
  monkeypatch.setattr(runner_module, "rank_info", lambda: RankInfo(world_size=2, rank=rank, local_rank=rank))
  overrides = ["scene.num_envs=4", "agent.max_iterations=1", "agent.num_steps_per_env=4", "device=cpu"]
  cfg = apply_overrides(make_task_cfg("Cartpole"), overrides)
  runner_module.train(cfg, overrides, log_root=tmp_path, export_onnx=True)
  written = list(tmp_path.rglob("*"))
  if writes:
    assert any(p.name == "task.json" for p in written) and any(p.name.startswith("model_") for p in written)
  else:
    assert written == []
