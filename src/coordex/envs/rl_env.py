"""ManagerBasedRlEnv: batched MuJoCo-Warp worlds driven by managers built from a config."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import torch

from coordex.envs.env_cfg import ManagerBasedRlEnvCfg
from coordex.managers import (
  ActionManager,
  CommandManager,
  CurriculumManager,
  EventManager,
  MetricsManager,
  ObservationManager,
  RewardManager,
  TerminationManager,
)
from coordex.scene import Scene
from coordex.sim import Simulation, resolve_device
from coordex.sim.capture_check import CaptureHazards, watched
from coordex.sim.tensor_graph import TensorGraph


MAX_CAPTURED_RESET_SIZE = 128
"""Resets of more worlds at once (the first falls of a fresh policy) run eagerly."""


class ManagerBasedRlEnv(gym.Env):
  """One step: action -> physics substeps (one graph launch) -> health check -> terminations ->
  rewards -> reset of finished worlds -> interval events -> commands -> observations.

  On cuda the manager work before the resets and after them runs as two captured CUDA graphs
  (`cfg.capture_managers`), and the reset of the finished worlds as a third, one per number of
  worlds reset, followed by the simulation's captured forward where the task needs fresh kinematics
  after resets; so a step costs a handful of launches and one host sync (which worlds ended).

  Worlds whose state went non-finite or whose contact/constraint buffers overflowed are ended
  (counted under Sim/ in the logs, reward zeroed) and reset, so they never reach the learner.
  """

  metadata = {"render_modes": ["rgb_array"]}
  is_vector_env = True

  def __init__(self, cfg: ManagerBasedRlEnvCfg):
    self.cfg = cfg
    self.device, _ = resolve_device(cfg.device)
    torch.manual_seed(cfg.seed)
    self.num_envs = cfg.scene.num_envs
    self.scene = Scene(cfg.scene, self.device)
    self.sim = Simulation(self.scene.mj_model, cfg.sim, self.num_envs, cfg.device, cfg.decimation)
    self.physics_dt = cfg.sim.timestep
    self.step_dt = cfg.sim.timestep * cfg.decimation
    self.max_episode_length_s = cfg.episode_length_s
    self.max_episode_length = math.ceil(cfg.episode_length_s / self.step_dt)
    self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
    self.common_step_counter = 0
    self.extras: dict = {}
    self.state_cache: dict = {}  # derived state shared by terms (mdp.state); cleared when the state changes
    # Running counts stay on the device: reading them every step would stall a GPU pipeline.
    self._fault_counts = torch.zeros(2, dtype=torch.long, device=self.device)

    # Order matters: observation terms may read commands and the last action.
    self.event_manager = EventManager(cfg.events, self)
    self.command_manager = CommandManager(cfg.commands, self)
    self.action_manager = ActionManager(cfg.actions, self)
    self.termination_manager = TerminationManager(cfg.terminations, self)
    self.reward_manager = RewardManager(cfg.rewards, self)
    self.curriculum_manager = CurriculumManager(cfg.curriculum, self)
    self.metrics_manager = MetricsManager(cfg.metrics, self)
    self._reset_state(torch.arange(self.num_envs, device=self.device))
    if self.event_manager.has("startup"):
      self.event_manager.apply("startup")
    self.sim.forward()
    self.observation_manager = ObservationManager(cfg.observations, self)
    self._all_ids = torch.arange(self.num_envs, device=self.device)
    # Curriculum terms change Python-side settings (ranges, weights) that a replayed graph would freeze.
    capture = cfg.capture_managers and cfg.sim.use_graph and not self.curriculum_manager.terms
    self._score_graph = TensorGraph("score step", self._score_step_eager, self.device, capture)
    self._observe_graph = TensorGraph("observe", self._observe_eager, self.device, capture)
    # The forward after a reset runs solver loops as conditional graph nodes, which cannot be recorded
    # into a torch capture: it runs as the simulation's own graph right after the captured reset.
    self._capture_resets = capture and self.device.type == "cuda"
    self._reset_graphs: dict[int, tuple[torch.Tensor, list[str], TensorGraph]] = {}
    self.reset_counts = {"replayed": 0, "eager": 0}
    """How the steps' resets of finished worlds ran: replayed from a captured graph, or eagerly."""
    self.reset()

    obs_dims = self.observation_manager.group_dims
    self.single_observation_space = gym.spaces.Dict(
      {g: gym.spaces.Box(-np.inf, np.inf, (d,), np.float32) for g, d in obs_dims.items()}
    )
    self.single_action_space = gym.spaces.Box(-np.inf, np.inf, (self.action_manager.action_dim,), np.float32)
    self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
    self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)

  # ------------------------------------------------------------------------------------------------
  def reset(self, *, seed: int | None = None, options: dict | None = None):
    if seed is not None:
      torch.manual_seed(seed)
      self.event_manager.seed(seed)
    self.extras.setdefault("log", {}).update(self._reset_idx(self._all_ids))
    self.obs = self.observation_manager.compute()
    return self.obs, self.extras

  def step(self, action: torch.Tensor):
    self.action_manager.process(action.to(self.device))
    self.action_manager.apply()
    self.sim.step()
    self.common_step_counter += 1
    done, nonfinite, overflow = self._score_step()
    # Replays do not run Python: what a phase left in the cache is stale once resets edit the state.
    self.state_cache.clear()

    self.extras = {"log": {}}
    reset_ids = done.nonzero(as_tuple=False).squeeze(-1)
    if reset_ids.numel():
      self._count_faults(nonfinite, overflow)
      self.extras["log"].update(self._reset_finished(reset_ids))
    if self.event_manager.has("interval"):
      self.event_manager.apply("interval", dt=self.step_dt)
    self.obs = self._observe()
    self.state_cache.clear()
    self.extras["time_outs"] = self.time_outs
    return self.obs, self.reward, self.terminated, self.time_outs, self.extras

  def _score_step_eager(self) -> tuple[torch.Tensor, ...]:
    """After physics: health check, terminations, rewards and metrics (captured as one graph on cuda)."""
    # Each phase starts from an empty cache: the state changed since the last one, and a capture
    # that failed half-way leaves never-computed tensors behind.
    self.state_cache.clear()
    self.episode_length_buf += 1
    nonfinite, overflow = self.sim.faulty_worlds()
    faulty = nonfinite | overflow
    done = self.termination_manager.compute() | faulty
    valid = ~faulty
    terminated = self.termination_manager.terminated | faulty
    time_outs = self.termination_manager.time_outs & valid
    reward = self.reward_manager.compute(self.step_dt, valid=valid)
    self.metrics_manager.compute(valid=valid)
    return done, nonfinite, overflow, terminated, time_outs, reward

  def _score_step(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    done, nonfinite, overflow, self.terminated, self.time_outs, self.reward = self._score_graph()
    return done, nonfinite, overflow

  def _observe_eager(self) -> dict[str, torch.Tensor]:
    """After resets: advance the commands, then observe (captured as one graph on cuda)."""
    self.state_cache.clear()
    # Commands move on only after rewards scored the step against the command the policy saw.
    self.command_manager.step(self.step_dt)
    return self.observation_manager.compute()

  def _observe(self) -> dict[str, torch.Tensor]:
    return self._observe_graph()

  # ------------------------------------------------------------------------------------------------
  def _reset_state(self, env_ids: torch.Tensor) -> None:
    """Put worlds back at the scene's default pose, then let reset events perturb it."""
    n = env_ids.numel()
    qpos = self.scene.default_qpos.expand(n, -1)
    qvel = torch.zeros(n, self.sim.qvel.shape[1], device=self.device)
    self.sim.reset(env_ids, qpos, qvel)
    if self.event_manager.has("reset"):
      self.event_manager.apply("reset", env_ids)
    self.state_cache.clear()

  def _reset_finished(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    """Reset the worlds whose episodes ended; on cuda through a graph captured for that many worlds.

    The ended worlds are a different subset every step, but how many there are takes few values
    (a handful per step once the policy walks), so each count gets its own captured reset, with
    the ids as the graph's input: a reset then costs one launch instead of about 120. The forward
    after it is the simulation's own captured graph, over all worlds (unchanged ones recompute the
    same kinematics). Resets are captured only once the scoring step is: a reset reads what scoring
    wrote (which worlds failed), and a replay must read the buffers that later scorings write.
    """
    k = env_ids.numel()
    if not self._capture_resets or k > MAX_CAPTURED_RESET_SIZE or not self._score_graph.captured:
      self.reset_counts["eager"] += 1
      return self._reset_idx(env_ids)
    if k not in self._reset_graphs:
      ids = torch.zeros(k, dtype=torch.long, device=self.device)
      keys: list[str] = []

      def reset_and_log(ids=ids, keys=keys) -> torch.Tensor:
        log = self._reset_idx(ids, forward=False)
        keys[:] = list(log)
        # One stacked output: a graph's outputs are cloned per replay, one tensor is one launch.
        return torch.stack([v.reshape(()).float() for v in log.values()]) if log else ids.new_zeros(0).float()

      # One eager run first (its own real work), the capture on the second reset of this many worlds.
      graph = TensorGraph(f"reset of {k} worlds", reset_and_log, self.device, warmup=1)
      self._reset_graphs[k] = (ids, keys, graph)
    ids, keys, graph = self._reset_graphs[k]
    ids.copy_(env_ids)
    values = graph()
    self._forward_after_reset()
    self.reset_counts["replayed" if graph.captured else "eager"] += 1
    if graph.failed:
      self._capture_resets = False
    return dict(zip(keys, values.unbind()))

  def _reset_idx(self, env_ids: torch.Tensor, forward: bool = True) -> dict[str, torch.Tensor]:
    """Reset the worlds env_ids; returns the episode logs of the episodes that ended there.

    The forward (`sim.reset_forward`) comes after every manager's reset, so those must not read
    kinematics (they clear buffers and draw commands); observations after the reset see fresh ones.
    """
    self.state_cache.clear()
    self.curriculum_manager.compute(env_ids)
    self._reset_state(env_ids)
    log: dict[str, torch.Tensor] = {}
    for manager in (
      self.action_manager,
      self.reward_manager,
      self.termination_manager,
      self.command_manager,
      self.curriculum_manager,
      self.metrics_manager,
      self.event_manager,
    ):
      log.update(manager.reset(env_ids))
    if hasattr(self, "observation_manager"):
      self.observation_manager.reset(env_ids)
    self.episode_length_buf.index_fill_(0, env_ids, 0)
    if forward:
      self._forward_after_reset()
    self.state_cache.clear()
    return log

  def _forward_after_reset(self) -> None:
    """The forward `sim.reset_forward` asks for (over all worlds)."""
    if self.cfg.sim.reset_forward == "full":
      self.sim.forward()
    elif self.cfg.sim.reset_forward == "kinematics":
      self.sim.forward_kinematics()

  def _count_faults(self, nonfinite: torch.Tensor, overflow: torch.Tensor) -> None:
    counts = torch.stack([nonfinite.sum(), overflow.sum()])
    self._fault_counts += counts
    log = self.extras["log"]
    log["Sim/nonfinite_worlds"] = counts[0].float()
    log["Sim/overflow_worlds"] = counts[1].float()
    log["Sim/faults_total"] = self._fault_counts.sum().float()

  @property
  def managers_captured(self) -> bool:
    """True once the per-step manager work replays as CUDA graphs."""
    return self._score_graph.captured and self._observe_graph.captured

  def record_capture_hazards(self) -> CaptureHazards:
    """From now on, run the work that CUDA graphs capture (scoring, observing, resets of finished worlds)
    under a recorder of the ops a capture cannot hold, counting warm-up calls as the graphs do: a CPU
    check, for tests, of what only a GPU run would show. Its `report()` lists each op and its source line."""
    hazards = CaptureHazards()
    self._score_graph.record_hazards(hazards)
    self._observe_graph.record_hazards(hazards)
    # One reset graph per number of worlds reset, captured on the second reset of that many.
    self._reset_idx = watched(self._reset_idx, hazards, warmup=1, key=lambda env_ids, **_: env_ids.numel())
    return hazards

  @property
  def sim_faults(self) -> dict[str, int]:
    """Worlds reset so far because of non-finite state or buffer overflow."""
    nonfinite, overflow = self._fault_counts.tolist()
    return {"nonfinite": nonfinite, "overflow": overflow}

  def describe(self) -> str:
    parts = [
      f"{self.num_envs} worlds on {self.device}, control {1 / self.step_dt:.0f} Hz "
      f"(physics {1 / self.physics_dt:.0f} Hz x {self.cfg.decimation}), episode {self.max_episode_length} steps",
      self.observation_manager.describe(),
      self.action_manager.describe(),
      self.reward_manager.describe(),
      self.termination_manager.describe(),
      self.event_manager.describe(),
    ]
    return "\n".join(parts)

  def close(self) -> None:
    pass
