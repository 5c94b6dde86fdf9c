"""Task registry, CLI argument handling, device choice, entity files and checkpoint compatibility."""

from __future__ import annotations

import json
import re
import sys
import types
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import pytest
import torch

from coordex.cli.args import build_task_cfg, split_args
from coordex.envs import ManagerBasedRlEnv, list_tasks, make_task_cfg, task_cfg_class
from coordex.envs import registry as registry_module
from coordex.scene import EntityCfg
from coordex.train.checkpoint import (
  check_compatible,
  latest_checkpoint,
  read_run_info,
  write_run_files,
)
from coordex_tasks.cartpole import CartpoleCfg


@dataclass
class MyCartpole(CartpoleCfg, task="TestCartpoleVariant"):
  episode_length_s: float = 2.5


@pytest.fixture
def no_gpu(monkeypatch):
  """Behave as on a machine without CUDA, whatever this one has."""
  monkeypatch.setattr(torch.cuda, "is_available", lambda: False)


@pytest.fixture
def scratch_tasks():
  """Task names registered inside a test are removed afterwards, so later tests see the usual list."""
  list_tasks()  # import the bundled tasks first: a snapshot without them would unregister them for good
  before = dict(registry_module._TASKS)
  yield
  registry_module._TASKS.clear()
  registry_module._TASKS.update(before)


# --------------------------------------------------------------------------------------------------
# registry


def test_subclass_with_task_name_is_registered():
  assert "TestCartpoleVariant" in list_tasks()
  assert "Cartpole" in list_tasks()
  assert task_cfg_class("TestCartpoleVariant") is MyCartpole
  cfg = make_task_cfg("TestCartpoleVariant")
  assert type(cfg) is MyCartpole
  assert cfg.episode_length_s == 2.5
  assert make_task_cfg("Cartpole").episode_length_s == 5.0, "the parent keeps its own default"
  assert MyCartpole.task_name == "TestCartpoleVariant"
  assert "coordex/TestCartpoleVariant-v0" in gym.registry


def test_make_task_cfg_returns_fresh_instances():
  a, b = make_task_cfg("TestCartpoleVariant"), make_task_cfg("TestCartpoleVariant")
  a.scene.num_envs = 3
  a.rewards.alive.weight = 9.0
  assert b.scene.num_envs == 64 and b.rewards.alive.weight == 1.0


def test_gymnasium_entry_builds_the_variant():
  cfg = make_task_cfg("TestCartpoleVariant")
  cfg.scene.num_envs = 2
  env = gym.make("coordex/TestCartpoleVariant-v0", cfg=cfg, disable_env_checker=True)
  assert isinstance(env.unwrapped, ManagerBasedRlEnv)
  assert env.unwrapped.num_envs == 2
  assert env.unwrapped.max_episode_length_s == 2.5


def test_same_name_from_another_class_raises(scratch_tasks):
  with pytest.raises(ValueError, match="'TestCartpoleVariant' is already registered"):

    @dataclass
    class Impostor(CartpoleCfg, task="TestCartpoleVariant"):
      decimation: int = 3

  assert task_cfg_class("TestCartpoleVariant") is MyCartpole


def _declare_in_module(monkeypatch, module_name: str, task: str) -> type:
  module = types.ModuleType(module_name)
  # dataclass resolves string annotations through sys.modules[cls.__module__].
  monkeypatch.setitem(sys.modules, module_name, module)
  module.__dict__.update(dataclass=dataclass, CartpoleCfg=CartpoleCfg)
  source = f"@dataclass\nclass Variant(CartpoleCfg, task={task!r}):\n  decimation: int = 3\n"
  exec(compile(source, f"<{module_name}>", "exec"), module.__dict__)
  return module.Variant


# Two task packages that both declare `class Variant(..., task="X")` must clash too: the duplicate
# check has to compare the module, not just the class's qualified name.
def test_same_name_from_same_named_class_in_another_module_raises(scratch_tasks, monkeypatch):
  first = _declare_in_module(monkeypatch, "test_pkg_a.tasks", "TestQualnameClash")
  assert task_cfg_class("TestQualnameClash") is first
  with pytest.raises(ValueError, match="already registered"):
    _declare_in_module(monkeypatch, "test_pkg_b.tasks", "TestQualnameClash")
  assert task_cfg_class("TestQualnameClash") is first


def test_unknown_task_lists_registered_tasks():
  with pytest.raises(KeyError, match="unknown task 'NoSuchTask'") as err:
    make_task_cfg("NoSuchTask")
  assert "Cartpole" in str(err.value) and "TestCartpoleVariant" in str(err.value)


# --------------------------------------------------------------------------------------------------
# CLI


def test_split_args_separates_options_from_overrides():
  found, overrides = split_args(
    ["task=Cartpole", "scene.num_envs=8", "log_root=/tmp/x=y", "sim.solver=cg"],
    {"task": None, "log_root": "logs", "onnx": "true"},
  )
  assert found == {"task": "Cartpole", "log_root": "/tmp/x=y", "onnx": "true"}
  assert overrides == ["scene.num_envs=8", "sim.solver=cg"]


def test_split_args_rejects_argument_without_equals():
  with pytest.raises(SystemExit, match="'Cartpole' is not name=value") as err:
    split_args(["Cartpole"], {"task": None})
  assert "task" in str(err.value)


def test_split_args_help_exits_cleanly():
  with pytest.raises(SystemExit) as err:
    split_args(["task=Cartpole", "--help"], {"task": None})
  assert err.value.code == 0


def test_build_task_cfg_without_cuda_picks_cpu_and_caps_worlds(no_gpu, capsys):
  cfg = build_task_cfg("G1Velocity", ["sim.solver=cg"])
  assert cfg.device == "cpu"
  assert make_task_cfg("G1Velocity").scene.num_envs > cfg.cpu_num_envs
  assert cfg.scene.num_envs == cfg.cpu_num_envs == 16
  assert cfg.sim.solver == "cg"
  # A task may choose its own cpu world count (the cart-pole keeps its 64).
  assert build_task_cfg("Cartpole", []).scene.num_envs == 64
  assert "no CUDA GPU" in capsys.readouterr().err


@pytest.mark.parametrize("num_envs", [8, 32])
def test_build_task_cfg_keeps_given_num_envs_on_cpu(no_gpu, num_envs):
  cfg = build_task_cfg("Cartpole", [f"scene.num_envs={num_envs}"])
  assert cfg.device == "cpu"
  assert cfg.scene.num_envs == num_envs


def test_build_task_cfg_with_gpu_does_not_cap(monkeypatch):
  monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
  cfg = build_task_cfg("Cartpole", [])
  assert cfg.device == "cuda:0"
  assert cfg.scene.num_envs == 64


@pytest.mark.parametrize(
  "task, overrides, match",
  [
    (None, [], "give task=NAME; registered tasks: .*Cartpole"),
    ("NoSuchTask", [], "unknown task 'NoSuchTask'"),
    ("Cartpole", ["scene.num_env=4"], "error: unknown key 'scene.num_env'"),
    ("Cartpole", ["sim.timestep=-1"], "error: sim.timestep must be positive"),
  ],
)
def test_build_task_cfg_bad_input_exits_with_message(no_gpu, task, overrides, match):
  with pytest.raises(SystemExit, match=match):
    build_task_cfg(task, overrides)


def test_cuda_device_without_gpu_is_refused_by_the_cli_and_by_the_env(no_gpu):
  with pytest.raises(SystemExit, match="error: device='cuda' was asked for, but torch sees no CUDA GPU"):
    build_task_cfg("Cartpole", ["device=cuda", "scene.num_envs=2"])
  cfg = make_task_cfg("Cartpole")  # a config built in code meets the same check when its env is built
  cfg.device, cfg.scene.num_envs = "cuda", 2
  with pytest.raises(RuntimeError, match="device='cuda' was asked for, but torch sees no CUDA GPU"):
    ManagerBasedRlEnv(cfg)


def test_missing_entity_file_names_the_path(tmp_path):
  missing = tmp_path / "robots" / "nope.xml"
  with pytest.raises(FileNotFoundError, match=re.escape(str(missing))):
    EntityCfg(xml_path=missing).load_spec()
  cfg = make_task_cfg("Cartpole")
  cfg.scene.num_envs = 2
  cfg.scene.entities["cartpole"].xml_path = str(missing)
  with pytest.raises(FileNotFoundError, match=re.escape(str(missing))):
    ManagerBasedRlEnv(cfg)


def test_entity_needs_exactly_one_source():
  with pytest.raises(ValueError, match="exactly one of xml_path or spec_fn"):
    EntityCfg().load_spec()


# --------------------------------------------------------------------------------------------------
# checkpoints


RUN_INFO = {
  "task": "Cartpole", "overrides": ["scene.num_envs=8"], "obs_dims": {"actor": 4, "critic": 4}, "action_dim": 1
}


def test_check_compatible_accepts_the_same_env():
  assert check_compatible(RUN_INFO, {"actor": 4, "critic": 4}, 1, "Cartpole") is None


def test_check_compatible_refuses_another_task():
  with pytest.raises(ValueError, match="trained on task 'Cartpole', not 'TestCartpoleVariant'"):
    check_compatible(RUN_INFO, {"actor": 4, "critic": 4}, 1, "TestCartpoleVariant")


@pytest.mark.parametrize(
  "obs_dims, action_dim",
  [({"actor": 6, "critic": 4}, 1), ({"actor": 4}, 1), ({"actor": 4, "critic": 4}, 2)],
)
def test_check_compatible_refuses_other_sizes(obs_dims, action_dim):
  with pytest.raises(ValueError, match=r"do not match this env.*scene.num_envs=8"):
    check_compatible(RUN_INFO, obs_dims, action_dim, "Cartpole")


def test_run_files_round_trip(tmp_path):
  cfg = make_task_cfg("Cartpole")
  obs_dims = {"actor": 4, "critic": 4}
  write_run_files(tmp_path, "Cartpole", ["scene.num_envs=8"], cfg, obs_dims, 1)
  for iteration in (2, 9, 10):
    (tmp_path / f"model_{iteration}.pt").write_bytes(b"")
  checkpoint = latest_checkpoint(tmp_path)
  assert checkpoint.name == "model_10.pt", "iterations compare as numbers, not strings"
  info = read_run_info(checkpoint)
  assert info["overrides"] == ["scene.num_envs=8"]
  check_compatible(info, obs_dims, 1, "Cartpole")
  resolved = json.loads((tmp_path / "config.json").read_text())
  assert resolved["rewards"]["alive"]["func"] == "coordex.mdp.rewards:is_alive"
  assert resolved["scene"]["num_envs"] == 64


def test_read_run_info_without_task_file(tmp_path):
  with pytest.raises(FileNotFoundError, match="task.json"):
    read_run_info(tmp_path / "model_1.pt")
  with pytest.raises(FileNotFoundError, match="no model_<iteration>.pt"):
    latest_checkpoint(Path(tmp_path))
