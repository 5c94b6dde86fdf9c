"""tools/ship_run.py: a run's latest checkpoint in the compact form, with the ONNX export of that
compact checkpoint beside it (or, with --no-onnx, no stale export of an older one)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

from coordex.cli import train as train_cli
from coordex.cli.args import build_task_cfg, load_run
from coordex.envs import ManagerBasedRlEnv
from coordex.train.compact import COMPACT_KEY
from coordex.train.export import read_metadata, run_onnx
from coordex.train.play import load_policy

TOOL = Path(__file__).resolve().parents[1] / "tools" / "ship_run.py"


def _ship(*argv) -> str:
  out = subprocess.run([sys.executable, str(TOOL), *map(str, argv)], capture_output=True, text=True)
  assert out.returncode == 0, out.stderr
  return out.stdout


def test_a_shipped_run_has_its_compact_checkpoint_and_a_matching_onnx(tmp_path):
  train_cli.main(["task=Cartpole", f"log_root={tmp_path / 'logs'}", "agent.max_iterations=2", "scene.num_envs=4",
                  "agent.num_steps_per_env=4", "device=cpu", "onnx=false",
                  "agent.actor.hidden_dims=[64,64]"])  # matrices large enough to be stored int8
  (run,) = (tmp_path / "logs").glob("*/*")
  dest = tmp_path / "shipped"
  printed = _ship(run, dest)
  assert "policy.onnx" in printed
  assert sorted(p.name for p in dest.iterdir()) == ["config.json", "learning_curve.csv", "model_1.pt", "policy.onnx",
                                                    "task.json"]
  assert torch.load(dest / "model_1.pt", weights_only=False)[COMPACT_KEY]  # int8 weight matrices

  checkpoint, info = load_run("checkpoint", str(dest))
  # the training machine's world count stays in config.json only; the other settings travel
  assert json.loads((run / "task.json").read_text())["overrides"][:2] == ["agent.max_iterations=2", "scene.num_envs=4"]
  assert "scene.num_envs=4" not in info["overrides"] and "agent.max_iterations=2" in info["overrides"]
  cfg = build_task_cfg(info["task"], info["overrides"] + ["device=cpu", "scene.num_envs=3"])
  env = ManagerBasedRlEnv(cfg)
  vec_env, policy = load_policy(env, cfg, checkpoint, info)
  obs = vec_env.get_observations()
  meta = read_metadata(dest / "policy.onnx")
  flat = torch.cat([obs[g["group"]] for g in meta["observation"]], dim=-1).numpy()
  with torch.inference_mode():
    expected = policy(obs).numpy()
  np.testing.assert_allclose(run_onnx(dest / "policy.onnx", flat), expected, atol=1e-5, rtol=1e-5)

  bad = tmp_path / "bad_run"  # a run whose newest checkpoint is corrupted: refused, the shipped folder untouched
  shutil.copytree(run, bad)
  (bad / "model_2.pt").write_bytes(b"truncated")
  out = subprocess.run([sys.executable, str(TOOL), str(bad), str(dest)], capture_output=True, text=True)
  assert out.returncode == 1 and out.stderr.strip().startswith("error: ") and "model_2.pt" in out.stderr
  assert sorted(p.name for p in dest.glob("*.pt")) == ["model_1.pt"] and (dest / "policy.onnx").is_file()

  _ship("--no-onnx", run, dest)  # shipping again without an export leaves no export of an older checkpoint
  assert not (dest / "policy.onnx").exists() and (dest / "model_1.pt").is_file()


def test_an_actor_only_run_plays_and_starts_a_new_run_with_a_fresh_critic(tmp_path, capsys):
  """A finished stage shipped without its critic (--actor-only): what distillation, evaluation and export
  read is there, and init= from it loads the actor and says the critic starts fresh."""
  logs = tmp_path / "logs"
  tiny = ["scene.num_envs=4", "agent.num_steps_per_env=4", "device=cpu", "onnx=false"]
  train_cli.main(["task=Cartpole", f"log_root={logs}", "agent.max_iterations=1", *tiny])
  (run,) = logs.glob("*/*")
  dest = tmp_path / "shipped"
  _ship("--actor-only", "--no-onnx", run, dest)
  saved = torch.load(dest / "model_0.pt", weights_only=False)
  assert "actor_state_dict" in saved and "critic_state_dict" not in saved
  capsys.readouterr()
  train_cli.main(["task=Cartpole", f"log_root={tmp_path / 'again'}", f"init={dest}", "agent.max_iterations=1", *tiny])
  assert "initialized actor (the checkpoint holds no critic: it starts fresh)" in capsys.readouterr().out
