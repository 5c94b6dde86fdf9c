"""Cart-pole balancing: the smallest task that exercises every manager; learns in about a minute on a CPU."""

from __future__ import annotations

from dataclasses import dataclass, field

from coordex import mdp
from coordex.assets import assets_dir
from coordex.envs import TaskCfg
from coordex.managers import (
  EventTermCfg,
  GaussianNoiseCfg,
  MetricTermCfg,
  ObsGroupCfg,
  ObsTermCfg,
  RewardTermCfg,
  TerminationTermCfg,
  term,
)
from coordex.scene import ActuatorCfg, EntityCfg, SceneCfg
from coordex.sim import SimCfg
from coordex.train.agent_cfg import MlpCfg, PpoAlgorithmCfg, PpoRunnerCfg

_POLE = {"entity": "cartpole", "joint_names": ("hinge",)}
_CART = {"entity": "cartpole", "joint_names": ("slider",)}


def cartpole_entity() -> EntityCfg:
  return EntityCfg(
    xml_path=assets_dir() / "cartpole" / "cartpole.xml",
    actuators=(ActuatorCfg(joint_names=("slider",), stiffness=40.0, damping=4.0, effort_limit=40.0),),
  )


@dataclass
class CartpoleActions:
  cart: mdp.JointPositionActionCfg = term(mdp.JointPositionActionCfg, entity="cartpole", joint_names=("slider",), scale=1.0)


@dataclass
class CartpoleActorObs(ObsGroupCfg):
  enable_corruption: bool = True
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, params={"entity": "cartpole"}, noise=GaussianNoiseCfg(0.01))
  joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, params={"entity": "cartpole"}, noise=GaussianNoiseCfg(0.01))


@dataclass
class CartpoleCriticObs(ObsGroupCfg):
  joint_pos: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_pos_rel, params={"entity": "cartpole"})
  joint_vel: ObsTermCfg = term(ObsTermCfg, func=mdp.joint_vel, params={"entity": "cartpole"})


@dataclass
class CartpoleObservations:
  actor: CartpoleActorObs = field(default_factory=CartpoleActorObs)
  critic: CartpoleCriticObs = field(default_factory=CartpoleCriticObs)


@dataclass
class CartpoleRewards:
  alive: RewardTermCfg = term(RewardTermCfg, func=mdp.is_alive, weight=1.0)
  terminating: RewardTermCfg = term(RewardTermCfg, func=mdp.is_terminated, weight=-2.0)
  pole_upright: RewardTermCfg = term(
    RewardTermCfg, func=mdp.joint_pos_target_l2, weight=-1.0, params={"target": 0.0, **_POLE}
  )
  cart_vel: RewardTermCfg = term(RewardTermCfg, func=mdp.joint_vel_l2, weight=-0.01, params=dict(_CART))


@dataclass
class CartpoleTerminations:
  time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)
  pole_fell: TerminationTermCfg = term(
    TerminationTermCfg, func=mdp.joint_pos_out_of_bounds, params={"bounds": (-0.4, 0.4), **_POLE}
  )
  cart_out: TerminationTermCfg = term(
    TerminationTermCfg, func=mdp.joint_pos_out_of_bounds, params={"bounds": (-2.5, 2.5), **_CART}
  )


@dataclass
class CartpoleEvents:
  reset_joints: EventTermCfg = term(
    EventTermCfg, func=mdp.reset_joints_by_offset, mode="reset",
    params={"entity": "cartpole", "position_range": (-0.15, 0.15), "velocity_range": (-0.1, 0.1)},
  )


@dataclass
class CartpoleMetrics:
  pole_angle: MetricTermCfg = term(MetricTermCfg, func=mdp.joint_pos_target_l2, params={"target": 0.0, **_POLE})


def _cartpole_agent() -> PpoRunnerCfg:
  return PpoRunnerCfg(
    num_steps_per_env=32, max_iterations=60, save_interval=20, init_noise_std=0.5,
    actor=MlpCfg(hidden_dims=(32, 32)), critic=MlpCfg(hidden_dims=(32, 32)),
    algorithm=PpoAlgorithmCfg(num_mini_batches=2, learning_rate=1e-3, entropy_coef=0.001),
  )


@dataclass
class CartpoleCfg(TaskCfg, task="Cartpole"):
  scene: SceneCfg = field(default_factory=lambda: SceneCfg(num_envs=64, entities={"cartpole": cartpole_entity()}, ground=False))
  sim: SimCfg = field(default_factory=lambda: SimCfg(timestep=1 / 120, iterations=2, ls_iterations=4))
  decimation: int = 2
  episode_length_s: float = 5.0
  actions: CartpoleActions = field(default_factory=CartpoleActions)
  observations: CartpoleObservations = field(default_factory=CartpoleObservations)
  rewards: CartpoleRewards = field(default_factory=CartpoleRewards)
  terminations: CartpoleTerminations = field(default_factory=CartpoleTerminations)
  events: CartpoleEvents = field(default_factory=CartpoleEvents)
  metrics: CartpoleMetrics = field(default_factory=CartpoleMetrics)
  agent: PpoRunnerCfg = field(default_factory=_cartpole_agent)
  cpu_num_envs: int = 64  # fast enough on a CPU, and fewer worlds learn less reliably
