"""BodyPriorRollout: what a frozen body prior does on its own, with zero residual (paper App. A.3:
the prior mean is every downstream task's default behaviour).

BodyTracking's env, started from the demonstrations' states (reference-state initialisation), but
the 29 body joints follow the prior's decoding of its own mean (`actions.body.prior=<prior folder>`)
and nothing tracks the reference: an episode lasts 10 s and fails only by a fall (pelvis tilted more
than 1 rad, or the pelvis below 0.4 m). The prior reads the `prior` group, whose last-action term is
the decoded action, as in distillation. Pushes are off.

    coordex-eval task=BodyPriorRollout actions.body.prior=logs/body_prior/<run>/prior episodes=1000

With no checkpoint, `coordex-eval` steps zero actions, here the prior mean.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from coordex import mdp
from coordex.managers import ObsGroupCfg, TerminationTermCfg, term
from coordex.mdp import tracking
from coordex.mdp.latent_action import LatentPriorActionCfg
from coordex.train.agent_cfg import MlpCfg, PpoRunnerCfg
from coordex_tasks.priors.downstream_obs import BodyPriorInputObs
from coordex_tasks.robots import WUJI_JOINT_NAMES
from coordex_tasks.tracking_body.body_tracking_env_cfg import BodyTrackingCfg, BodyTrackingEvents


@dataclass
class RolloutActions:
  body: LatentPriorActionCfg = term(LatentPriorActionCfg, prior="", obs_group="prior")
  fingers: tracking.ReferenceJointPositionActionCfg = term(
    tracking.ReferenceJointPositionActionCfg, command="motion", joint_names=WUJI_JOINT_NAMES,
  )


@dataclass
class RolloutObservations:
  prior: BodyPriorInputObs = field(default_factory=BodyPriorInputObs)
  actor: ObsGroupCfg | None = None


@dataclass
class RolloutTerminations:
  time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)
  tilted: TerminationTermCfg = term(TerminationTermCfg, func=mdp.bad_orientation, params={"limit_angle": 1.0})
  low: TerminationTermCfg = term(TerminationTermCfg, func=mdp.root_height_below, params={"minimum_height": 0.4})


def _events() -> BodyTrackingEvents:
  events = BodyTrackingEvents()
  events.push_robot = None
  return events


@dataclass
class BodyPriorRolloutCfg(BodyTrackingCfg, task="BodyPriorRollout"):
  episode_length_s: float = 10.0
  actions: RolloutActions = field(default_factory=RolloutActions)
  observations: RolloutObservations = field(default_factory=RolloutObservations)
  terminations: RolloutTerminations = field(default_factory=RolloutTerminations)
  events: BodyTrackingEvents = field(default_factory=_events)
  agent: PpoRunnerCfg = field(default_factory=lambda: PpoRunnerCfg(actor=MlpCfg(), actor_obs_groups=("prior",),
                                                                     critic_obs_groups=("prior",)))
  """Unused by the zero-residual evaluation; a PPO config so the task also trains (residual on the prior)."""
