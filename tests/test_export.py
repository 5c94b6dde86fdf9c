"""The ONNX export is one file with a free batch size, computes the policy, and carries what a
robot-side runner needs; run files carry no absolute asset paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from coordex.assets import assets_dir
from coordex.cli import train as train_cli
from coordex.cli.args import build_task_cfg, load_run
from coordex.envs import ManagerBasedRlEnv
from coordex.train.export import onnx_module, read_metadata, run_onnx
from coordex.train.play import load_policy

POLICIES = Path(__file__).resolve().parents[1] / "assets" / "policies"


def test_export_is_self_contained_batched_and_described(tmp_path):
  train_cli.main(["task=G1Velocity", f"log_root={tmp_path}", "agent.max_iterations=1", "scene.num_envs=4",
                  "agent.num_steps_per_env=4", "device=cpu"])
  (run,) = (tmp_path / "g1_velocity").iterdir()
  exported = run / "exported"
  assert sorted(p.name for p in exported.iterdir()) == ["policy.onnx"]  # no policy.onnx.data beside it
  meta = read_metadata(exported / "policy.onnx")
  assert meta["task"] == "G1Velocity" and meta["control_rate_hz"] == 60.0
  (legs,) = [a for a in meta["actions"] if a["width"] > 0]
  assert legs["width"] == 15 and len(legs["joint_names"]) == 15 and len(legs["offset"]) == 15
  widths = sum(t["width"] for g in meta["observation"] for t in g["terms"])
  assert any(a["name"].endswith("left_knee_joint") and a["stiffness"] > 0 for a in meta["actuators"])

  checkpoint, info = load_run("checkpoint", str(run))
  cfg = build_task_cfg(info["task"], info["overrides"] + ["device=cpu", "scene.num_envs=3"])
  env = ManagerBasedRlEnv(cfg)
  vec_env, policy = load_policy(env, cfg, checkpoint, info)
  obs = vec_env.get_observations()
  flat = torch.cat([obs[g["group"]] for g in meta["observation"]], dim=-1)
  assert flat.shape[1] == widths
  with torch.inference_mode():
    expected = policy(obs).numpy()
  np.testing.assert_allclose(run_onnx(exported / "policy.onnx", flat.numpy()), expected, atol=1e-5, rtol=1e-5)
  assert "DequantizeLinear" not in _ops(exported / "policy.onnx")  # trained float weights stay float32

  root = str(assets_dir().resolve())
  for name in ("task.json", "config.json"):
    assert root not in (run / name).read_text()
  assert '"assets/' in (run / "config.json").read_text()  # the robot's files, relative to the package


def test_a_shipped_checkpoint_exports_without_training(tmp_path):
  from coordex.cli import play as play_cli

  out = tmp_path / "walk.onnx"
  play_cli.main([f"checkpoint={POLICIES / 'g1_velocity'}", f"onnx={out}", "device=cpu"])
  meta = read_metadata(out)
  assert meta["task"] == "G1Velocity" and sorted(p.name for p in tmp_path.iterdir()) == ["walk.onnx"]
  obs = np.zeros((2, sum(t["width"] for g in meta["observation"] for t in g["terms"])), np.float32)
  assert run_onnx(out, obs).shape == (2, 15)


def _ops(path) -> set[str]:
  import onnx

  return {n.op_type for n in onnx.load(str(path)).graph.node}


def test_a_compact_checkpoint_exports_its_int8_weights_exactly(tmp_path):
  """The shipped hand teacher's weight matrices are int8 times row scales: the file stores them that
  way, a quarter of float32, and computes the checkpoint's actions."""
  import onnx
  from onnx import numpy_helper

  from coordex.train.compact import read_checkpoint
  from coordex.train.play import export_checkpoint

  from coordex_tasks.tracking_hand.hand_library import build_hand_library

  library = tmp_path / "hand"  # a small library of the kind the teacher tracks (demos/hand_grasp is not shipped)
  build_hand_library(Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab" / "walkgrab_s0_000.npz",
                     library, seed=0, speeds=(1.0,), synthetic=1, synthetic_s=(3.0, 3.0), objects=True)
  checkpoint, info = load_run("checkpoint", str(POLICIES / "hand_grasp_tracking_wuji"))
  cfg = build_task_cfg(info["task"], info["overrides"] + ["device=cpu", "scene.num_envs=3",
                                                          f"commands.motion.motions={library}"])
  out = export_checkpoint(cfg, checkpoint, info, tmp_path / "hand.onnx")
  model = onnx.load(str(out))
  dequantized = [n for n in model.graph.node if n.op_type == "DequantizeLinear"]
  actor = read_checkpoint(checkpoint)["actor_state_dict"]
  matrices = [v for v in actor.values() if v.dim() == 2 and v.numel() > 1024]
  assert len(dequantized) == len(matrices) == 4
  stored = {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}
  for node in dequantized:
    values, scale = stored[node.input[0]], stored[node.input[1]]
    (axis,) = [a.i for a in node.attribute if a.name == "axis"]
    assert values.dtype == np.int8
    weight = values.astype(np.float32) * np.expand_dims(scale, 1 - axis)
    assert any(np.array_equal(weight if axis == 0 else weight.T, m.numpy()) or np.array_equal(weight, m.numpy().T)
               for m in matrices)
  assert out.stat().st_size < 0.3 * 4 * sum(v.numel() for v in actor.values())

  env = ManagerBasedRlEnv(cfg)
  vec_env, policy = load_policy(env, cfg, checkpoint, info)
  obs = vec_env.get_observations()
  groups = [g["group"] for g in read_metadata(out)["observation"]]
  with torch.inference_mode():
    expected = policy(obs).numpy()
  flat = torch.cat([obs[g] for g in groups], dim=-1).numpy()
  np.testing.assert_allclose(run_onnx(out, flat), expected, atol=1e-5, rtol=1e-5)


def test_the_exportable_form_is_taken_with_or_without_the_verbose_argument():
  # rsl-rl 5.5.1's MLPModel.as_onnx(verbose) has no default; 5.5.2's as_onnx() takes no argument.
  class Needs(torch.nn.Module):
    def as_onnx(self, verbose):
      assert verbose is False
      return torch.nn.Linear(2, 1)

  class Takes(torch.nn.Module):
    def as_onnx(self):
      return torch.nn.Linear(2, 1)

  for policy in (Needs(), Takes()):
    module = onnx_module(policy)
    assert isinstance(module, torch.nn.Linear) and not module.training and module.weight.device.type == "cpu"
