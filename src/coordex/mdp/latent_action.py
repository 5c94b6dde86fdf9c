"""The frozen-prior latent action: the policy's action is a residual on a frozen prior's latent.

    z = mu_prior(o) + residual_scale * action          o: the prior's input observation group
    target = default joint position + action_scale * decoder(o, z)     (per joint, the prior's own;
             kept inside the joint ranges where the teacher's action was)
    target <- alpha * target + (1 - alpha) * previous target           (optional EMA; 0.4 for the hand)

The prior reads the observation the policy was given this step (the env's last observation, group
`obs_group`). Its weights are frozen and run without gradients. A prior whose joints are missing
from the entity, or whose input layout (term names and widths) differs from the env's group, is
refused with the difference named, when the env is built.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from coordex.assets import resolve_asset_path
from coordex.managers.action_manager import ActionTerm, ActionTermCfg
from coordex.priors.artifact import SPEC_FILE, PriorArtifactError, load_prior


class LatentPriorAction(ActionTerm):
  cfg: LatentPriorActionCfg

  def __init__(self, env: Any, cfg: LatentPriorActionCfg):
    super().__init__(env, cfg)
    self.prior = load_prior(resolve_asset_path(cfg.prior), env.device)
    spec = self.prior.spec
    ent = env.scene[cfg.entity]
    missing = [n for n in spec.joint_names if n not in ent.joint_names]
    if missing:
      raise PriorArtifactError(f"prior {cfg.prior} drives joints {missing} that entity {cfg.entity!r} does not have")
    joints = [ent.joint_names.index(n) for n in spec.joint_names]
    try:
      self.ctrl_index = ent.joint_actuators(joints, purpose=f" for prior {cfg.prior} to drive")
    except ValueError as err:
      raise PriorArtifactError(str(err)) from None
    self.joint_index = torch.tensor(joints, device=env.device)
    default = ent.nominal_joint_pos[self.joint_index].cpu()
    differ = [(n, round(float(a), 4), round(b, 4)) for n, a, b in zip(spec.joint_names, default, spec.default_joint_pos)
              if abs(float(a) - b) > 1e-5]
    if differ:
      raise PriorArtifactError(f"prior {cfg.prior} was trained around another default pose; (joint, here, prior's): "
                               f"{differ[:4]}{' ...' if len(differ) > 4 else ''}")
    self._entity = ent
    self.action_scale = torch.tensor(spec.action_scale, device=env.device)
    limits = ent.joint_limits[self.joint_index]
    self._low, self._high = limits[:, 0], limits[:, 1]
    n = env.num_envs
    self.raw_action = torch.zeros(n, spec.latent_dim, device=env.device)
    self.decoded = torch.zeros(n, len(joints), device=env.device)
    """The decoder's output this step (before scale and offset): what an action-rate metric compares."""
    self.target = torch.zeros(n, len(joints), device=env.device)
    self._fresh = torch.ones(n, dtype=torch.bool, device=env.device)
    self._checked = False
    if cfg.ema is not None and not 0.0 < cfg.ema <= 1.0:
      raise ValueError(f"ema={cfg.ema}: the weight of the new target must be in (0, 1], or None for no smoothing")

  @property
  def action_dim(self) -> int:
    return self.prior.spec.latent_dim

  @property
  def joint_range(self) -> tuple[torch.Tensor, torch.Tensor]:
    """The driven joints' lower and upper limits (the targets are kept inside them when the prior says so)."""
    return self._low, self._high

  def _check_layout(self) -> None:
    """The env's prior-input group must be the prior's layout, term by term (once, when the env exists)."""
    manager = getattr(self.env, "observation_manager", None)
    if self._checked or manager is None:
      return
    want = [tuple(t) for t in self.prior.spec.input_layout]
    group = self.cfg.obs_group
    if group not in manager.term_dims:
      raise PriorArtifactError(f"prior {self.cfg.prior} reads observation group {group!r}, which this env does not "
                               f"have (groups: {sorted(manager.term_dims)})")
    have = list(manager.term_dims[group].items())
    if have != want:
      raise PriorArtifactError(f"prior {self.cfg.prior} reads {want} but observation group {group!r} is {have}")
    self._checked = True

  def process(self, actions: torch.Tensor) -> None:
    self._check_layout()
    self.raw_action.copy_(actions)
    with torch.no_grad():
      self.decoded.copy_(self.prior(self.env.obs[self.cfg.obs_group], self.cfg.residual_scale * actions))
    target = self._entity.default_joint_pos[:, self.joint_index] + self.action_scale * self.decoded
    if self.prior.spec.clip_to_joint_range:
      target = torch.maximum(torch.minimum(target, self._high), self._low)
    if self.cfg.ema is not None:
      smoothed = self.cfg.ema * target + (1.0 - self.cfg.ema) * self.target
      target = torch.where(self._fresh[:, None], target, smoothed)
    self._fresh.fill_(False)
    self.target.copy_(target)

  def apply(self) -> None:
    self.env.sim.ctrl[:, self.ctrl_index] = self.target

  def reset(self, env_ids: torch.Tensor) -> None:
    self._check_layout()
    self.raw_action.index_fill_(0, env_ids, 0.0)
    # The decoded actions are what the prior's input reads back as its last action: zero at a reset, as
    # in the distillation, where the action manager's reset zeroes it (not the last episode's output).
    self.decoded.index_fill_(0, env_ids, 0.0)
    self._fresh.index_fill_(0, env_ids, True)


@dataclass
class LatentPriorActionCfg(ActionTermCfg):
  cls: type[ActionTerm] = LatentPriorAction
  prior: str = ""
  """A prior folder (prior.json + prior.pt); relative paths not found are looked up under assets/."""
  obs_group: str = "prior"
  """The env's observation group that is the prior's input (same terms and widths as its layout)."""
  entity: str = "robot"
  residual_scale: float = 1.0
  """Policy action -> latent residual."""
  ema: float | None = None
  """Weight of the new target in an exponential moving average of the targets (None: no smoothing)."""

  def preflight(self, task: Any) -> None:
    """Before the env is built: `prior` names a prior folder."""
    if not self.prior:
      raise PriorArtifactError("a latent action's prior is empty: give its prior folder (a distillation run writes "
                               "<run>/prior), e.g. actions.body.prior=logs/body_prior/<run>/prior")
    path = resolve_asset_path(self.prior)
    if not (path / SPEC_FILE).is_file():
      raise PriorArtifactError(f"prior={self.prior}: not a prior folder (no {SPEC_FILE}); a distillation run writes "
                               "one as <run>/prior")


def prior_mean(env: Any, term: str) -> torch.Tensor:
  """The mean of the latent term's prior at this observation (what a zero residual would decode). Its
  input group must be declared before the group holding this term (it reads env.obs_partial)."""
  t: LatentPriorAction = env.action_manager.terms[term]
  obs = env.obs_partial.get(t.cfg.obs_group)
  if obs is None:
    raise ValueError(f"prior_mean({term!r}) reads observation group {t.cfg.obs_group!r}, which must be declared "
                     "before the group that holds this term")
  with torch.no_grad():
    return t.prior.prior_mean(t.prior.normalize(obs))


def decoded_action(env: Any, term: str) -> torch.Tensor:
  """The latent term's decoded action (its prior's joint-space action, before scale and offset): what
  a prior-input group lists as `actions` in place of the policy's latent action, as in distillation."""
  return env.action_manager.terms[term].decoded


class ResidualSaturation:
  """Share of a latent action term's residual components with |action| >= level, per step (N,). With a
  tanh-bounded actor (WalkGrab's) a component past 0.99 sits where tanh's slope is below 0.02 and the
  mean's gradient has all but vanished. The env sees what the policy sent: in training the sampled
  action (mean and noise), in an evaluation the deterministic mean. Params: term (a LatentPriorAction),
  level (default 0.99)."""

  def __init__(self, env: Any, cfg: Any):
    name = cfg.params["term"]
    if not isinstance(env.action_manager.terms.get(name), LatentPriorAction):
      raise ValueError(f"ResidualSaturation: action term {name!r} is not a latent prior action "
                       f"(terms: {sorted(env.action_manager.terms)})")

  def __call__(self, env: Any, term: str, level: float = 0.99) -> torch.Tensor:
    return (env.action_manager.terms[term].raw_action.abs() >= level).float().mean(dim=1)
