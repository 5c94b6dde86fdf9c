"""BodyPrior: the body tracking teacher distilled into the 16-d latent body prior (paper App. A.3).

The env is BodyTracking's (same clips, physics, terminations, randomization, pushes). The frozen
teacher reads its actor group (514); the latent student reads the two parts that group is made of:
`goal` (the command and the reference anchor orientation, 64) and `prior` (the 5-frame history of
base angular velocity, joint positions, joint velocities and last action, 450), which is also the
prior's and decoder's input. The student acts (DAgger), the teacher labels every step; the critic
group is left out. Settings from PIPELINE-FACTS §4.1: latent 16, [512, 256, 128], lr 2e-4,
lambda_a 1, lambda_s 0.005, KL 1e-3 -> 1e-4 over updates 15k-20k, 24 steps, 5 epochs, gradient
length 16, clip 1.0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from coordex.train.agent_cfg import DistillationRunnerCfg, LatentVaeCfg, VaeDistillationCfg
from coordex_tasks.tracking_body.body_tracking_env_cfg import (
  BodyGoalObs,
  BodyProprioObs,
  BodyTrackingActorObs,
  BodyTrackingCfg,
)


@dataclass
class BodyPriorObservations:
  actor: BodyTrackingActorObs = field(default_factory=BodyTrackingActorObs)
  """The teacher's input."""
  goal: BodyGoalObs = field(default_factory=BodyGoalObs)
  prior: BodyProprioObs = field(default_factory=BodyProprioObs)


def body_prior_agent() -> DistillationRunnerCfg:
  return DistillationRunnerCfg(
    teacher="policies/body_tracking_walkgrab", experiment_name="body_prior",
    student=LatentVaeCfg(latent_dim=16, hidden_dims=(512, 256, 128)),
    algorithm=VaeDistillationCfg(learning_rate=2.0e-4, kl_weight=(1.0e-3, 1.0e-4), kl_anneal_updates=(15000, 20000)),
  )


@dataclass
class BodyPriorCfg(BodyTrackingCfg, task="BodyPrior"):
  observations: BodyPriorObservations = field(default_factory=BodyPriorObservations)
  agent: DistillationRunnerCfg = field(default_factory=body_prior_agent)
