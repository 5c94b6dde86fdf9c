"""PPO on the cart-pole raises the return well past what the untrained policy gets (CPU, < 1 min)."""

from __future__ import annotations

import statistics
from pathlib import Path

from coordex.envs import make_task_cfg
from coordex.train.checkpoint import latest_checkpoint, read_run_info
from coordex.train.evaluate import evaluate
from coordex.train.overrides import apply_overrides
from coordex.train.runner import CoordexRunner, train


def test_cartpole_return_rises_past_threshold(tmp_path: Path, monkeypatch):
  overrides = ["scene.num_envs=64", "agent.max_iterations=40", "agent.save_interval=1000", "device=cpu", "seed=1"]
  cfg = apply_overrides(make_task_cfg("Cartpole"), overrides)
  returns: list[list[float]] = []

  original = CoordexRunner._print_progress

  def record(self, it, start_it, total_it):
    returns.append(list(self.logger.rewbuffer))  # completed-episode returns of the last iterations
    original(self, it, start_it, total_it)

  monkeypatch.setattr(CoordexRunner, "_print_progress", record)
  run_dir = train(cfg, overrides, log_root=tmp_path, export_onnx=False)

  first = statistics.mean(returns[2])
  last = statistics.mean(returns[-1])
  # Episodes last 300 steps of 1/60 s with an alive reward of 1/s: 5.0 is the most an episode can earn.
  # The untrained policy drops the pole within about a second (return ~1).
  assert first < 2.5, f"untrained return {first:.2f} is already high: the test would not show learning"
  assert last > 4.0, f"return after training {last:.2f} did not pass 4.0 (started at {first:.2f})"
  assert (run_dir / "task.json").is_file() and list(run_dir.glob("model_*.pt"))

  # The trained policy, run deterministically over 2 s episodes, keeps the pole up.
  checkpoint = latest_checkpoint(run_dir)
  eval_cfg = apply_overrides(make_task_cfg("Cartpole"), [*overrides, "episode_length_s=2.0"])
  result = evaluate(eval_cfg, checkpoint, read_run_info(checkpoint), episodes=64)
  assert result.episodes >= 64 and result.failure_rate < 0.1, result
