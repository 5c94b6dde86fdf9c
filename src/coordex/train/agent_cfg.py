"""PPO runner settings as dataclasses, turned into the dict rsl-rl 5.5 expects."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

ACTIVATIONS = ("elu", "selu", "relu", "crelu", "lrelu", "tanh", "sigmoid", "softplus", "gelu", "swish", "mish",
               "identity")
"""The activation names rsl-rl's models resolve."""

SCHEDULES = ("adaptive", "fixed")


@dataclass
class MlpCfg:
  """An rsl-rl MLPModel (actor or critic)."""

  hidden_dims: tuple[int, ...] = (512, 256, 128)
  """Hidden layer widths."""
  activation: str = "elu"
  """Activation between layers."""
  obs_normalization: bool = True
  """Empirical normalization of the input observations."""


def _runner_keys(cfg: Any) -> dict[str, Any]:
  """The runner settings every stage shares."""
  return {"num_steps_per_env": cfg.num_steps_per_env, "save_interval": cfg.save_interval, "run_name": cfg.run_name,
          "logger": "tensorboard", "check_for_nan": True}


BOUNDED_GAUSSIAN = "coordex.policies.bounded_gaussian:BoundedGaussianDistribution"


def _mlp_model(cfg: Any, init_std: float | None, max_std: float | None = None) -> dict[str, Any]:
  """rsl-rl's model entry (MLPModel unless the config names its class); with init_std, a Gaussian output
  distribution of that initial std, and with max_std one whose std stays below max_std."""
  out = {"class_name": "MLPModel", **dataclasses.asdict(cfg)}
  out.update({k: list(v) for k, v in out.items() if isinstance(v, tuple)})
  if init_std is not None and max_std is not None:
    out["distribution_cfg"] = {"class_name": BOUNDED_GAUSSIAN, "init_std": init_std, "max_std": max_std}
  elif init_std is not None:
    out["distribution_cfg"] = {"class_name": "GaussianDistribution", "init_std": init_std}
  return out


def _require(ok: bool, key: str, value: Any, valid: str) -> None:
  """One line naming the key, its value and what would be valid, as overrides are typed."""
  if not ok:
    raise ValueError(f"{key}={value!r}: {valid}")


def _is_number(value: Any) -> bool:
  return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _check_positive(key: str, value: Any, zero_ok: bool = False) -> None:
  ok = _is_number(value) and (value >= 0 if zero_ok else value > 0)
  _require(ok, key, value, "must be a finite number " + ("of at least 0" if zero_ok else "above 0"))


def _check_count(key: str, value: Any) -> None:
  ok = isinstance(value, int) and not isinstance(value, bool) and value >= 1
  _require(ok, key, value, "must be a whole number of at least 1")


def _check_widths(key: str, dims: Any) -> None:
  ok = isinstance(dims, (tuple, list)) and len(dims) > 0 and all(
    isinstance(d, int) and not isinstance(d, bool) and (d >= 1 or d == -1) for d in dims)
  _require(ok, key, dims, "give one or more layer widths of at least 1 (-1: the input's), e.g. [512,256,128]")


def _check_activation(key: str, name: Any) -> None:
  ok = isinstance(name, str) and name.lower() in ACTIVATIONS  # rsl-rl lowercases the name
  _require(ok, key, name, f"choose one of {', '.join(ACTIVATIONS)}")


def _check_model(key: str, cfg: Any) -> None:
  """The layer widths and activation of an MLP, coordinated actor or latent student."""
  for name in ("hidden_dims", "trunk_dims", "head_dims"):
    if hasattr(cfg, name):
      _check_widths(f"{key}.{name}", getattr(cfg, name))
  if hasattr(cfg, "trunk_dims"):  # hidden layers, then the trunk's output that both heads read
    _require(len(cfg.trunk_dims) >= 2, f"{key}.trunk_dims", cfg.trunk_dims, "give at least two widths, e.g. [512,256]")
  _check_activation(f"{key}.activation", cfg.activation)
  for name in ("body_dim", "latent_dim"):
    if hasattr(cfg, name):
      _check_count(f"{key}.{name}", getattr(cfg, name))
  if hasattr(cfg, "mean_bound_coef"):  # the coordinated actor's pull-back (mean_bound None: off)
    _check_positive(f"{key}.mean_bound_coef", cfg.mean_bound_coef)
    if cfg.mean_bound is not None:
      _check_positive(f"{key}.mean_bound", cfg.mean_bound)


def _check_runner(cfg: Any) -> None:
  """The rollout and checkpoint counts every runner shares."""
  for name in ("num_steps_per_env", "max_iterations", "save_interval"):
    _check_count(f"agent.{name}", getattr(cfg, name))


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

  def check(self, key: str) -> None:
    for name in ("num_learning_epochs", "num_mini_batches"):
      _check_count(f"{key}.{name}", getattr(self, name))
    for name in ("clip_param", "learning_rate", "max_grad_norm", "desired_kl"):
      _check_positive(f"{key}.{name}", getattr(self, name))
    for name in ("value_loss_coef", "entropy_coef"):
      _check_positive(f"{key}.{name}", getattr(self, name), zero_ok=True)
    for name in ("gamma", "lam"):
      value = getattr(self, name)
      _require(_is_number(value) and 0 <= value <= 1, f"{key}.{name}", value, "must lie in [0, 1]")
    _require(self.schedule in SCHEDULES, f"{key}.schedule", self.schedule, f"choose one of {', '.join(SCHEDULES)}")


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
  max_noise_std: float | None = None
  """Upper bound of that standard deviation (coordex.policies.bounded_gaussian, a smooth bound that the std
  can leave again); None: unbounded, rsl-rl's GaussianDistribution."""
  init_learning_rate: float | None = 1e-5
  """Where the adaptive learning rate of a run started with init= begins; the schedule raises it as far as
  the KL allows. Its optimizer starts fresh, and a fresh Adam moves every weight by about the learning
  rate on its first steps: at 1e-3, one update made a finished body teacher fail 94% of its episodes
  (23% before), at 1e-5 three updates kept it at 25%. None: algorithm.learning_rate. Unused with the
  fixed schedule."""
  actor: MlpCfg | CoordinatedActorCfg = field(default_factory=MlpCfg)
  """The actor model: an MLP, or the coordinated residual actor of the downstream tasks."""
  critic: MlpCfg = field(default_factory=MlpCfg)
  algorithm: PpoAlgorithmCfg = field(default_factory=PpoAlgorithmCfg)
  actor_obs_groups: tuple[str, ...] = ("actor",)
  """Observation groups the actor reads."""
  critic_obs_groups: tuple[str, ...] = ("critic",)
  """Observation groups the critic reads."""

  def __post_init__(self) -> None:
    """Refuse settings rsl-rl would fail on only once the env is built (or would train nonsense with)."""
    _check_runner(self)
    _check_positive("agent.init_noise_std", self.init_noise_std)
    if self.init_learning_rate is not None:
      _check_positive("agent.init_learning_rate", self.init_learning_rate)
    if self.max_noise_std is not None:
      _require(self.max_noise_std > self.init_noise_std, "agent.max_noise_std", self.max_noise_std,
               f"must exceed agent.init_noise_std={self.init_noise_std}, or be None for no bound")
    _check_model("agent.actor", self.actor)
    _check_model("agent.critic", self.critic)
    self.algorithm.check("agent.algorithm")

  def to_rsl_rl(self) -> dict[str, Any]:
    def model(cfg: MlpCfg, stochastic: bool) -> dict[str, Any]:
      return _mlp_model(cfg, self.init_noise_std, self.max_noise_std) if stochastic else _mlp_model(cfg, None)

    return {
      **_runner_keys(self),
      "obs_groups": {"actor": list(self.actor_obs_groups), "critic": list(self.critic_obs_groups)},
      "actor": model(self.actor, stochastic=True),
      "critic": model(self.critic, stochastic=False),
      "algorithm": {"class_name": "PPO", **dataclasses.asdict(self.algorithm)},
    }


@dataclass
class LatentVaeCfg:
  """The latent student (coordex.priors.latent_vae.LatentVae)."""

  latent_dim: int = 16
  """Size of z (body 16, hand 12)."""
  hidden_dims: tuple[int, ...] = (512, 256, 128)
  """Hidden widths of the encoder, the prior and the decoder alike."""
  activation: str = "elu"
  obs_normalization: bool = True
  logvar_range: tuple[float, float] = (-5.0, 2.0)
  """Clamp of both Gaussians' log-variances (PULSE's)."""


@dataclass
class VaeDistillationCfg:
  """coordex.priors.distillation.VaeDistillation settings (paper App. A.3)."""

  num_learning_epochs: int = 5
  gradient_length: int = 16
  """Rollout-step batches per optimizer step; a shorter last group is stepped too."""
  learning_rate: float = 2.0e-4
  max_grad_norm: float = 1.0
  action_weight: float = 1.0
  smoothness_weight: float = 0.005
  kl_weight: tuple[float, float] = (1.0e-3, 1.0e-4)
  """KL(q || p) weight at the start and at the end of the annealing."""
  kl_anneal_updates: tuple[int, int] = (15000, 20000)
  """Updates between which the KL weight moves linearly (the count is saved with the run)."""

  def check(self, key: str) -> None:
    for name in ("num_learning_epochs", "gradient_length"):
      _check_count(f"{key}.{name}", getattr(self, name))
    for name in ("learning_rate", "max_grad_norm"):
      _check_positive(f"{key}.{name}", getattr(self, name))
    for name in ("action_weight", "smoothness_weight"):
      _check_positive(f"{key}.{name}", getattr(self, name), zero_ok=True)
    for name, valid in (("kl_weight", "two weights of at least 0"), ("kl_anneal_updates", "two update counts, start <= end")):
      pair = getattr(self, name)
      ok = isinstance(pair, (tuple, list)) and len(pair) == 2 and all(_is_number(v) and v >= 0 for v in pair)
      if name == "kl_anneal_updates":
        ok = ok and pair[0] <= pair[1]
      _require(ok, f"{key}.{name}", pair, valid)


@dataclass
class DistillationRunnerCfg:
  """A distillation stage: a frozen PPO teacher labels every step while the latent student acts.

  The teacher is an artifact (a run folder or checkpoint of a PPO stage, shipped or not); it is checked
  by what it consumes and produces (the size of its observation groups and of its actions) against
  this env, not by task name.
  """

  teacher: str = ""
  """Run folder or model_<it>.pt of the teacher; relative paths not found are looked up under assets/."""
  num_steps_per_env: int = 24
  max_iterations: int = 30000
  save_interval: int = 500
  experiment_name: str = ""
  run_name: str = ""
  teacher_model: MlpCfg = field(default_factory=lambda: MlpCfg(hidden_dims=(1024, 512, 256)))
  """Must rebuild the teacher's actor exactly (its checkpoint is loaded strictly)."""
  student: LatentVaeCfg = field(default_factory=LatentVaeCfg)
  algorithm: VaeDistillationCfg = field(default_factory=VaeDistillationCfg)
  teacher_obs_groups: tuple[str, ...] = ("actor",)
  """Observation groups the teacher's actor reads (the teacher task's actor group)."""
  student_obs_groups: tuple[str, ...] = ("goal", "prior")
  """Groups the encoder reads: the goal, then the proprioception."""
  prior_obs_groups: tuple[str, ...] = ("prior",)
  """Groups the prior and the decoder read (the prior artifact's input)."""

  def teacher_checkpoint(self):
    """The teacher's checkpoint file, or ValueError naming agent.teacher and what is wrong."""
    from coordex.assets import resolve_asset_path
    from coordex.train.checkpoint import RUN_FILE, latest_checkpoint

    if not self.teacher:
      raise ValueError("agent.teacher is empty: give the run folder or checkpoint of the PPO teacher to distill, "
                       "a run of the teacher's task (e.g. agent.teacher=logs/hand_tracking/<run>, "
                       "logs/hand_tracking_dex3/<run>) or a shipped one (policies/body_tracking_walkgrab, "
                       "policies/hand_grasp_tracking_wuji, policies/hand_grasp_tracking_dex3)")
    path = resolve_asset_path(self.teacher)
    if not path.exists():
      raise ValueError(f"agent.teacher={self.teacher}: no such run folder or checkpoint (relative paths are also "
                       "looked up under assets/)")
    try:
      checkpoint = latest_checkpoint(path)
    except FileNotFoundError as err:
      raise ValueError(f"agent.teacher={self.teacher}: {err}") from None
    if not (checkpoint.parent / RUN_FILE).is_file():
      raise ValueError(f"agent.teacher={self.teacher}: {checkpoint.parent} has no {RUN_FILE} (not a coordex-train run)")
    return checkpoint

  def __post_init__(self) -> None:
    _check_runner(self)
    _check_model("agent.teacher_model", self.teacher_model)
    _check_model("agent.student", self.student)
    lo, hi = self.student.logvar_range
    _require(lo < hi, "agent.student.logvar_range", self.student.logvar_range, "give (low, high) with low < high")
    self.algorithm.check("agent.algorithm")

  def preflight(self) -> None:
    self.teacher_checkpoint()

  def to_rsl_rl(self) -> dict[str, Any]:
    # The teacher's std parameter exists only so that its PPO checkpoint loads strictly.
    teacher = _mlp_model(self.teacher_model, init_std=1.0)
    student = {"class_name": "coordex.priors.latent_vae:LatentVae", **dataclasses.asdict(self.student),
               "prior_obs_groups": list(self.prior_obs_groups)}
    student["hidden_dims"] = list(self.student.hidden_dims)
    student["logvar_range"] = list(self.student.logvar_range)
    algorithm = {"class_name": "coordex.priors.distillation:VaeDistillation", **dataclasses.asdict(self.algorithm)}
    return {
      **_runner_keys(self),
      "obs_groups": {"student": list(self.student_obs_groups), "teacher": list(self.teacher_obs_groups)},
      "student": student,
      "teacher": teacher,
      "algorithm": algorithm,
    }


@dataclass
class CoordinatedActorCfg:
  """The coordinated latent residual actor (coordex.policies.coordinated_actor), as a PPO actor."""

  class_name: str = "coordex.policies.coordinated_actor:CoordinatedActor"
  body_dim: int = 16
  """The first body_dim actions are the body residual, the rest the hand's."""
  body_groups: tuple[str, ...] = ("body_prior", "body_prior_mean")
  """Groups the body head reads besides the trunk's output."""
  hand_groups: tuple[str, ...] = ("hand_prior", "hand_prior_mean", "hand_object")
  """Groups the hand head reads besides the trunk's output."""
  trunk_dims: tuple[int, ...] = (512, 256)
  head_dims: tuple[int, ...] = (256, 128)
  activation: str = "elu"
  obs_normalization: bool = True
  mean_bound: float | None = None
  """Pre-tanh magnitude past which the update pulls a mean back (2.0: tanh 0.964); None, the paper's actor, off."""
  mean_bound_coef: float = 1.0
  """Weight of the pull-back penalty 1/2 sum_j relu(|x_j| - mean_bound)^2 (per sample, batch-averaged)."""
