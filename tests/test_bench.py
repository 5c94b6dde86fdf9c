"""coordex-bench: the physics share is measured inside the env steps, with zero or policy actions."""

from __future__ import annotations

import json
from pathlib import Path

from coordex.cli import bench

SHIPPED = Path(__file__).resolve().parents[1] / "assets" / "policies" / "g1_velocity"


def test_bench_writes_one_row_per_world_count_with_physics_inside_the_step(tmp_path: Path, capsys):
  out = tmp_path / "bench.json"
  bench.main(["task=Cartpole", "num_envs=4,8", "steps=30", "warmup=5", "device=cpu", f"json={out}"])
  rows = json.loads(out.read_text())["rows"]
  assert [r["num_envs"] for r in rows] == [4, 8]
  for r in rows:
    # The physics is part of each env step, so it cannot take longer than the step itself.
    assert 0.0 < r["ms_physics_per_env_step"] < r["ms_per_env_step"]
    assert 0.0 < r["ratio"] < 1.0 and r["actions"] == "zero"
  assert "env/physics" in capsys.readouterr().out


def test_bench_with_a_policy_runs_it_between_timed_steps(tmp_path: Path):
  out = tmp_path / "bench.json"
  bench.main([f"policy={SHIPPED}", "num_envs=2", "steps=20", "warmup=5", "device=cpu", f"json={out}"])
  (row,) = json.loads(out.read_text())["rows"]
  assert row["actions"].startswith("policy") and row["sim_faults"] == {"nonfinite": 0, "overflow": 0}
  assert 0.0 < row["ratio"] < 1.0
