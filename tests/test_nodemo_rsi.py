"""NoDemoRSI: stage shares (locked, ramped, adaptive, consolidation, fixed), unlocking, the success
prior, and in an env: snapshots captured after a stage entry pass the filters, fill FIFO, and resets
write a stored snapshot exactly."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.managers import EventTermCfg
from coordex.mdp.nodemo_rsi import (
  StageCommandCfg,
  reset_to_stage_snapshot,
  stage_probabilities,
  success_rate,
  update_consolidation,
  update_unlocked,
)

CFG = StageCommandCfg(gate=lambda env, stage: torch.zeros_like(stage, dtype=torch.bool))


def _p(sr, fill, unlocked, consolidating=False, attempts=(0, 0, 0), cfg=CFG):
  return stage_probabilities(cfg, torch.tensor(sr), torch.tensor(fill), torch.tensor(unlocked),
                             torch.tensor(consolidating), torch.tensor(attempts, dtype=torch.float32))


def test_only_stage_zero_before_any_unlock():
  torch.testing.assert_close(_p([0.5, 0.5, 0.5], [0, 300, 300], [True, False, False]), torch.tensor([1.0, 0.0, 0.0]))


def test_a_new_stage_is_ramped_from_five_percent_then_weighted_by_difficulty_and_occupancy():
  p = _p([0.9, 0.2, 0.5], [0, 200, 0], [True, True, False])
  torch.testing.assert_close(p, torch.tensor([0.95, 0.05, 0.0]))
  p = _p([0.9, 0.2, 0.5], [0, 200, 0], [True, True, False], attempts=(0, 1000, 0))
  w0, w1 = 0.1 * torch.log1p(torch.tensor(512.0)), 0.8 * torch.log1p(torch.tensor(200.0))
  full = torch.stack([w0, w1, torch.tensor(0.0)]) / (w0 + w1)
  torch.testing.assert_close(p, full)
  # Half way through the ramp, half way from 5% to the full share (not capped at 0.05 + 0.95 / 2).
  p = _p([0.9, 0.2, 0.5], [0, 200, 0], [True, True, False], attempts=(0, 500, 0))
  assert float(p[1]) == pytest.approx(0.05 + 0.5 * (float(full[1]) - 0.05)) and float(p.sum()) == pytest.approx(1.0)


def test_consolidation_and_fixed_shares():
  p = _p([0.9, 0.9, 0.85], [0, 512, 256], [True, True, True], consolidating=True, attempts=(0, 2000, 2000))
  assert p[0] == pytest.approx(0.85) and p.sum() == pytest.approx(1.0)
  fixed = StageCommandCfg(gate=CFG.gate, adaptive=False)
  p = _p([0.5] * 3, [0, 512, 512], [True, True, True], attempts=(0, 2000, 2000), cfg=fixed)
  torch.testing.assert_close(p, torch.tensor([0.3, 0.7 * 2 / 3, 0.7 / 3]))


def test_unlocking_goes_stage_by_stage():
  sr, fill = torch.tensor([0.8, 0.6, 0.5]), torch.tensor([0, 200, 200])
  unlocked = update_unlocked(torch.tensor([True, False, False]), sr, fill, 128, 0.7)
  assert unlocked.tolist() == [True, True, False]  # stage 2 waits for stage 1's success rate
  assert update_unlocked(unlocked, torch.tensor([0.8, 0.75, 0.5]), fill, 128, 0.7).tolist() == [True, True, True]
  assert update_unlocked(torch.tensor([True, False, False]), sr, torch.tensor([0, 100, 0]), 128, 0.7).tolist() == \
    [True, False, False]


def test_consolidation_has_hysteresis_and_the_prior_starts_at_one_half():
  on, unlocked = torch.tensor(False), torch.tensor([True, True, False])
  on = update_consolidation(on, torch.tensor([0.85, 0.81, 0.0]), unlocked, 0.80, 0.75)
  assert bool(on)
  assert bool(update_consolidation(on, torch.tensor([0.85, 0.78, 0.0]), unlocked, 0.80, 0.75))
  assert not bool(update_consolidation(on, torch.tensor([0.85, 0.74, 0.0]), unlocked, 0.80, 0.75))
  assert float(success_rate(torch.tensor(0.0), torch.tensor(0.0), 4.0, 0.5)) == 0.5


# -- in an env ---------------------------------------------------------------------------------------
GATE_OPEN = torch.zeros(4, dtype=torch.bool)


def scripted_gate(env, stage):
  return GATE_OPEN.to(stage.device)


def _env() -> ManagerBasedRlEnv:
  cfg = make_task_cfg("G1Velocity")
  cfg.scene.num_envs, cfg.device = 4, "cpu"
  cfg.events.push_robot = None

  @dataclass
  class Commands(type(cfg.commands)):
    # Zero actions let the G1 sag and tip (about 0.9 rad/s): the angular limit is raised for that.
    stage: StageCommandCfg = field(default_factory=lambda: StageCommandCfg(
      gate=scripted_gate, min_dwell_steps=(0, 2, 1), min_snapshots=1, capacity=3, max_root_ang_vel=5.0))

  @dataclass
  class Events(type(cfg.events)):
    stage_reset: EventTermCfg = field(default_factory=lambda: EventTermCfg(func=reset_to_stage_snapshot, mode="reset",
                                                                            params={"command": "stage"}))

  commands, events = Commands(), Events()
  for name in vars(cfg.commands):
    setattr(commands, name, getattr(cfg.commands, name))
  for name in vars(cfg.events):
    setattr(events, name, getattr(cfg.events, name))
  cfg.commands, cfg.events = commands, events
  return ManagerBasedRlEnv(cfg)


def test_snapshots_are_captured_after_the_dwell_and_resets_write_them_exactly():
  torch.manual_seed(0)
  env = _env()
  term = env.command_manager.terms["stage"]
  zero = torch.zeros(env.num_envs, env.action_manager.action_dim)
  env.step(zero)
  GATE_OPEN[:] = torch.tensor([True, False, False, False])
  env.step(zero)  # world 0 enters stage 1
  GATE_OPEN[:] = False
  assert term.stage.tolist() == [1, 0, 0, 0] and term.pending[0]
  env.step(zero)
  assert int(term.fill[1]) == 0  # one step in stage 1: below the dwell of 2
  env.step(zero)
  assert int(term.fill[1]) == 1 and not term.pending[0]
  snapshot = env.sim.qpos[0].clone()
  torch.testing.assert_close(term.qpos_buffer[1, 0], snapshot)
  assert torch.equal(term.command[0], torch.tensor([0.0, 1.0, 0.0]))

  # Stage 0 succeeded often: stage 1 unlocks, and a reset there writes the stored state.
  term.successes[0], term.attempts[0], term.attempts_total[1] = 100.0, 100.0, 1000.0
  env._reset_idx(torch.arange(4))
  at_one = (term.stage == 1).nonzero().squeeze(-1)
  assert term.unlocked[1] and at_one.numel() > 0
  for w in at_one.tolist():
    torch.testing.assert_close(env.sim.qpos[w], snapshot)
  assert term.last_shares.sum() == pytest.approx(1.0)


def test_fallen_or_moving_worlds_are_not_stored_and_the_buffer_is_fifo():
  env = _env()
  term = env.command_manager.terms["stage"]
  ent = env.scene["robot"]
  zero = torch.zeros(env.num_envs, env.action_manager.action_dim)
  env.step(zero)
  term.stage[:] = 1
  term.pending[:] = True
  term.dwell[:] = 5
  env.sim.qvel[1, ent.root_dof_adr] = 2.0  # moving too fast
  term.update(env.step_dt)
  assert int(term.fill[1]) == 3 and int(term.head[1]) == 0  # three of four stored, wrapping the capacity of 3
  assert term.pending.tolist() == [False, True, False, False]
  # Once settled, world 1 is stored over the oldest entry.
  env.sim.qvel[1, ent.root_dof_adr] = 0.0
  term.update(env.step_dt)
  assert int(term.fill[1]) == 3 and int(term.head[1]) == 1
  torch.testing.assert_close(term.qpos_buffer[1, 0], env.sim.qpos[1])


def test_a_state_that_passes_its_stages_gate_is_not_stored_for_that_stage():
  env = _env()
  term = env.command_manager.terms["stage"]
  env.step(torch.zeros(env.num_envs, env.action_manager.action_dim))
  term.stage[:] = 1
  term.pending[:] = True
  term.dwell[:] = 5
  GATE_OPEN[:] = torch.tensor([True, False, False, False])  # world 0 completes stage 1 on this step
  term.update(env.step_dt)
  GATE_OPEN[:] = False
  assert int(term.fill[1]) == 3 and int(term.head[1]) == 0 and int(term.fill[2]) == 0  # worlds 1-3 only
  assert term.stage.tolist() == [2, 1, 1, 1] and term.pending.tolist() == [True, False, False, False]
  assert not any(torch.equal(term.qpos_buffer[1, i], env.sim.qpos[0]) for i in range(3))
