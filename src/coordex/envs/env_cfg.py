"""The environment config: a scene, physics settings and one term collection per manager."""

from __future__ import annotations

from dataclasses import dataclass, field

from coordex.envs.cfg_checks import check_entities, check_ranges
from coordex.scene.scene_cfg import SceneCfg
from coordex.sim.sim_cfg import SimCfg


@dataclass
class ManagerBasedRlEnvCfg:
  """Everything a ManagerBasedRlEnv is built from. Term collections are dataclasses of term configs."""

  scene: SceneCfg = field(default_factory=SceneCfg)
  """Entities, ground, sensors and the number of parallel worlds."""
  sim: SimCfg = field(default_factory=SimCfg)
  """Physics step, solver and contact buffers."""
  decimation: int = 4
  """Physics steps per control step."""
  episode_length_s: float = 10.0
  """Episode duration before the time-out (if a time_out termination uses it)."""
  actions: object = None
  """Dataclass of ActionTermCfg fields."""
  observations: object = None
  """Dataclass of ObsGroupCfg fields (at least the group the actor reads)."""
  rewards: object = None
  """Dataclass of RewardTermCfg fields."""
  terminations: object = None
  """Dataclass of TerminationTermCfg fields."""
  events: object = None
  """Dataclass of EventTermCfg fields."""
  commands: object = None
  """Dataclass of CommandTermCfg fields."""
  curriculum: object = None
  """Dataclass of CurriculumTermCfg fields."""
  metrics: object = None
  """Dataclass of MetricTermCfg fields."""
  profiles: object = None
  """Dataclass of ProfileTermCfg fields: binned profiles that `coordex-eval` records (not used in training)."""
  device: str = "cpu"
  """cpu, cuda or cuda:N."""
  seed: int = 42
  """Seed of torch's generators for this env (events, noise, commands)."""
  capture_managers: bool = True
  """On cuda, replay the per-step manager work as CUDA graphs (see sim.tensor_graph for what terms
  must then avoid). Off, or on the cpu, every term runs eagerly each step."""
  eval_overrides: tuple[str, ...] = ()
  """key=value overrides that evaluation (coordex-eval, the pipeline's eval stage) applies on top of the
  run's settings: training-only helpers off, e.g. NoDemoRSI's resets into later stages, whose starts
  would count as the policy's own progress. `eval_overrides=[]` evaluates with them on."""

  def __post_init__(self) -> None:
    if self.decimation < 1:
      raise ValueError(f"decimation must be >= 1 physics steps per control step, got {self.decimation}")
    if self.episode_length_s <= 0:
      raise ValueError(f"episode_length_s must be positive, got {self.episode_length_s}")
    check_ranges(self)
    check_entities(self)
