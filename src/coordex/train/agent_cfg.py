"""PPO runner settings as dataclasses, turned into the dict rsl-rl 5.5 expects."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any


@dataclass
class MlpCfg:
  """An rsl-rl MLPModel (actor or critic)."""

  hidden_dims: tuple[int, ...] = (512, 256, 128)
  """Hidden layer widths."""
  activation: str = "elu"
  """Activation between layers."""
  obs_normalization: bool = True
  """Empirical normalization of the input observations."""


@dataclass
class PpoAlgorithmCfg:
  """PPO hyperparameters (names as in rsl-rl)."""

  num_learning_epochs: int = 5
  num_mini_batches: int = 4
  clip_param: float = 0.2
  gamma: float = 0.99
  lam: float = 0.95
  value_loss_coef: float = 1.0
  entropy_coef: float = 0.005
  learning_rate: float = 1.0e-3
  max_grad_norm: float = 1.0
  use_clipped_value_loss: bool = True
  schedule: str = "adaptive"
  """adaptive (KL-targeted learning rate) or fixed."""
  desired_kl: float = 0.01


@dataclass
class PpoRunnerCfg:
  """Everything rsl-rl's OnPolicyRunner reads, plus our run bookkeeping."""

  num_steps_per_env: int = 24
  """Rollout length per env per iteration."""
  max_iterations: int = 1500
  """Learning iterations of a run (a resumed run continues to this total)."""
  save_interval: int = 50
  """Iterations between checkpoints."""
  experiment_name: str = ""
  """Folder under logs/ (defaults to the task name)."""
  run_name: str = ""
  """Suffix of the run folder."""
  init_noise_std: float = 1.0
  """Initial standard deviation of the Gaussian action distribution."""
  actor: MlpCfg = field(default_factory=MlpCfg)
  critic: MlpCfg = field(default_factory=MlpCfg)
  algorithm: PpoAlgorithmCfg = field(default_factory=PpoAlgorithmCfg)
  actor_obs_groups: tuple[str, ...] = ("actor",)
  """Observation groups the actor reads."""
  critic_obs_groups: tuple[str, ...] = ("critic",)
  """Observation groups the critic reads."""

  def to_rsl_rl(self) -> dict[str, Any]:
    def model(cfg: MlpCfg, stochastic: bool) -> dict[str, Any]:
      out = {"class_name": "MLPModel", **dataclasses.asdict(cfg)}
      out["hidden_dims"] = list(cfg.hidden_dims)
      if stochastic:
        out["distribution_cfg"] = {"class_name": "GaussianDistribution", "init_std": self.init_noise_std}
      return out

    return {
      "num_steps_per_env": self.num_steps_per_env,
      "save_interval": self.save_interval,
      "run_name": self.run_name,
      "logger": "tensorboard",
      "check_for_nan": True,
      "obs_groups": {"actor": list(self.actor_obs_groups), "critic": list(self.critic_obs_groups)},
      "actor": model(self.actor, stochastic=True),
      "critic": model(self.critic, stochastic=False),
      "algorithm": {"class_name": "PPO", **dataclasses.asdict(self.algorithm)},
    }
