"""Both frozen priors on the whole G1 + WUJI robot, as the downstream tasks use them: the prior-input
groups there have exactly the layouts the priors were distilled with, and zero residuals drive the
body and (EMA-smoothed) hand through their latent action terms."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.mdp.latent_action import LatentPriorActionCfg
from coordex.priors.artifact import load_prior
from coordex.train.overrides import apply_overrides
from coordex_tasks.priors.downstream_obs import BodyPriorInputObs, BodyPriorMeanObs, HandPriorInputObs, HandPriorMeanObs

@dataclass
class _Observations:
  body_prior: BodyPriorInputObs = field(default_factory=BodyPriorInputObs)
  hand_prior: HandPriorInputObs = field(default_factory=HandPriorInputObs)
  body_prior_mean: BodyPriorMeanObs = field(default_factory=BodyPriorMeanObs)
  hand_prior_mean: HandPriorMeanObs = field(default_factory=HandPriorMeanObs)


@dataclass
class _Actions:
  body: LatentPriorActionCfg = field(default_factory=LatentPriorActionCfg)
  hand: LatentPriorActionCfg = field(default_factory=LatentPriorActionCfg)


def test_both_priors_drive_the_whole_robot_with_zero_residuals(tiny_priors):
  priors = tiny_priors
  cfg = apply_overrides(make_task_cfg("BodyPriorRollout"), ["scene.num_envs=2", "device=cpu"])
  cfg.actions = _Actions(body=LatentPriorActionCfg(prior=str(priors["body"]), obs_group="body_prior"),
                         hand=LatentPriorActionCfg(prior=str(priors["hand"]), obs_group="hand_prior", ema=0.4))
  cfg.observations = _Observations()
  env = ManagerBasedRlEnv(cfg)
  dims = env.observation_manager.term_dims
  for name, group in (("body", "body_prior"), ("hand", "hand_prior")):
    assert list(dims[group].items()) == [tuple(t) for t in load_prior(priors[name]).spec.input_layout], name
  assert env.action_manager.action_dim == 16 + 12
  hand = env.action_manager.terms["hand"]
  low, high = env.scene["robot"].joint_limits[hand.joint_index].T
  for _ in range(5):
    obs, *_ = env.step(torch.zeros(env.num_envs, 28))
  assert obs["body_prior_mean"].shape == (2, 16) and obs["hand_prior_mean"].shape == (2, 12)
  assert torch.isfinite(env.sim.ctrl).all()
  assert torch.all(hand.target >= low - 1e-6) and torch.all(hand.target <= high + 1e-6)  # the hand teacher clipped
  # The export metadata describes both latent terms (what a robot-side runner decodes with).
  import json

  from coordex.train.export import policy_metadata

  meta = json.loads(json.dumps(policy_metadata(env, "downstream", ["body_prior", "hand_prior"])))
  kinds = [(a["term"], a["kind"], a["latent_dim"], len(a["joint_names"])) for a in meta["actions"]]
  assert kinds == [("body", "LatentPriorAction", 16, 29), ("hand", "LatentPriorAction", 12, 20)]
  assert meta["actions"][1]["ema"] == 0.4
