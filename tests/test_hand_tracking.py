"""HandTracking on the cpu: the wrist follows the reference, exact init scores full tracking, the
group terminations wait out the warm-up and tighten, and the task trains end to end."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.mdp import hand_tracking as hand
from coordex.train.runner import train
from coordex_tasks.tracking_hand.hand_library import build_hand_library
from coordex_tasks.tracking_hand.hand_tracking_env_cfg import KEYPOINTS
from reset_forward_check import assert_kinematics_reset_observes_as_full_forward

DEMO = sorted((Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab").glob("*.npz"))[0]


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
  out = tmp_path_factory.mktemp("hand")
  build_hand_library(DEMO, out, seed=0, speeds=(1.0,), synthetic=1, synthetic_s=(3.0, 3.0))
  return out


def _cfg(library: Path, num_envs: int = 2):
  cfg = make_task_cfg("HandTracking")
  cfg.device = "cpu"
  cfg.scene.num_envs = num_envs
  cfg.commands.motion.motions = str(library)
  return cfg


@pytest.fixture(scope="module")
def env(library) -> ManagerBasedRlEnv:
  cfg = _cfg(library)
  cfg.events.reference_state.params = {"command": "motion"}  # exact
  return ManagerBasedRlEnv(cfg)


def _behind(env, names):
  """Keypoints against the frame one behind the command's: the target of the step just taken (the
  command advanced after it) or, right after a reset, the written frame."""
  cmd = env.command_manager.terms["motion"]
  cmd.frame -= 1
  out = hand.keypoints(env, names)
  cmd.frame += 1
  return out


def test_exact_init_tracks_every_keypoint_and_the_wrist_follows_the_reference(env):
  env.reset(seed=0)
  ref, robot = _behind(env, KEYPOINTS)
  assert torch.linalg.norm(ref - robot, dim=-1).max() < 1e-5
  cmd = env.command_manager.terms["motion"]
  cmd.frame -= 1
  for name in ("thumb_tip", "index_tip", "level1", "level2"):
    cfg = getattr(env.cfg.rewards, name)
    torch.testing.assert_close(cfg.func(env, **cfg.params), torch.ones(2), atol=1e-3, rtol=0)
  cmd.frame += 1
  assert env.observation_manager.group_dims == {"actor": 186, "critic": 249}
  zero = torch.zeros(env.num_envs, env.action_manager.action_dim)
  for _ in range(30):
    env.step(zero)
    ref, robot = _behind(env, ("right_palm_link",))
    assert torch.linalg.norm(ref - robot, dim=-1).max() < 1e-3  # the kinematic wrist lands on each frame


def test_group_error_waits_for_the_warmup_and_tightens(env):
  term = env.termination_manager
  check = next(t for t in term.terms if t.name == "keypoint_error")
  instance = check._instance
  assert float(instance.scale(128000.0)) == pytest.approx(1.0, abs=1e-3) or instance.count > 0
  instance.count.fill_(128000.0)
  assert float(instance.scale(128000.0)) == pytest.approx(0.7 + 0.3 * math.exp(-5.0))
  env.reset(seed=1)
  robot = env.scene["robot"]
  env.sim.qpos[:, robot.joint_qpos_adr[:4]] += 0.8  # bend the thumb far off the reference
  env.sim.forward()
  env.state_cache.clear()
  groups = env.cfg.terminations.keypoint_error.params["groups"]
  env.episode_length_buf[:] = 5
  assert not instance(env, groups=groups, warmup=20).any()
  env.episode_length_buf[:] = 25
  assert instance(env, groups=groups, warmup=20).all()


def test_hand_tracking_trains_end_to_end_on_the_cpu(library, tmp_path):
  cfg = _cfg(library, num_envs=4)
  cfg.agent.max_iterations = 2
  cfg.agent.num_steps_per_env = 8
  run = train(cfg, [], log_root=tmp_path, export_onnx=False)
  saved = torch.load(run / "model_1.pt", weights_only=False)
  assert saved["actor_state_dict"]["mlp.0.weight"].shape == (1024, 186)
  # coordex-eval reports the keypoint errors per episode, in millimetres.
  from coordex.train.checkpoint import read_run_info
  from coordex.train.evaluate import evaluate

  cfg.episode_length_s = 0.5
  result = evaluate(cfg, run / "model_1.pt", read_run_info(run / "model_1.pt"), episodes=4)
  assert result.episodes >= 4
  assert {"fingertips_mm", "thumb_tip_mm", "palm_mm", "level2_mm"} <= set(result.metrics)
  assert 0.0 <= result.metrics["palm_mm"] < 1.0  # the wrist is kinematic: only the fingers miss
  assert result.metrics["fingertips_mm"] > result.metrics["palm_mm"]


def test_evaluation_reports_each_clips_episodes_and_completion(library, capsys):
  """Per-clip completion (the teacher goal is >= 95% on every clip) adds up to the overall failure rate;
  a long evaluation says how far it is."""
  from coordex.train.evaluate import evaluate

  cfg = _cfg(library, num_envs=4)
  cfg.episode_length_s = 1.0
  # zero finger actions: some clips fail their keypoint checks
  result = evaluate(cfg, None, None, episodes=12, progress_every_s=0.0)
  lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("evaluating: ")]
  counts = [int(line.split()[1]) for line in lines]
  assert lines and counts == sorted(counts) and counts[0] == 0 and counts[-1] < result.ended
  # Once 12 have started, the line says which step the last of them started in (the rollout waits for it).
  assert "the last of the first 12 to start began in step" in lines[-1]
  assert result.episodes == 12 and result.ended >= 12
  assert result.failure_rate > 0
  files = sorted(p.name for p in library.glob("*.npz"))
  assert sorted(result.clips) == files
  assert sum(c["episodes"] for c in result.clips.values()) == result.episodes
  failed = sum(c["episodes"] * (1 - c["completion"]) for c in result.clips.values() if c["episodes"])
  assert failed == pytest.approx(result.failure_rate * result.episodes)


def test_videos_draw_the_reference_as_a_ghost_on_the_hand(library):
  from coordex.utils.render import GHOST_RGBA, WorldRenderer

  env = ManagerBasedRlEnv(_cfg(library, num_envs=1))
  try:
    env.reset()
    plain, ghosted = WorldRenderer(env, ghost=False), WorldRenderer(env)
    image, ghost_image = plain.render(), ghosted.render()
    import mujoco

    drawn = plain.renderer.scene.ngeom
    hand_geoms = sum(plain.renderer.scene.geoms[k].objtype == mujoco.mjtObj.mjOBJ_GEOM for k in range(drawn))
    added = [ghosted.renderer.scene.geoms[k].rgba for k in range(drawn, ghosted.renderer.scene.ngeom)]
    ghost = [c for c in added if np.allclose(c, GHOST_RGBA)]
    assert hand_geoms > 20 and len(ghost) == hand_geoms  # every geom of the hand once more, in the ghost's colour
    assert all(c[3] == 0 for c in added if not np.allclose(c, GHOST_RGBA))  # anything else added is invisible
    green = lambda im: ((im[..., 1].astype(int) - im[..., 0]) > 40).sum()  # noqa: E731
    assert green(ghost_image) > green(image) + 100  # the ghost tints the hand green
    plain.close()
    ghosted.close()
  finally:
    env.close()


def test_the_kinematics_pass_after_a_reset_observes_what_a_full_forward_observes(library):
  # HandTracking runs only kinematics after resets (sim.reset_forward): every observation it reads of
  # the written state must come out as after MuJoCo's full forward; the critic's
  # group is the actor's terms without noise, and more.
  assert_kinematics_reset_observes_as_full_forward(ManagerBasedRlEnv(_cfg(library, num_envs=4)), torch.tensor([0, 2]))
