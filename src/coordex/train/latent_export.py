"""The deployable graph of a policy that acts through frozen latent priors (WalkGrab and its kin).

Such a policy outputs latent residuals, which a robot cannot run without the priors behind them. Its
ONNX export is therefore the whole chain, one graph from the observations to joint targets:

    mu_t     = prior_t mean(normalize_t(obs[group of prior t]))     for each latent action term t
    actions  = actor(obs, with each prior-mean group filled by mu_t)
    target_t = default_t + scale_t * decoder_t(normalize_t(obs[...]), mu_t + residual_scale_t * actions[t])
               (clamped to the joint ranges where the prior's teacher was)

Inputs: `obs`, the actor's observation groups in order *without* the prior-mean groups, which the
graph computes itself. Outputs: `actions` (what the policy emits: the residuals, and any plain
joint-position slice of another action term), and for each latent term `<term>_target` and
`<term>_decoded` (the decoder's output before scale, offset and clamp). What stays with the runner,
because it is state kept between steps: the observation history; the previous actions that the
actor reads back; the previous `<term>_decoded`, which the prior-input groups observe as their
`actions` term; and the optional EMA of a term's targets (`ema` in the metadata: target <- ema *
target + (1 - ema) * previous target, the first step after a reset taken as it is).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from coordex.mdp.latent_action import LatentPriorAction, prior_mean
from coordex.priors.artifact import LatentPrior
from coordex.train.export import onnx_module


@dataclass
class _ChainTerm:
  name: str
  group: str
  actions: slice
  residual_scale: float


class LatentChain(nn.Module):
  """observations -> (policy actions, joint targets of each latent term), priors frozen inside."""

  is_recurrent = False

  def __init__(self, env: Any, policy: nn.Module):
    super().__init__()
    if getattr(policy, "is_recurrent", False):
      raise ValueError("a recurrent actor cannot be exported as a latent chain (its hidden state is not an input)")
    manager = env.observation_manager
    groups = list(policy.obs_groups)
    self.mean_groups = prior_mean_groups(env, groups)
    self.input_groups = [g for g in groups if g not in self.mean_groups]
    widths = manager.group_dims
    offsets, at = {}, 0
    for g in self.input_groups:
      offsets[g] = (at, at + widths[g])
      at += widths[g]
    self.input_size = at
    self._columns = offsets
    self._order = groups
    self.terms: list[_ChainTerm] = []
    self.priors = nn.ModuleDict()
    start = 0
    for name, term in env.action_manager.terms.items():
      width = int(term.action_dim)
      if isinstance(term, LatentPriorAction):
        if term.cfg.obs_group not in offsets:
          raise ValueError(f"latent term {name!r} reads group {term.cfg.obs_group!r}, which the actor does not "
                           f"observe ({self.input_groups}); the chain takes its prior's input from the actor's")
        self.terms.append(_ChainTerm(name, term.cfg.obs_group, slice(start, start + width), term.cfg.residual_scale))
        self.priors[name] = _copy_prior(term.prior)
        # The prior's own default pose, as the metadata publishes it (the env's nominal pose agrees with it
        # to 1e-5, which LatentPriorAction checks; the env adds its per-world default, the nominal unless
        # the defaults are randomized).
        self.register_buffer(f"{name}_default", torch.tensor(term.prior.spec.default_joint_pos, dtype=torch.float32))
        self.register_buffer(f"{name}_scale", term.action_scale.detach().cpu().clone())
        # The term's own joint ranges, where it clamps (as its prior's teacher did); no bound where it does not.
        clip = term.prior.spec.clip_to_joint_range
        low, high = term._low.detach().cpu(), term._high.detach().cpu()
        self.register_buffer(f"{name}_low", low.clone() if clip else torch.full_like(low, -torch.inf))
        self.register_buffer(f"{name}_high", high.clone() if clip else torch.full_like(high, torch.inf))
      start += width
    unknown = set(self.mean_groups.values()) - {t.name for t in self.terms}
    if unknown:
      raise ValueError(f"prior-mean groups read latent terms {sorted(unknown)} that the action manager does not have")
    self.actor = onnx_module(policy)

  def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, ...]:
    parts = {g: obs[:, a:b] for g, (a, b) in self._columns.items()}
    prop = {t.name: self.priors[t.name].normalize(parts[t.group]) for t in self.terms}
    mean = {t.name: self.priors[t.name].prior_mean(prop[t.name]) for t in self.terms}
    actor_in = torch.cat([mean[self.mean_groups[g]] if g in self.mean_groups else parts[g] for g in self._order], dim=-1)
    actions = self.actor(actor_in)
    outputs = [actions]
    for t in self.terms:
      z = mean[t.name] + t.residual_scale * actions[:, t.actions]
      decoded = self.priors[t.name].decode(prop[t.name], z)
      target = getattr(self, f"{t.name}_default") + getattr(self, f"{t.name}_scale") * decoded
      target = torch.minimum(torch.maximum(target, getattr(self, f"{t.name}_low")), getattr(self, f"{t.name}_high"))
      outputs += [target, decoded]
    return tuple(outputs)

  def get_dummy_inputs(self) -> tuple[torch.Tensor]:
    return (torch.zeros(1, self.input_size),)

  @property
  def input_names(self) -> list[str]:
    return ["obs"]

  @property
  def output_names(self) -> list[str]:
    return ["actions", *(f"{t.name}_{kind}" for t in self.terms for kind in ("target", "decoded"))]

  def as_onnx(self) -> LatentChain:
    return self


def prior_mean_groups(env: Any, groups: list[str]) -> dict[str, str]:
  """{group: latent term} for each of `groups` that is one prior_mean term as it is (no noise, clip,
  scale or history), which the chain computes instead of reading."""
  out = {}
  for g in groups:
    terms = env.observation_manager.groups[g]
    if len(terms) > 1 and any(t.cfg.func is prior_mean for t in terms):
      raise ValueError(f"group {g!r} holds a prior mean beside other terms; the exported chain computes prior "
                       "means only as groups of their own")
    if len(terms) == 1 and terms[0].cfg.func is prior_mean:
      cfg = terms[0].cfg
      if cfg.noise is not None or cfg.clip is not None or cfg.scale is not None or cfg.history_length:
        raise ValueError(f"group {g!r}: a prior mean with noise, clip, scale or history cannot be computed in the "
                         "exported chain; observe it plain")
      out[g] = cfg.params["term"]
  return out


def has_latent_actions(env: Any) -> bool:
  return any(isinstance(t, LatentPriorAction) for t in env.action_manager.terms.values())


def _copy_prior(prior: LatentPrior) -> LatentPrior:
  copy = LatentPrior(prior.spec)
  copy.load_state_dict({k: v.detach().cpu() for k, v in prior.state_dict().items()})
  return copy
