"""Latent priors distilled from the tracking teachers (paper §3.1, App. A.3): BodyPrior, HandPrior, HandPriorDex3."""

from coordex_tasks.priors import body_prior_cfg, hand_prior_cfg, prior_rollout_cfg  # noqa: F401
