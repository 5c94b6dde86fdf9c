"""NoDemoRSI: demonstration-free reference-state initialisation over task stages (paper App. B,
tab:nodemo-rsi-cfg).

A task splits an episode into stages with one-way gates (`gate(env, stage) -> bool`, the current
stage's completion). `StageCommand` keeps each world's stage (its one-hot is the command, an
observation) and a ring buffer of snapshots per stage k >= 1: the full qpos and qvel of a world
shortly after it entered stage k, plus the object's start height. `reset_to_stage_snapshot` (a
reset event, declared after the others) assigns each resetting world a stage and writes a stored
snapshot there exactly, or leaves the default reset for stage 0.

- **Capture.** Entering stage k marks the world pending; from the next step on, the first step on
  which it is still in stage k, has dwelt `min_dwell_steps[k]` steps there and is settled (root
  height, root, joint and object speeds under the limits) is stored, FIFO over `capacity` entries.
  Worlds inserting into one stage in the same step take consecutive slots.
- **Success rates.** A reset at stage k succeeds if its episode reaches stage k + 1. Per stage,
  EMA'd successes s and attempts a (each new attempt decays both by `success_decay`) give
  SR = (s + w p0) / (a + w), a Beta-style prior of weight w = 4 at p0 = 0.5.
- **Unlocking.** Stage k >= 1 unlocks (for good) once stage k - 1 is unlocked with SR above
  `unlock_success` and buffer k holds `min_snapshots`. A newly unlocked stage's share is capped,
  the cap rising from `ramp_initial_share` to the stage's full share over its first `ramp_attempts` attempts.
- **Shares.** Adaptive: weight max(1 - SR_k, floor)^power x log(1 + occupancy_k) over unlocked
  stages (stage 0's occupancy counts as a full buffer). Consolidation (all unlocked stages at SR >=
  0.80, until one falls below 0.75) gives stage 0 a share of 0.85. Non-adaptive: stage 0 0.3, the
  rest split by `fixed_weights`. What a cap removes goes to stage 0.

Everything is tensor code without host reads, so the capture and the resets run inside captured
CUDA graphs. Logs (per stage): buffer fill, success rate, share of the last resets, unlocked, and
whether consolidation is on.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch

from coordex.managers.command_manager import CommandTerm, CommandTermCfg
from coordex.mdp import state


def success_rate(successes: torch.Tensor, attempts: torch.Tensor, prior_weight: float, prior_mean: float) -> torch.Tensor:
  return (successes + prior_weight * prior_mean) / (attempts + prior_weight)


def update_unlocked(unlocked: torch.Tensor, sr: torch.Tensor, fill: torch.Tensor, min_snapshots: int,
                    threshold: float) -> torch.Tensor:
  """Stage 0 is always unlocked; stage k once stage k-1 is, with SR_{k-1} > threshold and fill_k >= min."""
  out = unlocked.clone()
  out[0].fill_(True)  # fill_, not `out[0] = True`, which copies through a host tensor (no capture on CUDA)
  for k in range(1, out.numel()):
    out[k] = out[k] | (out[k - 1] & (sr[k - 1] > threshold) & (fill[k] >= min_snapshots))
  return out


def update_consolidation(on: torch.Tensor, sr: torch.Tensor, unlocked: torch.Tensor, enter: float,
                         exit: float) -> torch.Tensor:
  """Enter when every unlocked stage (and more than stage 0) is at SR >= enter; leave when one falls below exit."""
  tracked = unlocked.clone()
  all_good = torch.all(torch.where(tracked, sr >= enter, True)) & tracked[1:].any()
  any_bad = torch.any(tracked & (sr < exit))
  return torch.where(on, ~any_bad, all_good)


def stage_probabilities(cfg: StageCommandCfg, sr: torch.Tensor, fill: torch.Tensor, unlocked: torch.Tensor,
                        consolidating: torch.Tensor, attempts: torch.Tensor,
                        fixed_weights: torch.Tensor | None = None) -> torch.Tensor:
  """(S,) probability of each stage for the next resets (locked stages 0, summing to 1).

  `fixed_weights` (S,) (0 for stage 0, then cfg.fixed_weights) is made from the config when not
  given; a caller inside a captured graph passes it prebuilt (no host-to-device copies there)."""
  later = unlocked.clone()
  later[0].fill_(False)
  if cfg.adaptive:
    occupancy = fill.float().clone()
    occupancy[0].fill_(cfg.capacity)
    weight = torch.clamp(1.0 - sr, min=cfg.difficulty_floor) ** cfg.difficulty_power * torch.log1p(occupancy)
    weight = torch.where(unlocked, weight, torch.zeros_like(weight))
    adaptive = weight / weight.sum().clamp(min=1e-12)
    rest = torch.where(later, weight, torch.zeros_like(weight))
    consolidated = (1.0 - cfg.consolidation_share) * rest / rest.sum().clamp(min=1e-12)
    consolidated[0] = torch.where(later.any(), cfg.consolidation_share, 1.0)
    p = torch.where(consolidating, consolidated, adaptive)
  else:
    fixed = _fixed_weights(cfg, sr.device) if fixed_weights is None else fixed_weights
    rest = torch.where(later, fixed, torch.zeros_like(fixed))
    p = (1.0 - cfg.fixed_stage0_share) * rest / rest.sum().clamp(min=1e-12)
    p[0] = torch.where(later.any(), cfg.fixed_stage0_share, 1.0)
  # A stage's share rises from the initial share to its full share p over its first ramp_attempts attempts.
  progress = torch.clamp(attempts / cfg.ramp_attempts, max=1.0)
  ramp = cfg.ramp_initial_share + (p - cfg.ramp_initial_share).clamp(min=0.0) * progress
  capped = torch.minimum(p, ramp)
  capped[0] = p[0]
  capped[0] = capped[0] + (p - capped).sum()
  return capped


def _fixed_weights(cfg: StageCommandCfg, device: torch.device) -> torch.Tensor:
  return torch.tensor([0.0, *cfg.fixed_weights], device=device)


class StageCommand(CommandTerm):
  cfg: StageCommandCfg

  def __init__(self, env: Any, cfg: StageCommandCfg):
    super().__init__(env, cfg)
    if cfg.gate is None:
      raise ValueError("a StageCommand needs gate=f(env, stage, ...) -> (N,) bool, the current stage's completion")
    n, S, dev = env.num_envs, cfg.num_stages, env.device
    self.stage = torch.zeros(n, dtype=torch.long, device=dev)
    """Current stage per world; num_stages once the last stage is complete (the task's success)."""
    self.attempt_stage = torch.zeros(n, dtype=torch.long, device=dev)
    self.dwell = torch.zeros(n, dtype=torch.long, device=dev)
    self.pending = torch.zeros(n, dtype=torch.bool, device=dev)
    self.advanced = torch.zeros(n, dtype=torch.bool, device=dev)
    """Whether the world's stage went up at the end of the last step (the stage-progress bonus)."""
    self.object_start_z = torch.zeros(n, device=dev)
    nq, nv = env.sim.qpos.shape[1], env.sim.qvel.shape[1]
    # One spare row per stage: worlds that do not insert write there.
    self.qpos_buffer = torch.zeros(S, cfg.capacity + 1, nq, device=dev)
    self.qvel_buffer = torch.zeros(S, cfg.capacity + 1, nv, device=dev)
    self.start_z_buffer = torch.zeros(S, cfg.capacity + 1, device=dev)
    self.head = torch.zeros(S, dtype=torch.long, device=dev)
    self.fill = torch.zeros(S, dtype=torch.long, device=dev)
    self.successes = torch.zeros(S, device=dev)
    self.attempts = torch.zeros(S, device=dev)
    self.attempts_total = torch.zeros(S, device=dev)
    self.unlocked = torch.zeros(S, dtype=torch.bool, device=dev)
    self.unlocked[0] = True
    self.consolidating = torch.zeros((), dtype=torch.bool, device=dev)
    self.last_shares = torch.zeros(S, device=dev)
    self._min_dwell = torch.tensor(cfg.min_dwell_steps, device=dev)
    self._eye = torch.eye(S, device=dev)
    self._fixed_weights = _fixed_weights(cfg, dev)
    self._ent = env.scene[cfg.entity]

  @property
  def command(self) -> torch.Tensor:
    return self._eye[self.stage.clamp(max=self.cfg.num_stages - 1)]

  @property
  def success_rates(self) -> torch.Tensor:
    return success_rate(self.successes, self.attempts, self.cfg.prior_weight, self.cfg.prior_mean)

  def resample(self, env_mask: torch.Tensor) -> None:
    pass

  # -- every step ----------------------------------------------------------------------------------
  def _settled(self) -> torch.Tensor:
    cfg, env = self.cfg, self.env
    ent = self._ent
    d = ent.root_dof_adr
    qvel = env.sim.qvel
    ok = state.root_pos_w(env, cfg.entity)[:, 2] >= cfg.min_root_height
    ok &= torch.linalg.norm(qvel[:, d : d + 3], dim=1) < cfg.max_root_lin_vel
    ok &= torch.linalg.norm(qvel[:, d + 3 : d + 6], dim=1) < cfg.max_root_ang_vel
    ok &= torch.linalg.norm(qvel[:, ent.joint_dof_adr], dim=1) < cfg.max_joint_vel_norm
    if cfg.object is not None:
      od = env.scene[cfg.object].root_dof_adr
      ok &= torch.linalg.norm(qvel[:, od : od + 3], dim=1) < cfg.max_object_lin_vel
      ok &= torch.linalg.norm(qvel[:, od + 3 : od + 6], dim=1) < cfg.max_object_ang_vel
    return ok

  def update(self, dt: float) -> None:
    cfg, env = self.cfg, self.env
    running = env.episode_length_buf > 0  # worlds reset in this step keep what the reset wrote
    self.dwell += running.long()  # steps spent in the stage since entering it, this one included
    in_range = self.stage < cfg.num_stages
    dwell_ok = self.dwell >= self._min_dwell[self.stage.clamp(max=cfg.num_stages - 1)]
    passed = cfg.gate(env, self.stage, **cfg.gate_params) & in_range & running
    # A state that already passes its stage's gate has left the stage: not a start for it.
    capture = self.pending & running & in_range & dwell_ok & ~passed & self._settled()
    self._insert(capture)
    self.pending &= ~capture
    self.advanced.copy_(passed)
    self.stage += passed.long()
    # In place: the observe step is a captured graph, and replays keep using these very tensors.
    self.pending.copy_(torch.where(passed, self.stage < cfg.num_stages, self.pending))
    self.dwell.copy_(torch.where(passed, torch.zeros_like(self.dwell), self.dwell))

  def _insert(self, capture: torch.Tensor) -> None:
    cfg, sim = self.cfg, self.env.sim
    for k in range(1, cfg.num_stages):
      mask = capture & (self.stage == k)
      rank = torch.cumsum(mask.long(), 0) - 1
      slot = torch.where(mask, (self.head[k] + rank) % cfg.capacity, torch.full_like(rank, cfg.capacity))
      count = mask.sum()
      self.qpos_buffer[k].index_copy_(0, slot, sim.qpos)
      self.qvel_buffer[k].index_copy_(0, slot, sim.qvel)
      self.start_z_buffer[k].index_copy_(0, slot, self.object_start_z)
      self.head[k] = (self.head[k] + count) % cfg.capacity
      self.fill[k] = torch.clamp(self.fill[k] + count, max=cfg.capacity)

  def _object_z(self) -> torch.Tensor:
    if self.cfg.object is None:
      return torch.zeros_like(self.object_start_z)
    return state.root_pos_w(self.env, self.cfg.object)[:, 2]

  # -- resets ------------------------------------------------------------------------------------
  def _record_outcomes(self, env_ids: torch.Tensor) -> None:
    cfg = self.cfg
    ran = (self.env.episode_length_buf[env_ids] > 0).float()
    attempt = self.attempt_stage[env_ids]
    success = (self.stage[env_ids] > attempt).float() * ran
    n = torch.zeros_like(self.attempts).index_add_(0, attempt, ran)
    s = torch.zeros_like(self.successes).index_add_(0, attempt, success)
    decay = cfg.success_decay ** n
    self.attempts.copy_(decay * self.attempts + n)
    self.successes.copy_(decay * self.successes + s)
    self.attempts_total += n

  def draw(self, env_ids: torch.Tensor) -> None:
    """Record the ended episodes' outcomes, pick each world's start stage and write its snapshot."""
    cfg, sim = self.cfg, self.env.sim
    self._record_outcomes(env_ids)
    sr = self.success_rates
    self.unlocked.copy_(update_unlocked(self.unlocked, sr, self.fill, cfg.min_snapshots, cfg.unlock_success))
    self.consolidating.copy_(update_consolidation(self.consolidating, sr, self.unlocked, cfg.consolidation_enter,
                                                  cfg.consolidation_exit))
    p = stage_probabilities(cfg, sr, self.fill, self.unlocked, self.consolidating, self.attempts_total,
                            self._fixed_weights)
    n = env_ids.numel()
    cdf = torch.cumsum(p, 0)
    target = torch.searchsorted(cdf, (torch.rand(n, device=p.device) * cdf[-1])[:, None]).squeeze(1)
    target = target.clamp(max=cfg.num_stages - 1)
    usable = (self.fill[target] > 0) & cfg.rsi
    target = torch.where(usable, target, torch.zeros_like(target))
    index = (torch.rand(n, device=p.device) * self.fill[target].float()).long()
    index = torch.minimum(index, (self.fill[target] - 1).clamp(min=0))
    stored = (target > 0)[:, None]
    sim.qpos[env_ids] = torch.where(stored, self.qpos_buffer[target, index], sim.qpos[env_ids])
    sim.qvel[env_ids] = torch.where(stored, self.qvel_buffer[target, index], sim.qvel[env_ids])
    self.object_start_z[env_ids] = torch.where(target > 0, self.start_z_buffer[target, index], self._object_z()[env_ids])
    self.stage[env_ids] = target
    self.attempt_stage[env_ids] = target
    # index_fill_, not `x[env_ids] = 0`: a Python value put at tensor indices is copied to the GPU first.
    self.dwell.index_fill_(0, env_ids, 0)
    self.pending.index_fill_(0, env_ids, False)
    self.advanced.index_fill_(0, env_ids, False)
    self.last_shares.copy_(torch.zeros_like(self.last_shares).index_add_(0, target, torch.ones(n, device=p.device)) / n)

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    log = super().reset(env_ids)
    sr = self.success_rates
    for k in range(self.cfg.num_stages):
      log[f"success_{k}"] = sr[k]
      log[f"share_{k}"] = self.last_shares[k]
      if k:
        log[f"fill_{k}"] = self.fill[k].float()
        log[f"unlocked_{k}"] = self.unlocked[k].float()
    log["consolidating"] = self.consolidating.float()
    return log


@dataclass
class StageCommandCfg(CommandTermCfg):
  cls: type[CommandTerm] = StageCommand
  resampling_time_range: tuple[float, float] = (1.0e9, 1.0e9)
  """Unused: stages change by their gates, starts by reset_to_stage_snapshot."""
  num_stages: int = 3
  """Stages 0 .. num_stages - 1; completing the last one is the task's success (stage == num_stages)."""
  stage_weights: tuple[float, ...] = (1.0, 1.0, 1.0)
  """w_i of the staged reward r = sum_i w_i 1[s = i] r_i (the reward terms declared with `stages`)."""
  rsi: bool = True
  """Reset worlds into stored stages. False: every episode starts at stage 0 (the ablation without
  NoDemoRSI); stages, snapshots and success rates are still tracked and logged."""
  gate: Callable[..., torch.Tensor] | None = None
  """gate(env, stage, **gate_params) -> (N,) bool: the world's current stage is complete."""
  gate_params: dict[str, Any] = field(default_factory=dict)
  entity: str = "robot"
  object: str | None = None
  """The manipulated object: its speed filters snapshots, its start height is stored with them."""
  capacity: int = 512
  min_snapshots: int = 128
  min_dwell_steps: tuple[int, ...] = (0, 12, 6)
  min_root_height: float = 0.5
  max_root_lin_vel: float = 0.4
  max_root_ang_vel: float = 0.75
  max_joint_vel_norm: float = 10.0
  max_object_lin_vel: float = 1.0
  max_object_ang_vel: float = 1.0
  adaptive: bool = True
  success_decay: float = 0.98
  prior_weight: float = 4.0
  prior_mean: float = 0.5
  difficulty_floor: float = 0.1
  difficulty_power: float = 1.0
  consolidation_enter: float = 0.80
  consolidation_exit: float = 0.75
  consolidation_share: float = 0.85
  fixed_stage0_share: float = 0.30
  fixed_weights: tuple[float, ...] = (2.0, 1.0)
  """Non-adaptive weights of stages 1 .. num_stages - 1."""
  unlock_success: float = 0.70
  ramp_initial_share: float = 0.05
  ramp_attempts: int = 1000

  def __post_init__(self) -> None:
    if len(self.min_dwell_steps) != self.num_stages:
      raise ValueError(f"min_dwell_steps {self.min_dwell_steps} needs one entry per stage ({self.num_stages})")
    if len(self.stage_weights) != self.num_stages or min(self.stage_weights) <= 0:
      raise ValueError(f"stage_weights {self.stage_weights} needs one positive weight per stage ({self.num_stages})")
    if len(self.fixed_weights) != self.num_stages - 1 or min(self.fixed_weights, default=1.0) <= 0:
      raise ValueError(f"fixed_weights {self.fixed_weights} needs one positive weight per stage after stage 0")


def reset_to_stage_snapshot(env: Any, env_ids: torch.Tensor, command: str = "stage") -> None:
  """NoDemoRSI's reset (declare it after the other reset events): a stored stage snapshot, or the default."""
  env.command_manager.terms[command].draw(env_ids)


def stage_advanced(env: Any, command: str = "stage") -> torch.Tensor:
  """1 on the step after a world's stage went up (the stage-progress bonus 1[s_t > s_t-1])."""
  return env.command_manager.terms[command].advanced.float()


def current_stage(env: Any, command: str = "stage") -> torch.Tensor:
  """The world's stage, num_stages once the last is complete (reduce="max": the furthest stage reached)."""
  return env.command_manager.terms[command].stage.float()


def stage_complete(env: Any, command: str = "stage") -> torch.Tensor:
  """The last stage is complete: the task's success."""
  term = env.command_manager.terms[command]
  return term.stage >= term.cfg.num_stages

