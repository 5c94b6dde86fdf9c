"""Latent-prior distillation: the KL schedule, the smoothness mask, batch accounting, a frozen teacher,
and the BodyPrior / HandPrior stages end to end on the cpu from the shipped teachers."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from rsl_rl.models import MLPModel
from rsl_rl.storage import RolloutStorage

from coordex.envs import make_task_cfg
from coordex.train.compact import read_checkpoint
from coordex.priors.latent_vae import LatentVae
from coordex.train.runner import IncompatibleInit, train
from coordex.priors.distillation import VaeDistillation, gradient_groups, kl_weight_at, smoothness

ASSETS = Path(__file__).resolve().parents[1] / "assets"


def test_kl_weight_holds_then_falls_linearly_then_holds():
  w, u = (1e-3, 1e-4), (15000, 20000)
  assert kl_weight_at(0, w, u) == 1e-3 and kl_weight_at(15000, w, u) == 1e-3
  assert kl_weight_at(17500, w, u) == pytest.approx(5.5e-4)
  assert kl_weight_at(20000, w, u) == 1e-4 and kl_weight_at(10**6, w, u) == 1e-4


def test_every_batch_is_in_a_gradient_group():
  assert gradient_groups(120, 16) == [16] * 7 + [8]  # rsl-rl would drop the last 8
  assert gradient_groups(120, 15) == [15] * 8
  assert gradient_groups(5, 16) == [5]


def test_smoothness_skips_pairs_across_an_episode_end():
  mu_prev = torch.tensor([[0.0, 0.0], [1.0, 1.0], [5.0, 5.0]])
  mu = torch.tensor([[1.0, 0.0], [1.0, 3.0], [0.0, 0.0]])
  dones = torch.tensor([[0], [0], [1]], dtype=torch.uint8)  # world 2 started a new episode
  assert smoothness(mu, mu_prev, dones).item() == pytest.approx((1.0 + 4.0) / 2)
  assert smoothness(mu, None, None).item() == 0.0


def _obs(n: int, gen: torch.Generator) -> TensorDict:
  return TensorDict({"goal": torch.randn(n, 5, generator=gen), "prior": torch.randn(n, 7, generator=gen),
                     "actor": torch.randn(n, 12, generator=gen)}, batch_size=[n])


def _algorithm(steps: int = 10, gradient_length: int = 4, epochs: int = 3):
  gen = torch.Generator().manual_seed(0)
  obs = _obs(6, gen)
  groups = {"student": ["goal", "prior"], "teacher": ["actor"]}
  student = LatentVae(obs, groups, "student", 3, latent_dim=4, prior_obs_groups=("prior",), hidden_dims=(16,))
  teacher = MLPModel(obs, groups, "teacher", 3, hidden_dims=(16,), obs_normalization=True)
  storage = RolloutStorage("distillation", 6, steps, obs, [3], "cpu")
  alg = VaeDistillation(student, teacher, storage, num_learning_epochs=epochs, gradient_length=gradient_length,
                        learning_rate=1e-3, kl_weight=(1e-2, 1e-3), kl_anneal_updates=(0, 10))
  alg.teacher_loaded = True
  for step in range(steps):
    o = _obs(6, gen)
    alg.act(o)
    alg.process_env_step(o, torch.zeros(6), (torch.arange(6) == step % 6).long(), {})
  return alg


def test_an_update_steps_every_group_and_leaves_the_teacher_frozen():
  alg = _algorithm(steps=10, gradient_length=4, epochs=3)
  teacher_before = {k: v.clone() for k, v in alg.teacher.state_dict().items()}
  student_before = {k: v.clone() for k, v in alg.student.state_dict().items()}
  out = alg.update()
  assert out["batches"] == 30 and out["optimizer_steps"] == len(gradient_groups(30, 4)) == 8
  assert out["kl_weight"] == pytest.approx(1e-2)  # the weight of update 0
  assert alg.kl_weight == pytest.approx(1e-2 - 9e-4)  # one update later, one tenth of the way down
  for k, v in alg.teacher.state_dict().items():
    assert torch.equal(v, teacher_before[k]), f"teacher {k} changed"
  changed = [k for k, v in alg.student.state_dict().items() if not torch.equal(v, student_before[k])]
  assert any(k.startswith("decoder") for k in changed) and any(k.startswith("prior") for k in changed)
  assert any(k.startswith("obs_normalizer") for k in changed)  # updated once, from the rollout


def test_zero_residual_decodes_the_prior_mean():
  gen = torch.Generator().manual_seed(1)
  obs = _obs(4, gen)
  vae = LatentVae(obs, {"student": ["goal", "prior"]}, "student", 3, latent_dim=4, hidden_dims=(16,)).eval()
  with torch.no_grad():
    prop = vae.obs_normalizer(torch.cat([obs["goal"], obs["prior"]], dim=-1))[:, 5:]  # the prior group's columns
    mu_p, _ = vae.prior(prop).chunk(2, dim=-1)
    expected = vae.decoder(torch.cat([prop, mu_p], dim=-1))
    torch.testing.assert_close(vae.prior_action(obs), expected, rtol=0, atol=0)
    torch.testing.assert_close(vae.prior_action(obs, torch.zeros(4, 4)), expected, rtol=0, atol=0)


def _tiny(task: str, tmp_path: Path, extra=()) -> list[str]:
  return ["scene.num_envs=2", "agent.max_iterations=2", "agent.num_steps_per_env=8", "agent.save_interval=1",
          "device=cpu", *extra]


def _cfg(task: str, overrides: list[str]):
  from coordex.train.overrides import apply_overrides

  return apply_overrides(make_task_cfg(task), overrides)


def test_body_prior_distills_the_shipped_teacher_and_resumes(tmp_path):
  overrides = _tiny("BodyPrior", tmp_path)
  run = train(_cfg("BodyPrior", overrides), overrides, log_root=tmp_path)
  saved = torch.load(run / "model_1.pt", weights_only=False)
  assert saved["num_updates"] == 2 and "student_state_dict" in saved
  teacher = read_checkpoint(ASSETS / "policies" / "body_tracking_walkgrab" / "model_569.pt")["actor_state_dict"]
  for key, value in teacher.items():
    torch.testing.assert_close(saved["teacher_state_dict"][key], value, msg=key)
  more = [*overrides, "agent.max_iterations=3"]
  train(_cfg("BodyPrior", more), more, resume=run)
  resumed = torch.load(run / "model_2.pt", weights_only=False)
  assert resumed["num_updates"] == 3  # the KL schedule continues where it stopped
  # coordex-eval runs the student (encoder mean, decoded), loaded from the distillation checkpoint.
  from coordex.train.checkpoint import latest_checkpoint, read_run_info
  from coordex.train.evaluate import evaluate

  checkpoint = latest_checkpoint(run)
  short = [*overrides, "episode_length_s=0.25"]
  result = evaluate(_cfg("BodyPrior", short), checkpoint, read_run_info(checkpoint), episodes=2)
  assert result.episodes >= 2 and "motion/error_joint_pos" in result.metrics


def test_a_teacher_of_other_sizes_is_refused_before_training(tmp_path):
  overrides = _tiny("BodyPrior", tmp_path, ["agent.teacher=policies/hand_grasp_tracking_wuji"])
  with pytest.raises(IncompatibleInit, match="its actor reads 186 observations and writes 20 actions"):
    train(_cfg("BodyPrior", overrides), overrides, log_root=tmp_path)


def test_hand_prior_asks_for_its_teacher_and_distills_a_hand_teacher(tmp_path):
  from coordex_tasks.tracking_hand.hand_library import build_hand_library

  demo = sorted((ASSETS / "demos" / "walkgrab").glob("*.npz"))[0]
  build_hand_library(demo, tmp_path / "hand", seed=0, speeds=(1.0,), synthetic=1, synthetic_s=(3.0, 3.0))
  overrides = _tiny("HandPrior", tmp_path, [f"commands.motion.motions={tmp_path / 'hand'}"])
  # No free-space hand teacher is shipped: HandPrior names what it needs before any env is built.
  with pytest.raises(ValueError, match="agent.teacher is empty"):
    train(_cfg("HandPrior", overrides), overrides, log_root=tmp_path)
  # The shipped grasp teacher reads HandTracking's observations, so it can stand in for a HandTracking run.
  overrides = [*overrides, "agent.teacher=policies/hand_grasp_tracking_wuji"]
  run = train(_cfg("HandPrior", overrides), overrides, log_root=tmp_path)
  saved = torch.load(run / "model_1.pt", weights_only=False)
  assert saved["student_state_dict"]["prior.0.weight"].shape[1] == 66  # the hand prior reads 66
  assert saved["student_state_dict"]["decoder.0.weight"].shape[1] == 66 + 12


def test_a_distillation_stopped_by_sigterm_writes_its_checkpoint_and_its_prior(tmp_path, monkeypatch):
  import json
  import signal

  from coordex.priors.artifact import load_prior
  from coordex.train.runner import CoordexRunner, Terminated

  def sigterm_after_first(self, it, start_it, total_it):
    signal.raise_signal(signal.SIGTERM)  # the handler train() installs turns it into Terminated

  monkeypatch.setattr(CoordexRunner, "_print_progress", sigterm_after_first)
  overrides = _tiny("BodyPrior", tmp_path, ["agent.max_iterations=5", "agent.save_interval=100"])
  with pytest.raises(Terminated):
    train(_cfg("BodyPrior", overrides), overrides, log_root=tmp_path)
  run = next((tmp_path / "body_prior").iterdir())
  assert sorted(p.name for p in run.glob("model_*.pt")) == ["model_0.pt"]
  spec = json.loads((run / "prior" / "prior.json").read_text())
  assert spec["source"]["iteration"] == 0 and spec["latent_dim"] == 16
  saved = torch.load(run / "model_0.pt", weights_only=False)["student_state_dict"]
  prior = load_prior(run / "prior")
  torch.testing.assert_close(prior.prior[0].weight, saved["prior.0.weight"], msg="the prior is the saved student's")
