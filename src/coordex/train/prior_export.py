"""Write the prior folder of a finished distillation slice: what the student's prior reads (the env's
prior group, term by term) and what its decoder drives (the joints and scales of the one action term
that took the teacher's actions)."""

from __future__ import annotations

from pathlib import Path

from coordex.envs.rl_env import ManagerBasedRlEnv
from coordex.mdp.actions import JointPositionAction
from coordex.priors.artifact import PriorArtifactError, PriorSpec, export_prior
from coordex.train.agent_cfg import DistillationRunnerCfg


def prior_spec(env: ManagerBasedRlEnv, agent: DistillationRunnerCfg, source: dict) -> PriorSpec:
  layout = [item for g in agent.prior_obs_groups for item in env.observation_manager.term_dims[g].items()]
  driving = [t for t in env.action_manager.terms.values() if t.action_dim > 0]
  if len(driving) != 1 or not isinstance(driving[0], JointPositionAction) or not driving[0].cfg.use_default_offset:
    names = [type(t).__name__ for t in driving]
    raise PriorArtifactError(f"a prior decodes into one JointPositionAction with the default offset; this env's "
                             f"policy drives {names}")
  term = driving[0]
  s = agent.student
  return PriorSpec(
    input_layout=layout, latent_dim=s.latent_dim, joint_names=list(term.joint_names),
    action_scale=[float(v) for v in term.scale.tolist()], clip_to_joint_range=bool(term.cfg.clip_to_joint_range),
    # The configured home pose, without any world's randomized encoder offsets.
    default_joint_pos=[float(q) for q in term._entity.nominal_joint_pos[term.joint_index].tolist()],
    hidden_dims=list(s.hidden_dims), activation=s.activation, logvar_range=tuple(s.logvar_range), source=source,
  )


def write_prior(env: ManagerBasedRlEnv, agent: DistillationRunnerCfg, student, out: Path, source: dict) -> Path:
  return export_prior(student, out, prior_spec(env, agent, source))
