"""The coordinated residual actor: tanh-bounded means, each head fed its own groups, the initial
std, export equal to the model, head groups that do not exist refused, and the optional pull-back of
saturated means (its gradient, where it acts, its settings checked)."""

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


def _saturate(actor: CoordinatedActor, value: float = 5.0) -> None:
  """Push every pre-tanh output to about `value` (the heads' last biases), so tanh's slope is ~0."""
  with torch.no_grad():
    for head in (actor.mlp.body_head, actor.mlp.hand_head):
      head[-1].weight.mul_(1e-3)
      head[-1].bias.fill_(value)


def test_the_pull_back_moves_a_saturated_mean_off_the_bound_and_leaves_the_forward_pass_alone():
  obs = _obs(64)
  plain, bounded = _actor(), _actor(mean_bound=2.0)
  bounded.load_state_dict(plain.state_dict())
  for actor in (plain, bounded):
    _saturate(actor)
  torch.testing.assert_close(bounded(obs), plain(obs))  # same weights, same means
  for actor in (plain, bounded):
    actor.zero_grad()
    actor(obs).mean(0).sum().backward()  # a loss that would raise every mean, were tanh not flat there
  grad_plain, grad_bounded = plain.mlp.body_head[-1].bias.grad, bounded.mlp.body_head[-1].bias.grad
  assert grad_plain.abs().max() < 1e-3  # tanh'(5) = 1.8e-4 per sample: PPO's gradient has vanished
  # The penalty's gradient is coef * (|x| - bound) = 3 per component, batch-averaged: it points back down.
  torch.testing.assert_close(grad_bounded, torch.full_like(grad_bounded, 3.0), atol=2e-2, rtol=0)
  biases = [bounded.mlp.body_head[-1].bias, bounded.mlp.hand_head[-1].bias]
  opt = torch.optim.Adam(biases, lr=0.05)
  for _ in range(200):  # the penalty alone: the means settle at the bound, tanh's slope back to 0.07
    opt.zero_grad()
    (0.0 * bounded(obs).sum()).backward()
    opt.step()
  with torch.no_grad():
    x = torch.atanh(bounded(obs).clamp(-1 + 1e-6, 1 - 1e-6))
  assert 1.5 < x.abs().min() and x.abs().max() < 2.3


def test_the_pull_back_acts_in_training_updates_only(monkeypatch):
  from coordex.policies import coordinated_actor
  from coordex.train.export import onnx_module

  actor = _actor(mean_bound=2.0)
  obs = _obs()
  node = actor(obs).grad_fn.next_functions[0][0]  # tanh's input: the pull-back's node in training
  assert type(node).__name__ == "_PullBackBackward"

  def refuse(*args):
    raise AssertionError("the pull-back ran outside a training update")

  monkeypatch.setattr(coordinated_actor._PullBack, "apply", refuse)
  with torch.inference_mode():  # a rollout
    actor(obs)
  actor.train()
  exported = onnx_module(actor)  # the ONNX export's module, from an actor still in training mode
  assert not exported.mlp.training
  exported(torch.cat([obs[g] for g in GROUPS], dim=-1))
  actor.eval()
  actor(obs)
  actor.train()
  with pytest.raises(AssertionError, match="outside a training update"):  # the positive control
    actor(obs)


@pytest.mark.parametrize("bound, coef, key", [(0.0, 1.0, "mean_bound"), (2.0, 0.0, "mean_bound_coef"),
                                             (-1.0, 1.0, "mean_bound"), (None, -3.0, "mean_bound_coef")])
def test_a_pull_back_that_is_not_positive_is_refused_in_one_line(bound, coef, key):
  with pytest.raises(ValueError, match=rf"^agent\.actor\.{key}=[^\n]*above 0$"):
    PpoRunnerCfg(actor=CoordinatedActorCfg(mean_bound=bound, mean_bound_coef=coef))
