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
from coordex.mdp import manipulation
from coordex.motion.clip import MotionFormatError, load_clip
from coordex_tasks.robots import WUJI
from coordex_tasks.tracking_hand.hand_library import PARKED_BELOW, build_hand_library

ASSETS = Path(__file__).resolve().parents[1] / "assets" / "demos"
DEMO = sorted((ASSETS / "walkgrab").glob("*.npz"))[0]
DEX3_DEMO = sorted((ASSETS / "walkgrab_dex3").glob("*.npz"))[0]


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
  out = tmp_path_factory.mktemp("hand_grasp")  # hand_000: the demonstration, hand_001: it at 1.25x, hand_002: synthetic
  build_hand_library(DEMO, out, seed=0, speeds=(1.0, 1.25), synthetic=1, synthetic_s=(3.0, 3.0), objects=True)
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
  demo, faster, synthetic = (load_clip(library / f"hand_00{k}.npz") for k in range(3))
  recorded = load_clip(DEMO, fps=60).objects["bottle"].root
  np.testing.assert_allclose(demo.objects["bottle"].root.pos, recorded.pos, atol=1e-6)
  np.testing.assert_allclose(demo.objects["bottle"].root.quat, recorded.quat, atol=1e-6)
  # Re-timed with its hand: same path, 1.25 times as fast.
  fast = faster.objects["bottle"].root
  assert faster.num_frames == faster.robot.root.pos.shape[0] < demo.num_frames
  np.testing.assert_allclose(fast.pos[0], recorded.pos[0], atol=1e-6)
  np.testing.assert_allclose(fast.pos[-1], recorded.pos[-1], atol=1e-2)  # its last frame falls just short of the end
  np.testing.assert_allclose(np.abs(fast.lin_vel).max(), 1.25 * np.abs(recorded.lin_vel).max(), rtol=0.15)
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
  _at_grasp(env, frames_before_end=100)  # in the carry: the bottle moves with the hand
  cmd, fingers = env.command_manager.terms["motion"], env.action_manager.terms["fingers"]
  default = env.scene["robot"].default_joint_pos[:, fingers.joint_index]
  a = env.scene["bottle"].root_qpos_adr
  start = env.sim.qpos[:, a : a + 3].clone()
  for _ in range(40):
    env.step((cmd.library.joint_pos[cmd.rows] - default) / fingers.scale)  # the fingers on their reference
    assert env.episode_length_buf.gt(0).all()  # still the same episodes
    # Within the sag of gravity over one control step (1.4 mm) and the fingers' pushes.
    assert torch.linalg.norm(env.sim.qpos[:, a : a + 3] - _behind(env), dim=1).max() < 3e-3
  assert torch.linalg.norm(env.sim.qpos[:, a : a + 3] - start, dim=1).min() > 0.02


def test_an_object_the_library_lacks_is_refused(env, tmp_path):
  term = KinematicRootActionCfg(command="motion", object="fridge")
  with pytest.raises(ValueError, match="'fridge' is not a free object"):
    term.cls(env, term)
  build_hand_library(DEMO, tmp_path / "plain", seed=0, speeds=(1.0,), synthetic=0)
  cfg = make_task_cfg("HandGraspTracking")
  cfg.device, cfg.scene.num_envs, cfg.commands.motion.motions = "cpu", 1, str(tmp_path / "plain")
  with pytest.raises(MotionFormatError, match="has no object 'bottle'.*objects=true"):
    ManagerBasedRlEnv(cfg)
  fridge = sorted((ASSETS / "openfridge").glob("*.npz"))[0]  # the fridge's door is hinged: not parked
  with pytest.raises(ValueError, match="free bodies only"):
    build_hand_library(fridge, tmp_path / "fridge", speeds=(1.0,), synthetic=1, objects=True)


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
  force = env.cfg.rewards.grasp_force
  tips, term = {}, {}
  for name, values in (("open", {}), ("squeeze", WUJI.power_grasp)):
    env.reset(seed=0)
    _at_grasp(env)
    action = ((torch.as_tensor(WUJI.pose(values), dtype=torch.float32) - default) / fingers.scale).expand(env.num_envs, -1)
    for _ in range(10):
      env.step(action)
    tips[name] = manipulation.fingertip_force_magnitudes(env, force.params["hand"].tip_sensors)
    term[name] = force.func(env, **force.params)
  # The power grasp's targets lie past the bottle: every fingertip presses; the open hand none.
  assert (tips["squeeze"] > 1.0).all() and (tips["open"] < 0.05).all(), tips
  torch.testing.assert_close(term["squeeze"], tips["squeeze"].clamp(max=2.0).mean(dim=1))
  assert (term["open"] < 0.05).all()


def test_the_grasp_chain_runs_on_the_cpu_and_its_prior_drops_into_walkgrab(library, tmp_path):
  """HandGraspTracking from the shipped grasp teacher, HandGraspPrior from that run, WalkGrab on its prior:
  two iterations each, the tiny configuration of the GPU chain."""
  from coordex.assets import resolve_asset_path
  from coordex.train.overrides import apply_overrides
  from coordex.train.runner import train

  tiny = ["scene.num_envs=2", "agent.max_iterations=2", "agent.num_steps_per_env=8", "device=cpu",
          f"commands.motion.motions={library}"]
  teacher = train(apply_overrides(make_task_cfg("HandGraspTracking"), tiny), tiny, log_root=tmp_path, export_onnx=False,
                  init=resolve_asset_path("policies/hand_grasp_tracking_wuji"))
  prior_overrides = [*tiny, f"agent.teacher={teacher}"]
  prior = train(apply_overrides(make_task_cfg("HandGraspPrior"), prior_overrides), prior_overrides, log_root=tmp_path)
  cfg = apply_overrides(make_task_cfg("WalkGrab"), ["scene.num_envs=1", "device=cpu", f"actions.hand.prior={prior}/prior"])
  env = ManagerBasedRlEnv(cfg)
  env.reset()
  env.step(torch.zeros(1, env.action_manager.action_dim))
  assert env.action_manager.terms["hand"].prior.spec.latent_dim == 12
  assert torch.isfinite(env.action_manager.terms["hand"].target).all()


def test_the_dex3_grasp_chain_runs_on_the_cpu_and_its_prior_drops_into_walkgrab_dex3(tmp_path):
  """HandGraspTrackingDex3 from the shipped Dex3-1 grasp teacher, HandGraspPriorDex3 from that run, WalkGrabDex3
  on its prior: two iterations each, on a Dex3-1 library with the bottle of a G1 + Dex3-1 demonstration."""
  from coordex.assets import resolve_asset_path
  from coordex.train.overrides import apply_overrides
  from coordex.train.runner import train
  from coordex_tasks.robots import DEX3

  library = tmp_path / "library"
  build_hand_library(DEX3_DEMO, library, seed=0, speeds=(1.0,), synthetic=1, synthetic_s=(3.0, 3.0), hand=DEX3,
                     objects=True)
  assert load_clip(library / "hand_000.npz").objects.keys() == {"bottle"}
  tiny = ["scene.num_envs=2", "agent.max_iterations=2", "agent.num_steps_per_env=8", "device=cpu",
          f"commands.motion.motions={library}"]
  teacher = train(apply_overrides(make_task_cfg("HandGraspTrackingDex3"), tiny), tiny, log_root=tmp_path,
                  export_onnx=False, init=resolve_asset_path("policies/hand_grasp_tracking_dex3"))
  prior_overrides = [*tiny, f"agent.teacher={teacher}"]
  prior = train(apply_overrides(make_task_cfg("HandGraspPriorDex3"), prior_overrides), prior_overrides,
                log_root=tmp_path)
  cfg = apply_overrides(make_task_cfg("WalkGrabDex3"), ["scene.num_envs=1", "device=cpu",
                                                       f"actions.hand.prior={prior}/prior"])
  env = ManagerBasedRlEnv(cfg)
  env.reset()
  env.step(torch.zeros(1, env.action_manager.action_dim))
  hand = env.action_manager.terms["hand"]
  assert hand.prior.spec.latent_dim == 12 and hand.target.shape == (1, len(DEX3.joint_names))
  assert torch.isfinite(hand.target).all()
