"""HandGraspTracking: the hand library with the demonstrations' bottle, the bottle written from the clip,
and the fingertip-force term that pays a grip."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.mdp.clip_reset import write_clip_state
from coordex.mdp.hand_tracking import KinematicRootActionCfg
from coordex.motion.clip import load_clip
from coordex_tasks.robots import WUJI
from coordex_tasks.tracking_hand.hand_library import PARKED_BELOW, build_hand_library

DEMO = sorted((Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab").glob("*.npz"))[0]


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
  out = tmp_path_factory.mktemp("hand_grasp")
  build_hand_library(DEMO, out, seed=0, speeds=(1.0,), synthetic=1, synthetic_s=(3.0, 3.0), objects=True)
  return out


@pytest.fixture(scope="module")
def env(library) -> ManagerBasedRlEnv:
  cfg = make_task_cfg("HandGraspTracking")
  cfg.device = "cpu"
  cfg.scene.num_envs = 2
  cfg.commands.motion.motions = str(library)
  cfg.events.reference_state.params = {"command": "motion"}  # exact
  return ManagerBasedRlEnv(cfg)


def test_library_keeps_the_demonstrations_bottle_and_parks_it_in_synthetic_clips(library, tmp_path):
  demo, synthetic = load_clip(library / "hand_000.npz"), load_clip(library / "hand_001.npz")
  recorded = load_clip(DEMO, fps=60).objects["bottle"].root
  np.testing.assert_allclose(demo.objects["bottle"].root.pos, recorded.pos, atol=1e-6)
  np.testing.assert_allclose(demo.objects["bottle"].root.quat, recorded.quat, atol=1e-6)
  parked = synthetic.objects["bottle"].root
  np.testing.assert_allclose(parked.pos[:, 2], synthetic.robot.root.pos[0, 2] - PARKED_BELOW, atol=1e-6)
  assert np.ptp(parked.pos, axis=0).max() == 0.0 and not parked.lin_vel.any()
  assert json.loads((library / "library.json").read_text())["objects"] == ["bottle"]
  build_hand_library(DEMO, tmp_path, seed=0, speeds=(1.0,), synthetic=0)
  assert load_clip(tmp_path / "hand_000.npz").objects == {}


def _behind(env) -> torch.Tensor:
  """The bottle's clip position at the frame the last step reached (the command shows the next one)."""
  cmd = env.command_manager.terms["motion"]
  rows = cmd.library.rows(cmd.clip, (cmd.frame - 1).clamp(min=0))
  return cmd.library.objects["bottle"]["root_pos"][rows]


def test_the_bottle_follows_its_clip_like_the_wrist(env):
  env.reset(seed=0)
  bottle = env.scene["bottle"]
  a = bottle.root_qpos_adr
  zero = torch.zeros(env.num_envs, env.action_manager.action_dim)
  for _ in range(40):
    env.step(zero)
    # Within the sag of gravity over one control step (1.4 mm) and the fingers' pushes.
    assert torch.linalg.norm(env.sim.qpos[:, a : a + 3] - _behind(env), dim=1).max() < 3e-3


def test_an_object_the_library_lacks_is_refused(env):
  term = KinematicRootActionCfg(command="motion", object="fridge")
  with pytest.raises(ValueError, match="'fridge' is not a free object"):
    term.cls(env, term)


def _at_grasp(env, frames_before_end: int = 20) -> None:
  """Both worlds at a frame of the demonstration clip where its hand holds the bottle."""
  cmd = env.command_manager.terms["motion"]
  ids = torch.arange(env.num_envs)
  cmd.clip[:] = 0
  cmd.frame[:] = int(cmd.library.clip_length[0]) - frames_before_end
  write_clip_state(env, ids, cmd.library, cmd.rows)
  cmd.frame += 1
  env.sim.forward()
  env.state_cache.clear()


def test_the_force_term_pays_a_squeeze_and_not_an_open_hand(env):
  env.reset(seed=0)
  fingers = env.action_manager.terms["fingers"]
  default = env.scene["robot"].default_joint_pos[0, fingers.joint_index]
  forces = {}
  for name, values in (("open", {}), ("squeeze", WUJI.power_grasp)):
    _at_grasp(env)
    action = ((torch.as_tensor(WUJI.pose(values), dtype=torch.float32) - default) / fingers.scale).expand(env.num_envs, -1)
    force = env.cfg.rewards.grasp_force
    total = 0.0
    for _ in range(10):
      env.step(action)
      total += float(force.func(env, **force.params).mean())
    forces[name] = total / 10
  # The power grasp's targets lie past the bottle: every fingertip presses (the term clips at 2 N).
  assert forces["squeeze"] > 1.5 and forces["open"] < 0.05, forces
