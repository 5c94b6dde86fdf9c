"""coordex-train / coordex-play end to end: checkpoints with their config, resume, play, ONNX."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from coordex.cli import play as play_cli
from coordex.cli import train as train_cli
from coordex.envs import make_task_cfg
from coordex.train.compact import read_checkpoint

FAST = ["scene.num_envs=8", "agent.num_steps_per_env=8", "agent.save_interval=2", "device=cpu"]


def _run_dir(log_root: Path) -> Path:
  (run,) = (log_root / "Cartpole").iterdir()
  return run


def test_train_writes_config_and_checkpoints_then_resume_continues(tmp_path: Path, capsys):
  train_cli.main(["task=Cartpole", f"log_root={tmp_path}", "agent.max_iterations=3", *FAST])
  run = _run_dir(tmp_path)
  info = json.loads((run / "task.json").read_text())
  assert info["task"] == "Cartpole" and "agent.max_iterations=3" in info["overrides"]
  assert info["obs_dims"] == {"actor": 4, "critic": 4} and info["action_dim"] == 1
  resolved = json.loads((run / "config.json").read_text())
  assert resolved["scene"]["num_envs"] == 8 and resolved["rewards"]["alive"]["weight"] == 1.0
  assert (run / "exported" / "policy.onnx").stat().st_size > 0
  assert torch.load(run / "model_2.pt", weights_only=False)["iter"] == 2
  assert "it     3/3" in capsys.readouterr().out

  train_cli.main([f"resume={run}", "agent.max_iterations=5", "onnx=false"])
  out = capsys.readouterr().out
  assert "resumed from" in out and "3 iterations done" in out
  assert torch.load(run / "model_4.pt", weights_only=False)["iter"] == 4
  assert "it     5/5" in out


def test_play_runs_a_checkpoint_and_rejects_a_mismatched_env(tmp_path: Path, capsys):
  train_cli.main(["task=Cartpole", f"log_root={tmp_path}", "agent.max_iterations=1", "onnx=false", *FAST])
  run = _run_dir(tmp_path)
  play_cli.main([f"checkpoint={run}", "steps=20"])
  assert "episodes finished" in capsys.readouterr().out
  with pytest.raises(ValueError, match="do not match"):
    play_cli.main([f"checkpoint={run}", "steps=5", "observations.actor.joint_vel=None"])


def test_train_reports_bad_input_clearly(tmp_path: Path):
  with pytest.raises(SystemExit, match="unknown task 'Nope'"):
    train_cli.main(["task=Nope"])
  with pytest.raises(SystemExit, match="valid keys"):
    train_cli.main(["task=Cartpole", "agent.max_iteration=3"])
  with pytest.raises(SystemExit, match="does not exist"):
    train_cli.main([f"resume={tmp_path / 'missing'}"])
  with pytest.raises(SystemExit, match="expected true or false"):
    train_cli.main(["task=Cartpole", f"log_root={tmp_path}", "onnx=yes", "agent.max_iterations=1", *FAST])
  shipped = Path(__file__).resolve().parents[1] / "assets" / "policies" / "g1_velocity"
  with pytest.raises(SystemExit, match="no optimizer state"):
    train_cli.main([f"resume={shipped}"])


def test_eval_counts_episodes_and_failures(tmp_path: Path, capsys):
  from coordex.cli import eval as eval_cli

  train_cli.main(["task=Cartpole", f"log_root={tmp_path}", "agent.max_iterations=1", "onnx=false", *FAST])
  run = _run_dir(tmp_path)
  out_json = tmp_path / "eval.json"
  # 2 s episodes, a nearly untrained policy: episodes end, most by the pole falling.
  eval_cli.main([f"checkpoint={run}", "episodes=20", f"json={out_json}", "episode_length_s=2.0"])
  result = json.loads(out_json.read_text())
  assert result["episodes"] >= 20
  # One iteration of training cannot balance the pole yet: most episodes end with it fallen.
  assert result["failure_rate"] > 0.5 and result["mean_length_s"] <= 2.0 + 1e-6
  assert "pole_angle" in result["metrics"]
  # what each reward term gave adds up to the return: alive pays 1 x dt on every step but the failing
  # one, which costs 2 x dt
  cartpole = make_task_cfg("Cartpole")
  dt = cartpole.sim.timestep * cartpole.decimation
  terms = result["reward_terms"]
  assert set(terms) == {"alive", "terminating", "pole_upright", "cart_vel"}
  assert abs(sum(terms.values()) - result["mean_return"]) < 1e-4
  assert abs(terms["alive"] - (result["mean_length_s"] - dt * result["failure_rate"])) < 1e-4
  assert abs(terms["terminating"] + 2.0 * dt * result["failure_rate"]) < 1e-4
  out = capsys.readouterr().out
  assert "failure rate" in out and "return by reward term" in out


def test_an_evaluation_time_budget_counts_the_episodes_started_early_enough_to_end_and_says_so(tmp_path: Path, capsys,
                                                                                              monkeypatch):
  from types import SimpleNamespace

  from coordex.cli import eval as eval_cli
  from coordex.train import evaluate as evaluate_module

  train_cli.main(["task=Cartpole", f"log_root={tmp_path}", "agent.max_iterations=1", "onnx=false", *FAST])
  run = _run_dir(tmp_path)
  # One second per look at the clock, two looks per step (the budget, the progress line): 5 min is about
  # 150 steps, past two 1 s episodes of 60 steps.
  clock = iter(range(10**6))
  monkeypatch.setattr(evaluate_module, "time", SimpleNamespace(monotonic=lambda: float(next(clock))))
  out_json = tmp_path / "eval.json"
  eval_cli.main([f"checkpoint={run}", "episodes=100000", "max_minutes=5", f"json={out_json}",
                 "episode_length_s=1.0"])
  result = json.loads(out_json.read_text())
  assert result["time_limited"] is True and result["requested"] == 100000
  assert result["max_episode_steps"] == 60 and 120 <= result["steps"] <= 150
  # Counted: the episodes that started before the earliest one still running (at least those of the first
  # steps - 60 steps), every one of them ended; the others that ended are not.
  assert 8 <= result["episodes"] < result["ended"] < 1000  # 8 worlds, at least one counted episode each
  assert (f"after {result['ended']} of the 100000 episodes asked for had ended; counted: the {result['episodes']} "
          "that started before the earliest one still running") in capsys.readouterr().out
  eval_cli.main([f"checkpoint={run}", "episodes=8", "max_minutes=5", f"json={out_json}", "episode_length_s=1.0"])
  result = json.loads(out_json.read_text())
  assert result["time_limited"] is False and result["episodes"] >= 8
  assert "ran out" not in capsys.readouterr().out
  # A budget spent before any episode ended: a one-line error, not an empty result.
  clock = iter(range(0, 10**9, 1000))
  with pytest.raises(SystemExit, match=r"^error: no episode ended within the time budget of 5.00 min \(0 steps\)"):
    eval_cli.main([f"checkpoint={run}", "episodes=8", "max_minutes=5", "episode_length_s=1.0"])
  # Nor when episodes ended but the stop came within the first episode length: none is counted.
  clock = iter(range(10**6))
  with pytest.raises(SystemExit, match=r"^error: the time budget of 1.00 min ran out after \d+ steps, while a world "
                                       r"still ran its first episode \(they last up to 600 steps\)"):
    eval_cli.main([f"checkpoint={run}", "episodes=100000", "max_minutes=1", "episode_length_s=10.0"])


def test_a_time_budget_ends_the_slice_with_a_checkpoint_to_resume_from(tmp_path: Path, capsys):
  train_cli.main([
    "task=Cartpole", f"log_root={tmp_path}", "agent.max_iterations=100000", "max_minutes=0.05", "onnx=false", *FAST,
  ])
  out = capsys.readouterr().out
  assert "time budget of 0.05 min spent" in out
  run = _run_dir(tmp_path)
  last = max(int(p.stem.split("_")[1]) for p in run.glob("model_*.pt"))
  assert 0 < last < 100000 - 1
  train_cli.main([f"resume={run}", f"agent.max_iterations={last + 3}", "onnx=false"])
  assert f"{last + 1} iterations done" in capsys.readouterr().out
  assert (run / f"model_{last + 2}.pt").is_file()
  with pytest.raises(SystemExit, match="max_minutes"):
    train_cli.main(["task=Cartpole", f"log_root={tmp_path}", "max_minutes=soon"])


def test_sigterm_saves_a_checkpoint_then_exits_143(tmp_path: Path):
  import os
  import signal
  import subprocess
  import sys
  import time

  env = {**os.environ, "PYTHONUNBUFFERED": "1"}
  proc = subprocess.Popen(
    [sys.executable, "-m", "coordex.cli.train", "task=Cartpole", f"log_root={tmp_path}", "agent.max_iterations=100000",
     "onnx=false", *FAST],
    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
  )
  lines = []
  deadline = time.time() + 240
  try:
    for line in proc.stdout:
      lines.append(line)
      if line.startswith("it     3/"):
        proc.send_signal(signal.SIGTERM)
        break
      assert time.time() < deadline, "training never reached iteration 3"
    out = "".join(lines) + proc.stdout.read()
    assert proc.wait(timeout=120) == 143, out[-2000:]
  finally:
    if proc.poll() is None:
      proc.kill()
  assert "terminated (SIGTERM): saved" in out
  run = _run_dir(tmp_path)
  last = max(int(p.stem.split("_")[1]) for p in run.glob("model_*.pt"))
  assert last >= 2
  assert torch.load(run / f"model_{last}.pt", weights_only=False)["iter"] == last
  assert not list(run.glob("*.tmp"))


def test_leg_controller_trains_from_the_g1_policy_on_the_cpu(tmp_path: Path, capsys):
  """G1WujiVelocity's tiny cpu run, started with init= from the shipped G1 walking policy."""
  policies = Path(__file__).resolve().parents[1] / "assets" / "policies"
  train_cli.main(["task=G1WujiVelocity", f"init={policies / 'g1_velocity'}", f"log_root={tmp_path}",
                  "scene.num_envs=2", "agent.max_iterations=1", "agent.num_steps_per_env=4", "onnx=false", "device=cpu"])
  out = capsys.readouterr().out
  assert "initialized actor and critic from" in out and "(G1Velocity)" in out
  (run,) = (tmp_path / "g1_wuji_velocity").iterdir()
  started_from = json.loads((run / "task.json").read_text())["init"]
  assert started_from["task"] == "G1Velocity"
  assert started_from["checkpoint"].startswith("assets/policies/g1_velocity/model_")
  saved = torch.load(run / "model_0.pt", weights_only=False)
  shipped = read_checkpoint(policies / "g1_velocity" / "model_993.pt")  # compact: expanded to float32
  # The run keeps the layout of the policy it started from.
  assert saved["actor_state_dict"]["mlp.0.weight"].shape == shipped["actor_state_dict"]["mlp.0.weight"].shape
  with pytest.raises(SystemExit, match="init=.*differ"):
    train_cli.main(["task=Cartpole", f"init={policies / 'g1_velocity'}", f"log_root={tmp_path}", *FAST])


def test_a_run_started_with_init_begins_at_a_small_learning_rate(tmp_path: Path, capsys):
  """A fresh Adam moves every weight by about the learning rate on its first steps, which undoes a trained
  policy at 1e-3: an init= run begins the adaptive schedule at agent.init_learning_rate instead."""
  train_cli.main(["task=Cartpole", f"log_root={tmp_path / 'a'}", "agent.max_iterations=3", "onnx=false", *FAST])
  source = _run_dir(tmp_path / "a")
  start = read_checkpoint(source / "model_2.pt")["actor_state_dict"]["mlp.0.weight"]

  def first_update_moves(name: str, *extra: str) -> float:
    train_cli.main(["task=Cartpole", f"init={source}", f"log_root={tmp_path / name}", "agent.max_iterations=1",
                    "onnx=false", *FAST, *extra])
    after = torch.load(_run_dir(tmp_path / name) / "model_0.pt", weights_only=False)["actor_state_dict"]["mlp.0.weight"]
    return float((after - start).abs().max())

  small = first_update_moves("b")
  # Resuming that run rewrites its run files and keeps on record the weights it started from.
  started = json.loads((_run_dir(tmp_path / "b") / "task.json").read_text())["init"]
  assert started["checkpoint"] == str(source / "model_2.pt") and started["task"] == "Cartpole"
  train_cli.main([f"resume={_run_dir(tmp_path / 'b')}", "agent.max_iterations=2", "onnx=false"])
  assert json.loads((_run_dir(tmp_path / "b") / "task.json").read_text())["init"] == started
  assert "the adaptive learning rate at 1e-05 (agent.init_learning_rate)" in capsys.readouterr().out
  full = first_update_moves("c", "agent.init_learning_rate=None")
  # The schedule raises the rate within the update as far as the KL allows; the first steps, where a
  # fresh Adam moves every weight by the rate whatever the gradient, stay small (measured: 8x less).
  assert 0 < small and full > 4 * small
