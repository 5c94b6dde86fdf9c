"""The coordinated residual actor: tanh-bounded means, each head fed its own groups, the initial
std, export equal to the model, and head groups that do not exist refused."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from coordex.policies.coordinated_actor import CoordinatedActor
from coordex.train.agent_cfg import CoordinatedActorCfg, PpoRunnerCfg

GROUPS = {"body_prior": 450, "hand_prior": 66, "task": 4, "hand_object": 24, "body_prior_mean": 16,
          "hand_prior_mean": 12, "last_residual": 28}


def _obs(n: int = 8, seed: int = 0) -> TensorDict:
  gen = torch.Generator().manual_seed(seed)
  return TensorDict({g: torch.randn(n, d, generator=gen) for g, d in GROUPS.items()}, batch_size=[n])


def _actor(**kw) -> CoordinatedActor:
  cfg = PpoRunnerCfg(actor=CoordinatedActorCfg(**kw), init_noise_std=0.22, actor_obs_groups=tuple(GROUPS)).to_rsl_rl()
  spec = dict(cfg["actor"])
  spec.pop("class_name")
  return CoordinatedActor(_obs(), {"actor": list(GROUPS)}, "actor", 28, **spec)


def test_outputs_are_bounded_and_sampled_with_the_initial_std():
  actor = _actor()
  mean = actor(_obs())
  assert mean.shape == (8, 28) and mean.abs().max() < 1.0
  actor(_obs(4096, seed=1), stochastic_output=True)
  assert torch.allclose(actor.output_std, torch.full_like(actor.output_std, 0.22))


def test_each_head_reads_its_own_groups_beside_the_trunk():
  actor = _actor()
  net = actor.mlp
  assert net.body_head[0].in_features == 256 + 450 + 16
  assert net.hand_head[0].in_features == 256 + 66 + 12 + 24
  # The body head's extra input is exactly the body prior and its mean, normalized.
  obs = _obs()
  x = actor.obs_normalizer(torch.cat([obs[g] for g in GROUPS], dim=-1))
  torch.testing.assert_close(x[:, net.body_columns], torch.cat([x[:, :450], x[:, 544:560]], dim=1))


def test_jit_export_computes_the_model_mean():
  actor = _actor().eval()
  obs = _obs()
  exported = actor.as_jit()
  flat = torch.cat([obs[g] for g in GROUPS], dim=-1)
  torch.testing.assert_close(exported(flat), actor(obs))


def test_head_groups_that_the_actor_does_not_read_are_refused():
  with pytest.raises(ValueError, match=r"head groups \['object'\] are not among"):
    _actor(hand_groups=("hand_prior", "object"))
