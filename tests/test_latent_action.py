"""The prior folder a distillation run writes, and the frozen-prior latent action term that loads it:
zero residual gives exactly the prior-mean decoding, the EMA, frozen weights through a PPO update,
and priors that do not fit the env refused by what differs."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.envs.rsl_rl_wrapper import RslRlVecEnv
from coordex.managers import ObsGroupCfg, ObsTermCfg, term
from coordex.mdp.latent_action import LatentPriorActionCfg, decoded_action, prior_mean
from coordex.priors.artifact import SPEC_FILE, WEIGHTS_FILE, PriorArtifactError, compact_prior, load_prior
from coordex.train.agent_cfg import MlpCfg, PpoAlgorithmCfg, PpoRunnerCfg
from coordex.train.overrides import apply_overrides
from coordex.train.runner import CoordexRunner
from coordex_tasks.tracking_body.body_tracking_env_cfg import BodyProprioObs

TINY = ["scene.num_envs=2", "agent.max_iterations=1", "agent.num_steps_per_env=4", "device=cpu"]


@pytest.fixture(scope="module")
def prior_dir(tiny_priors) -> Path:
  return tiny_priors["body"]


def _env(prior: Path, **action) -> ManagerBasedRlEnv:
  cfg = apply_overrides(make_task_cfg("BodyPrior"), TINY)
  cfg.actions.joint_pos = LatentPriorActionCfg(prior=str(prior), **action)
  # The prior reads the decoded action as its last action, as it did in distillation.
  cfg.observations.prior.actions = ObsTermCfg(func=decoded_action, params={"term": "joint_pos"}, history_length=5)
  cfg.observations.actor = None  # the teacher's group (it would list the 16-d latent action)
  return ManagerBasedRlEnv(cfg)


def test_the_distillation_run_writes_a_prior_that_says_what_it_reads_and_drives(prior_dir):
  prior = load_prior(prior_dir)
  spec = prior.spec
  assert spec.input_layout == [("base_ang_vel", 15), ("joint_pos", 145), ("joint_vel", 145), ("actions", 145)]
  assert spec.latent_dim == 16 and len(spec.joint_names) == 29 and spec.joint_names[0] == "left_hip_pitch_joint"
  assert not any(p.requires_grad for p in prior.parameters())


def test_a_compact_prior_keeps_its_spec_and_weights_within_half_a_step_at_a_quarter_of_the_size(prior_dir, tmp_path):
  out = compact_prior(prior_dir, tmp_path / "compact")
  assert (out / SPEC_FILE).read_text() == (prior_dir / SPEC_FILE).read_text()
  assert (out / WEIGHTS_FILE).stat().st_size < 0.3 * (prior_dir / WEIGHTS_FILE).stat().st_size
  full, small = load_prior(prior_dir), load_prior(out)
  for (name, a), (_, b) in zip(full.named_parameters(), small.named_parameters()):
    step = a.abs().amax(dim=-1, keepdim=True) / 127.0 if a.dim() == 2 else torch.zeros(())
    assert torch.all((a - b).abs() <= step / 2 + 1e-7), name
  torch.testing.assert_close(small.obs_mean, full.obs_mean, rtol=0, atol=0)
  assert compact_prior(out, tmp_path / "again")  # a compact prior compacts again (to itself)
  torch.testing.assert_close(load_prior(tmp_path / "again").decoder.state_dict(), small.decoder.state_dict())


def test_zero_residual_drives_the_prior_mean_decoding_exactly(prior_dir):
  env = _env(prior_dir)
  term = env.action_manager.terms["joint_pos"]
  prior = load_prior(prior_dir)
  obs = env.obs["prior"].clone()
  env.step(torch.zeros(env.num_envs, env.action_manager.action_dim))
  expected = env.scene["robot"].default_joint_pos[:, term.joint_index] + term.action_scale * prior(obs)
  torch.testing.assert_close(term.target, expected, rtol=0, atol=0)


def test_ema_blends_new_targets_with_the_last_except_after_a_reset(prior_dir):
  env = _env(prior_dir, ema=0.4)
  term = env.action_manager.terms["joint_pos"]
  zero = torch.zeros(env.num_envs, env.action_manager.action_dim)
  env.step(zero)
  first = term.target.clone()
  prior, offset = load_prior(prior_dir), env.scene["robot"].default_joint_pos[:, term.joint_index]
  obs = env.obs["prior"].clone()
  env.step(zero)
  raw = offset + term.action_scale * prior(obs)
  torch.testing.assert_close(term.target, 0.4 * raw + 0.6 * first)
  term.reset(torch.tensor([0]))
  obs = env.obs["prior"].clone()
  env.step(zero)
  torch.testing.assert_close(term.target[0], (offset + term.action_scale * prior(obs))[0])


def test_a_reset_world_reads_a_zero_last_action_as_in_distillation(prior_dir):
  env = _env(prior_dir)
  zero = torch.zeros(env.num_envs, env.action_manager.action_dim)
  for _ in range(3):
    env.step(zero)
  term = env.action_manager.terms["joint_pos"]
  assert term.decoded.abs().sum() > 0
  env._reset_idx(torch.tensor([1]))
  torch.testing.assert_close(decoded_action(env, "joint_pos")[1], torch.zeros(term.decoded.shape[1]))
  assert decoded_action(env, "joint_pos")[0].abs().sum() > 0  # the other world keeps its own


def test_frozen_prior_weights_do_not_move_in_a_ppo_update(prior_dir):
  env = _env(prior_dir)
  term = env.action_manager.terms["joint_pos"]
  before = {k: v.clone() for k, v in term.prior.state_dict().items()}
  agent = PpoRunnerCfg(num_steps_per_env=4, actor=MlpCfg(hidden_dims=(32,)), critic=MlpCfg(hidden_dims=(32,)),
                       algorithm=PpoAlgorithmCfg(num_mini_batches=1), actor_obs_groups=("prior",),
                       critic_obs_groups=("prior",))
  runner = CoordexRunner(RslRlVecEnv(env), agent.to_rsl_rl(), log_dir=None, device="cpu")
  actor_before = [p.clone() for p in runner.alg.get_policy().parameters()]
  runner.learn(num_learning_iterations=1)
  assert any(not torch.equal(a, b) for a, b in zip(actor_before, runner.alg.get_policy().parameters()))
  for key, value in term.prior.state_dict().items():
    assert torch.equal(value, before[key]), f"frozen {key} changed"


def test_priors_that_do_not_fit_are_refused_by_what_differs(prior_dir, tmp_path):
  with pytest.raises(PriorArtifactError, match=r"reads \[\('base_ang_vel', 15\).*but observation group 'goal' is"):
    _env(prior_dir, obs_group="goal")
  with pytest.raises(PriorArtifactError, match="not a prior folder"):
    _env(tmp_path)


def test_the_prior_mean_rollout_evaluates_with_zero_actions(prior_dir, capsys):
  from coordex.cli import eval as eval_cli

  eval_cli.main(["task=BodyPriorRollout", f"actions.body.prior={prior_dir}", "episodes=2", "scene.num_envs=2",
                 "episode_length_s=0.5", "device=cpu"])
  out = capsys.readouterr().out
  # "<n> episodes  failure rate <f>  success rate <s>  mean return <r>  mean length <l> s"
  summary = next(line for line in out.splitlines() if "failure rate" in line)
  found = re.match(r"(\d+) episodes  failure rate ([\d.]+)  success rate (\S+)  .*mean length ([\d.]+) s", summary)
  episodes, failure, success, length = int(found[1]), float(found[2]), found[3], float(found[4])
  assert episodes >= 2 and 0.0 <= failure <= 1.0 and 0.0 < length <= 0.5, summary
  assert success == "n/a"  # the rollout defines no success


def test_a_rollout_without_a_prior_stops_before_the_env_is_built():
  from coordex.cli import eval as eval_cli

  with pytest.raises(SystemExit, match="error: a latent action's prior is empty"):
    eval_cli.main(["task=BodyPriorRollout", "device=cpu"])


@dataclass
class _MeanObs(ObsGroupCfg):
  mu: ObsTermCfg = term(ObsTermCfg, func=prior_mean, params={"term": "joint_pos"})


@dataclass
class _PriorInput(BodyProprioObs):
  actions: ObsTermCfg = term(ObsTermCfg, func=decoded_action, params={"term": "joint_pos"}, history_length=5)


@dataclass
class _MeanAfterInput:
  prior: _PriorInput = field(default_factory=_PriorInput)
  body_prior_mean: _MeanObs = field(default_factory=_MeanObs)


@dataclass
class _MeanBeforeInput:
  body_prior_mean: _MeanObs = field(default_factory=_MeanObs)
  prior: _PriorInput = field(default_factory=_PriorInput)


def test_prior_mean_observation_reads_the_prior_input_of_the_same_pass(prior_dir):
  cfg = apply_overrides(make_task_cfg("BodyPrior"), TINY)
  cfg.actions.joint_pos = LatentPriorActionCfg(prior=str(prior_dir))
  cfg.observations = _MeanAfterInput()
  env = ManagerBasedRlEnv(cfg)
  obs, *_ = env.step(torch.zeros(env.num_envs, env.action_manager.action_dim))
  prior = load_prior(prior_dir)
  assert obs["body_prior_mean"].shape == (env.num_envs, 16)
  torch.testing.assert_close(obs["body_prior_mean"], prior.prior_mean(prior.normalize(obs["prior"])))
  cfg.observations = _MeanBeforeInput()
  with pytest.raises(ValueError, match="must be declared before"):
    ManagerBasedRlEnv(cfg)
