"""HandPrior: the floating-hand tracking teacher distilled into the 12-d latent WUJI hand prior.

The env is HandTracking's. The frozen teacher reads its actor group (186); the student reads its two
parts, `goal` (keypoint targets, keypoint velocity targets and the reference wrist, 120) and `prior`
(wrist velocity in the wrist frame, finger positions relative to default, finger velocities, last
action: 66), the prior's and decoder's input. PIPELINE-FACTS §4.1: latent 12, lr 5e-4, KL 1e-2 ->
1e-3 over updates 15k-25k; the hand's network sizes are not given, so the body prior's
[512, 256, 128] is used. The rest as BodyPrior (DistillationRunnerCfg's defaults). No free-space
teacher is shipped (the one distilled into the first WUJI prior, policies/hand_tracking_wuji, is in
the history: docs/results.md, "Retired artifacts"), so HandPrior asks for its teacher:
`agent.teacher=logs/hand_tracking/<run>`.

HandPriorDex3 distills the Dex3-1 hand teacher (HandTrackingDex3) the same way into a 12-d prior too, so
the residual interface of the tasks does not change with the hand (the paper's App. Real-World Demos);
its inputs are 60 (goal) and 27 (prior: wrist velocity 6, 7 joint positions, velocities and actions);
its teacher is a HandTrackingDex3 run (`agent.teacher=logs/hand_tracking_dex3/<run>`).

HandGraspPrior distills a HandGraspTracking teacher (the hand closing on the demonstrations' bottle) in
its env, so the prior also sees fingers stalled on an object with their targets past them: the grip
(coordex_tasks.tracking_hand.hand_grasp_env_cfg). Its teacher is a HandGraspTracking run
(`agent.teacher=logs/hand_grasp_tracking/<run>`); by default the shipped one,
policies/hand_grasp_tracking_wuji, whose prior is shipped as priors/hand_wuji_grasp.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from coordex.train.agent_cfg import DistillationRunnerCfg, LatentVaeCfg, VaeDistillationCfg
from coordex_tasks.tracking_hand.hand_grasp_env_cfg import HandGraspTrackingCfg, HandGraspTrackingDex3Cfg
from coordex_tasks.tracking_hand.hand_tracking_env_cfg import (
  HandGoalObs,
  HandProprioObs,
  HandTrackingActorObs,
  HandTrackingCfg,
  HandTrackingDex3Cfg,
)


@dataclass
class HandPriorObservations:
  actor: HandTrackingActorObs = field(default_factory=HandTrackingActorObs)
  """The teacher's input."""
  goal: HandGoalObs = field(default_factory=HandGoalObs)
  prior: HandProprioObs = field(default_factory=HandProprioObs)


def hand_prior_agent(teacher: str = "", experiment_name: str = "hand_prior") -> DistillationRunnerCfg:
  return DistillationRunnerCfg(
    teacher=teacher, experiment_name=experiment_name,
    student=LatentVaeCfg(latent_dim=12, hidden_dims=(512, 256, 128)),
    algorithm=VaeDistillationCfg(learning_rate=5.0e-4, kl_weight=(1.0e-2, 1.0e-3), kl_anneal_updates=(15000, 25000)),
  )


@dataclass
class HandPriorCfg(HandTrackingCfg, task="HandPrior"):
  observations: HandPriorObservations = field(default_factory=HandPriorObservations)
  agent: DistillationRunnerCfg = field(default_factory=hand_prior_agent)


@dataclass
class HandPriorDex3Cfg(HandTrackingDex3Cfg, task="HandPriorDex3"):
  observations: HandPriorObservations = field(default_factory=HandPriorObservations)
  agent: DistillationRunnerCfg = field(default_factory=lambda: hand_prior_agent(experiment_name="hand_prior_dex3"))


@dataclass
class HandGraspPriorCfg(HandGraspTrackingCfg, task="HandGraspPrior"):
  """HandPrior's distillation in HandGraspTracking's env (module docstring)."""

  observations: HandPriorObservations = field(default_factory=HandPriorObservations)
  agent: DistillationRunnerCfg = field(
    default_factory=lambda: hand_prior_agent("policies/hand_grasp_tracking_wuji", "hand_grasp_prior"))


@dataclass
class HandGraspPriorDex3Cfg(HandGraspTrackingDex3Cfg, task="HandGraspPriorDex3"):
  """HandGraspPrior on the Dex3-1 hand, from the shipped HandGraspTrackingDex3 teacher
  (assets/policies/hand_grasp_tracking_dex3); any HandGraspTrackingDex3 run can stand in (agent.teacher=...)."""

  observations: HandPriorObservations = field(default_factory=HandPriorObservations)
  agent: DistillationRunnerCfg = field(
    default_factory=lambda: hand_prior_agent("policies/hand_grasp_tracking_dex3", "hand_grasp_prior_dex3"))
