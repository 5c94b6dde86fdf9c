"""Reward, termination, event, command, curriculum and metrics managers and the env step, on the
Cartpole task with scripted terms (see scripted_terms.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import pytest
import torch
from scripted_terms import (
  NUM_ENVS,
  cartpole_cfg,
  const_value,
  env_index_value,
  envs_at_step,
  float_flags,
  must_not_run,
  record_call,
  run,
  silent_curriculum,
  step_counter_curriculum,
  step_value,
  zero_action,
)

from coordex import mdp
from coordex.envs import ManagerBasedRlEnv
from coordex.managers import (
  CommandManager,
  CurriculumTermCfg,
  EventTermCfg,
  MetricTermCfg,
  RewardTermCfg,
  TerminationTermCfg,
  term,
)

# --------------------------------------------------------------------------------------------------
# rewards


@dataclass
class ScriptedRewards:
  const: RewardTermCfg = term(RewardTermCfg, func=const_value, params={"value": 2.0}, weight=3.0)
  ramp: RewardTermCfg = term(RewardTermCfg, func=step_value, weight=-0.5)
  off: RewardTermCfg = term(RewardTermCfg, func=must_not_run, weight=0.0)


@dataclass
class TimeOutOnly:
  time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)


def test_reward_is_weighted_sum_times_step_dt_and_skips_zero_weight():
  env = ManagerBasedRlEnv(cartpole_cfg(rewards=ScriptedRewards(), terminations=TimeOutOnly()))
  assert [t.name for t in env.reward_manager.terms] == ["const", "ramp"]
  dt = env.step_dt
  for k in range(1, 4):
    _, reward, *_ = env.step(zero_action(env))
    torch.testing.assert_close(reward, torch.full((NUM_ENVS,), (3.0 * 2.0 - 0.5 * k) * dt))


def test_episode_reward_sums_logged_per_second_at_reset():
  env = ManagerBasedRlEnv(
    cartpole_cfg(rewards=ScriptedRewards(), terminations=TimeOutOnly(), episode_length_s=0.1)
  )
  n, dt = env.max_episode_length, env.step_dt
  assert n == 6
  for _ in range(n - 1):
    _, _, _, time_outs, extras = env.step(zero_action(env))
    assert not time_outs.any()
    assert "Episode_Reward/const" not in extras["log"]
  _, _, _, time_outs, extras = env.step(zero_action(env))
  assert time_outs.all()
  log = extras["log"]
  assert log["Episode_Reward/const"] == pytest.approx(3.0 * 2.0 * dt * n / 0.1, rel=1e-5)
  ramp_sum = -0.5 * dt * n * (n + 1) / 2  # values 1..n: the episode step after each increment
  assert log["Episode_Reward/ramp"] == pytest.approx(ramp_sum / 0.1, rel=1e-5)
  assert "Episode_Reward/off" not in log
  # The sums restart with the new episode; each world's ended sums stay, those the log averaged.
  assert torch.equal(env.reward_manager.episode_sums, torch.zeros_like(env.reward_manager.episode_sums))
  names = [t.name for t in env.reward_manager.terms]
  for name in ("const", "ramp"):
    torch.testing.assert_close(env.reward_manager.ended[:, names.index(name)],
                               torch.full((NUM_ENVS,), float(log[f"Episode_Reward/{name}"]) * 0.1))


# --------------------------------------------------------------------------------------------------
# terminations


@dataclass
class ScriptedTerminations:
  deadline: TerminationTermCfg = term(
    TerminationTermCfg, func=envs_at_step, params={"env_ids": (0, 1), "at_step": 2}, time_out=True
  )
  failure: TerminationTermCfg = term(TerminationTermCfg, func=envs_at_step, params={"env_ids": (1, 2), "at_step": 2})


def test_time_outs_apart_from_failures_and_failure_wins():
  env = ManagerBasedRlEnv(cartpole_cfg(terminations=ScriptedTerminations()))
  _, _, terminated, time_outs, _ = env.step(zero_action(env))
  assert not terminated.any() and not time_outs.any()

  _, _, terminated, time_outs, extras = env.step(zero_action(env))
  # Env 1 both timed out and failed on this step: it is a failure, not a truncation.
  assert terminated.tolist() == [False, True, True, False]
  assert time_outs.tolist() == [True, False, False, False]
  assert torch.equal(extras["time_outs"], time_outs)
  assert env.episode_length_buf.tolist() == [0, 0, 0, 2]
  # Each term's share of the envs that ended: deadline hit envs 0 and 1 of the ended {0, 1, 2}.
  assert extras["log"]["Episode_Termination/deadline"] == pytest.approx(2 / 3)
  assert extras["log"]["Episode_Termination/failure"] == pytest.approx(2 / 3)


def test_termination_term_must_return_bool():
  @dataclass
  class Terminations:
    not_bool: TerminationTermCfg = term(TerminationTermCfg, func=float_flags)

  env = ManagerBasedRlEnv(cartpole_cfg(terminations=Terminations()))
  with pytest.raises(ValueError, match=r"'not_bool'.*bool"):
    env.step(zero_action(env))


def test_a_success_is_terminal_but_counted_apart_from_failures():
  @dataclass
  class Terminations:
    deadline: TerminationTermCfg = term(TerminationTermCfg, func=envs_at_step, time_out=True,
                                        params={"env_ids": (0, 1, 2), "at_step": 2})
    success: TerminationTermCfg = term(TerminationTermCfg, func=envs_at_step, success=True,
                                       params={"env_ids": (1,), "at_step": 2})
    failure: TerminationTermCfg = term(TerminationTermCfg, func=envs_at_step, params={"env_ids": (2,), "at_step": 2})

  env = ManagerBasedRlEnv(cartpole_cfg(terminations=Terminations()))
  env.step(zero_action(env))
  _, _, terminated, time_outs, _ = env.step(zero_action(env))
  # A success on the time limit's step is terminal (no bootstrap), and no failure.
  assert terminated.tolist() == [False, True, True, False]
  assert time_outs.tolist() == [True, False, False, False]
  assert env.termination_manager.successes.tolist() == [False, True, False, False]
  assert "success                          success" in env.termination_manager.describe()
  with pytest.raises(ValueError, match="time-out or a success"):
    TerminationTermCfg(func=mdp.time_out, time_out=True, success=True)


# --------------------------------------------------------------------------------------------------
# events


@dataclass
class RecordedEvents:
  at_startup: EventTermCfg | None = None
  at_reset: EventTermCfg | None = None
  every_few_steps: EventTermCfg | None = None


def test_event_modes_called_with_the_right_envs_and_period():
  calls = {"startup": [], "reset": [], "interval": []}
  cfg = cartpole_cfg()
  dt = cfg.sim.timestep * cfg.decimation
  cfg.events = RecordedEvents(
    at_startup=EventTermCfg(func=record_call, mode="startup", params={"calls": calls["startup"]}),
    at_reset=EventTermCfg(func=record_call, mode="reset", params={"calls": calls["reset"]}),
    # 3.5 steps between firings: the timer runs out on every 4th step, far from a rounding edge.
    every_few_steps=EventTermCfg(
      func=record_call, mode="interval", interval_range_s=(3.5 * dt, 3.5 * dt), params={"calls": calls["interval"]}
    ),
  )

  @dataclass
  class EndEnv2:
    end: TerminationTermCfg = term(TerminationTermCfg, func=envs_at_step, params={"env_ids": (2,), "at_step": 3})

  cfg.terminations = EndEnv2()
  env = ManagerBasedRlEnv(cfg)
  all_ids = list(range(NUM_ENVS))
  assert calls["startup"] == [(0, all_ids)]
  assert calls["reset"] and all(ids == all_ids for _, ids in calls["reset"])
  calls["reset"].clear()

  run(env, 12)
  assert calls["startup"] == [(0, all_ids)], "startup events run once, at construction"
  assert calls["reset"] == [(3, [2]), (6, [2]), (9, [2]), (12, [2])]
  assert calls["interval"] == [(4, all_ids), (8, all_ids), (12, all_ids)]

  calls["reset"].clear()
  env.reset()
  assert calls["reset"] == [(12, all_ids)]
  assert len(calls["startup"]) == 1


def test_interval_events_keep_a_timer_per_env():
  calls: list = []
  cfg = cartpole_cfg(num_envs=8)
  dt = cfg.sim.timestep * cfg.decimation
  # Each env draws its own 2.5..6.5-step period, so envs fall due at different steps.
  cfg.events = RecordedEvents(
    every_few_steps=EventTermCfg(
      func=record_call, mode="interval", interval_range_s=(2.5 * dt, 6.5 * dt), params={"calls": calls}
    ),
  )
  env = ManagerBasedRlEnv(cfg)
  run(env, 40)
  assert any(len(ids) < 8 for _, ids in calls), "per-env timers should not all run out together"
  for i in range(8):
    fired = [0] + [step for step, ids in calls if i in ids]
    gaps = [b - a for a, b in zip(fired, fired[1:])]
    assert len(gaps) >= 40 // 7
    assert all(3 <= g <= 7 for g in gaps), f"env {i} fired after gaps {gaps}"


def test_event_mode_is_validated():
  with pytest.raises(ValueError, match="sometimes"):
    EventTermCfg(func=record_call, mode="sometimes")
  with pytest.raises(ValueError, match="interval_range_s"):
    EventTermCfg(func=record_call, mode="interval")


# --------------------------------------------------------------------------------------------------
# commands (a stand-in env: the velocity command needs a floating base, which the cartpole lacks)


class _NoCache(dict):
  """The fake env has no step boundary to clear a cache at, so mdp.state computes afresh each time."""

  def __setitem__(self, key, value) -> None:
    pass


def fake_floating_env(num_envs: int) -> SimpleNamespace:
  qpos = torch.zeros(num_envs, 7)
  qpos[:, 3] = 1.0  # identity base orientation (w, x, y, z): base frame == world frame
  return SimpleNamespace(
    num_envs=num_envs,
    device=torch.device("cpu"),
    episode_length_buf=torch.zeros(num_envs, dtype=torch.long),
    scene={"robot": SimpleNamespace(is_floating=True, root_qpos_adr=0, root_dof_adr=0)},
    sim=SimpleNamespace(qpos=qpos, qvel=torch.zeros(num_envs, 6)),
    state_cache=_NoCache(),
  )


@dataclass
class VelocityCommands:
  base_velocity: mdp.UniformVelocityCommandCfg | None = None


def velocity_commands(env, **kwargs) -> CommandManager:
  return CommandManager(VelocityCommands(base_velocity=mdp.UniformVelocityCommandCfg(**kwargs)), env)


def test_velocity_command_within_ranges():
  torch.manual_seed(0)
  env = fake_floating_env(256)
  cm = velocity_commands(
    env, lin_vel_x=(0.5, 1.0), lin_vel_y=(-0.3, -0.1), ang_vel_z=(2.0, 3.0), rel_standing_envs=0.0
  )
  cm.reset(torch.arange(256))
  cmd = cm.get("base_velocity")
  assert cmd.shape == (256, 3)
  low, high = torch.tensor([0.5, -0.3, 2.0]), torch.tensor([1.0, -0.1, 3.0])
  assert ((cmd >= low) & (cmd <= high)).all()
  # Uniform over the range, not a constant: both halves of each range are hit.
  assert ((cmd < (low + high) / 2).any(dim=0) & (cmd > (low + high) / 2).any(dim=0)).all()
  with pytest.raises(KeyError, match="base_velocity"):
    cm.get("nope")


def test_velocity_command_resampled_when_time_runs_out():
  torch.manual_seed(0)
  env = fake_floating_env(8)
  cm = velocity_commands(env, resampling_time_range=(1.0, 1.0), rel_standing_envs=0.0)
  cm.reset(torch.arange(8))
  first = cm.get("base_velocity").clone()
  for _ in range(3):  # 0.9 s < 1 s: still the first command
    env.episode_length_buf += 1
    cm.step(0.3)
  assert torch.equal(cm.get("base_velocity"), first)
  env.episode_length_buf += 1
  cm.step(0.3)  # 1.2 s: every env draws a new command
  assert (cm.get("base_velocity") != first).all(dim=1).all()


def test_velocity_command_standing_fraction_one_gives_zeros():
  torch.manual_seed(0)
  env = fake_floating_env(16)
  cm = velocity_commands(env, resampling_time_range=(0.5, 0.5), rel_standing_envs=1.0)
  cm.reset(torch.arange(16))
  assert torch.equal(cm.get("base_velocity"), torch.zeros(16, 3))
  cm.step(0.6)
  assert torch.equal(cm.get("base_velocity"), torch.zeros(16, 3))


def test_velocity_command_tracking_error_logged_at_reset():
  torch.manual_seed(0)
  env = fake_floating_env(8)
  cm = velocity_commands(env, rel_standing_envs=0.0)
  cm.reset(torch.arange(8))
  cmd = cm.get("base_velocity").clone()
  env.episode_length_buf += 1
  cm.step(0.02)
  # The base is at rest: the error is the commanded speed itself.
  log = cm.reset(torch.arange(8))
  expected_xy = torch.linalg.norm(cmd[:, :2], dim=1).mean()
  torch.testing.assert_close(log["Metrics/base_velocity/error_vel_xy"], expected_xy)
  torch.testing.assert_close(log["Metrics/base_velocity/error_vel_yaw"], cmd[:, 2].abs().mean())
  torch.testing.assert_close(log["Metrics/base_velocity/error_mean_vel_xy"], expected_xy)
  torch.testing.assert_close(cm.ended_metrics()["base_velocity/error_vel_xy"], torch.linalg.norm(cmd[:, :2], dim=1))


def _steps_at_yaw_rate(env, cm, rates, dt):
  for rate in rates:
    env.sim.qvel[:, 5] = rate  # identity orientation: the world yaw rate is the base's
    env.episode_length_buf += 1
    cm.step(dt)


def test_the_mean_velocity_error_averages_the_sway_out_within_each_command_window():
  env = fake_floating_env(4)
  cm = velocity_commands(env, lin_vel_x=(0.0, 0.0), lin_vel_y=(0.0, 0.0), ang_vel_z=(0.5, 0.5),
                         rel_standing_envs=0.0, resampling_time_range=(10.0, 10.0))
  cm.reset(torch.arange(4))
  # Swaying +-0.3 rad/s about the commanded 0.5 in one window: 0.3 per step, 0 on average.
  _steps_at_yaw_rate(env, cm, [0.8, 0.2] * 5, dt=0.02)
  log = cm.reset(torch.arange(4))
  torch.testing.assert_close(log["Metrics/base_velocity/error_vel_yaw"], torch.tensor(0.3))
  torch.testing.assert_close(log["Metrics/base_velocity/error_mean_vel_yaw"], torch.tensor(0.0), atol=1e-6, rtol=0)
  # Two windows of 3 steps (a resample every 4 x 0.125 s), 0.2 too fast in the first, 0.2 too slow in
  # the second: each window's mean is 0.2 off, though the episode's mean is on the command.
  cm = velocity_commands(env, lin_vel_x=(0.0, 0.0), lin_vel_y=(0.0, 0.0), ang_vel_z=(0.5, 0.5),
                         rel_standing_envs=0.0, resampling_time_range=(0.5, 0.5))
  cm.reset(torch.arange(4))
  _steps_at_yaw_rate(env, cm, [0.7, 0.7, 0.7, 0.3, 0.3, 0.3], dt=0.125)
  log = cm.reset(torch.arange(4))
  torch.testing.assert_close(log["Metrics/base_velocity/error_mean_vel_yaw"], torch.tensor(0.2))
  torch.testing.assert_close(log["Metrics/base_velocity/error_mean_vel_xy"], torch.tensor(0.0))
  # A reset starts the next episode's windows afresh.
  _steps_at_yaw_rate(env, cm, [0.5], dt=0.125)
  torch.testing.assert_close(cm.terms["base_velocity"].metrics["error_mean_vel_yaw"], torch.zeros(4))


# --------------------------------------------------------------------------------------------------
# curriculum and metrics


@dataclass
class ScriptedMetrics:
  episode_step: MetricTermCfg = term(MetricTermCfg, func=step_value)
  env_index: MetricTermCfg = term(MetricTermCfg, func=env_index_value)


def test_curriculum_and_metrics_logged_at_reset():
  curriculum_calls: list = []

  @dataclass
  class Curriculum:
    counter: CurriculumTermCfg = field(
      default_factory=lambda: CurriculumTermCfg(func=step_counter_curriculum, params={"calls": curriculum_calls})
    )
    silent: CurriculumTermCfg = term(CurriculumTermCfg, func=silent_curriculum)

  env = ManagerBasedRlEnv(
    cartpole_cfg(curriculum=Curriculum(), metrics=ScriptedMetrics(), terminations=TimeOutOnly(), episode_length_s=0.1)
  )
  n = env.max_episode_length
  curriculum_calls.clear()
  _, _, _, _, extras = run(env, n)
  log = extras["log"]
  assert curriculum_calls == [list(range(NUM_ENVS))]
  assert log["Curriculum/counter"] == float(n)
  assert "Curriculum/silent" not in log, "a term returning None has nothing to log"
  # Episode mean of 1..n, and the mean over envs of the per-env constants 0..3.
  assert float(log["Metrics/episode_step"]) == pytest.approx((n + 1) / 2)
  assert float(log["Metrics/env_index"]) == pytest.approx(1.5)
  assert torch.equal(env.metrics_manager.steps, torch.zeros(NUM_ENVS))
  # Each world's own values of the episode that ended stay beside the means, in the terms' order.
  names = [t.name for t in env.metrics_manager.terms]
  ended = env.metrics_manager.ended
  torch.testing.assert_close(ended[:, names.index("env_index")], torch.arange(NUM_ENVS, dtype=torch.float32))
  torch.testing.assert_close(ended[:, names.index("episode_step")], torch.full((NUM_ENVS,), (n + 1) / 2))


def test_max_and_min_metrics_log_the_episode_extremes_whatever_their_sign():
  def negative_step(env) -> torch.Tensor:
    return -10.0 + env.episode_length_buf.float()

  def positive_countdown(env) -> torch.Tensor:
    return 100.0 - env.episode_length_buf.float()

  @dataclass
  class Metrics:
    peak_step: MetricTermCfg = term(MetricTermCfg, func=step_value, reduce="max")
    peak_negative: MetricTermCfg = term(MetricTermCfg, func=negative_step, reduce="max")
    lowest_negative: MetricTermCfg = term(MetricTermCfg, func=negative_step, reduce="min")
    lowest_countdown: MetricTermCfg = term(MetricTermCfg, func=positive_countdown, reduce="min")

  env = ManagerBasedRlEnv(cartpole_cfg(metrics=Metrics(), terminations=TimeOutOnly(), episode_length_s=0.1))
  n = env.max_episode_length
  _, _, _, _, extras = run(env, n)
  log = extras["log"]
  assert float(log["Metrics/peak_step"]) == pytest.approx(n)
  assert float(log["Metrics/peak_negative"]) == pytest.approx(-10.0 + n)
  assert float(log["Metrics/lowest_negative"]) == pytest.approx(-9.0)  # the first step counts 1
  assert float(log["Metrics/lowest_countdown"]) == pytest.approx(100.0 - n)
  with pytest.raises(ValueError, match="reduce='median'"):
    MetricTermCfg(func=step_value, reduce="median")


def test_a_profile_bins_samples_and_counts_those_outside_its_range():
  from coordex.managers import ProfileRecorder, ProfileTermCfg

  def samples(env):
    return torch.tensor([-0.05, 0.05, 0.06, 0.31]), torch.tensor([1.0, 2.0, 4.0, 9.0])

  @dataclass
  class Profiles:
    speed: ProfileTermCfg = term(ProfileTermCfg, func=samples, low=0.0, high=0.3, width=0.1)

  recorder = ProfileRecorder(Profiles(), SimpleNamespace(num_envs=4, device=torch.device("cpu")))
  recorder.record(torch.tensor([True, True, True, True]))
  recorder.record(torch.tensor([False, True, False, False]))
  out = recorder.results()["speed"]
  assert out["count"] == [3, 0, 0] and out["outside"] == 2
  assert out["mean"][0] == pytest.approx((2 + 4 + 2) / 3) and out["mean"][1] is None
  assert out["std"][0] == pytest.approx(float(torch.tensor([2.0, 4.0, 2.0]).std(unbiased=False)))
  assert out["centers"] == pytest.approx([0.05, 0.15, 0.25])


# --------------------------------------------------------------------------------------------------
# env level


def scripted_end(env_ids: tuple[int, ...], at_step: int):
  @dataclass
  class Terminations:
    end: TerminationTermCfg = term(
      TerminationTermCfg, func=envs_at_step, params={"env_ids": env_ids, "at_step": at_step}
    )

  return Terminations()


def wobble(step: int) -> torch.Tensor:
  """Open-loop cart targets that differ per env, so every world moves and moves differently."""
  phase = torch.arange(NUM_ENVS, dtype=torch.float32)
  return (0.3 * torch.sin(0.4 * step + phase))[:, None]


def test_partial_reset_leaves_other_envs_untouched():
  # Twin envs with identical inputs; only `env` ends episode 1 at step 5. No reset events means
  # physics does not depend on the torch RNG, so the twins' other worlds must stay identical.
  env = ManagerBasedRlEnv(cartpole_cfg(terminations=scripted_end((1,), 5)))
  twin = ManagerBasedRlEnv(cartpole_cfg(terminations=scripted_end((), 5)))
  others = [0, 2, 3]
  for k in range(5):
    env.step(wobble(k))
    twin.step(wobble(k))
  default = env.scene.default_qpos
  torch.testing.assert_close(env.sim.qpos[1], default)
  torch.testing.assert_close(env.sim.qvel[1], torch.zeros(2))
  assert not torch.allclose(twin.sim.qpos[1], default), "env 1 of the twin kept moving"
  assert torch.equal(env.sim.qpos[others], twin.sim.qpos[others])
  assert torch.equal(env.sim.qvel[others], twin.sim.qvel[others])
  assert env.episode_length_buf.tolist() == [5, 0, 5, 5]
  assert twin.episode_length_buf.tolist() == [5, 5, 5, 5]

  for k in range(5, 8):
    env.step(wobble(k))
    twin.step(wobble(k))
  assert torch.equal(env.sim.qpos[others], twin.sim.qpos[others])
  assert torch.equal(env.sim.qvel[others], twin.sim.qvel[others])
  assert torch.equal(env.obs["critic"][others], twin.obs["critic"][others])
  for i in others:
    assert not torch.allclose(env.sim.qpos[i], default), f"env {i} should have moved"
  assert env.episode_length_buf.tolist() == [8, 3, 8, 8]


def test_step_returns_obs_reward_terminated_time_outs_extras():
  env = ManagerBasedRlEnv(cartpole_cfg(terminations=TimeOutOnly(), episode_length_s=0.1))
  n = env.max_episode_length
  out = env.step(zero_action(env))
  assert len(out) == 5
  obs, reward, terminated, time_outs, extras = out
  assert set(obs) == {"actor", "critic"}
  assert obs["actor"].shape == (NUM_ENVS, 4)
  assert reward.shape == (NUM_ENVS,) and reward.dtype == torch.float32
  assert terminated.dtype == torch.bool and time_outs.dtype == torch.bool
  assert not time_outs.any() and not extras["time_outs"].any()
  _, _, terminated, time_outs, extras = run(env, n - 1)
  assert time_outs.all() and not terminated.any()
  assert torch.equal(extras["time_outs"], time_outs)
  assert env.episode_length_buf.tolist() == [0] * NUM_ENVS
  assert math.isclose(env.step_dt, env.cfg.sim.timestep * env.cfg.decimation)


# --------------------------------------------------------------------------------------------------
# class terms of every manager get reset(env_ids); joint-target commands need joint ranges


class CountingEvent:
  """A class event term that records which envs it was reset for."""

  def __init__(self, env, cfg):
    self.reset_ids: list[list[int]] = []

  def __call__(self, env, env_ids):
    pass

  def reset(self, env_ids):
    self.reset_ids.append(sorted(env_ids.tolist()))


@dataclass
class CountingEvents:
  counter: EventTermCfg = term(EventTermCfg, func=CountingEvent, mode="reset")


class StatefulEvent(CountingEvent):
  """A class event term with state to carry into a resumed run (as a curriculum's progress)."""

  def __init__(self, env, cfg):
    super().__init__(env, cfg)
    self.level = torch.zeros(())

  def state_dict(self):
    return {"level": float(self.level)}

  def load_state_dict(self, state):
    self.level.fill_(state["level"])


@dataclass
class StatefulEvents:
  counter: EventTermCfg = term(EventTermCfg, func=CountingEvent, mode="reset")
  level: EventTermCfg = term(EventTermCfg, func=StatefulEvent, mode="reset")


def test_event_terms_state_round_trips_in_place_and_what_cannot_carry_over_is_named():
  env = ManagerBasedRlEnv(cartpole_cfg(events=StatefulEvents()))
  level = env.event_manager.terms["reset"][1]._instance
  tensor = level.level
  level.level.fill_(3.0)
  saved = env.event_manager.state_dict()
  assert saved == {"level": {"level": 3.0}}  # terms without state are left out
  level.level.fill_(0.0)
  assert env.event_manager.load_state_dict(saved) == []
  assert level.level is tensor and float(tensor) == 3.0  # restored into the same tensor (captured graphs read it)
  assert env.event_manager.load_state_dict({}) == ["event 'level': the run saved no state for it; it starts afresh"]
  assert env.event_manager.load_state_dict({"counter": {"n": 1}, "gone": {"n": 1}, **saved}) == [
    "event 'counter': the run saved its state, but here it keeps no state; not restored",
    "event 'gone': the run saved its state, but here it is not one of this env's events; not restored"]


def test_class_event_terms_are_reset_with_the_reset_envs():
  env = ManagerBasedRlEnv(cartpole_cfg(events=CountingEvents()))
  counter = env.event_manager.terms["reset"][0]._instance
  counter.reset_ids.clear()
  env._reset_idx(torch.tensor([1, 3]))
  assert counter.reset_ids == [[1, 3]]


@dataclass
class HingeTargets:
  # The cart-pole hinge turns freely: it has no range to draw goals from.
  targets: mdp.JointTargetCommandCfg = term(mdp.JointTargetCommandCfg, entity="cartpole", joint_names=("hinge",))


def test_joint_target_command_refuses_joints_without_a_range():
  with pytest.raises(ValueError, match=r"joints \['hinge'\] have no range"):
    ManagerBasedRlEnv(cartpole_cfg(commands=HingeTargets()))


def test_an_evaluation_counts_the_first_episodes_to_start_not_the_first_to_end():
  from coordex.train.evaluate import evaluate

  @dataclass
  class World0FailsFast:
    time_out: TerminationTermCfg = term(TerminationTermCfg, func=mdp.time_out, time_out=True)
    fall: TerminationTermCfg = term(TerminationTermCfg, func=envs_at_step, params={"env_ids": (0,), "at_step": 2})

  # Episodes of 6 steps; world 0 fails after 2, three times before the others time out. The first 10 to
  # end hold 3 failures of world 0; the first NUM_ENVS to start are one per world, one of them a failure.
  cfg = cartpole_cfg(terminations=World0FailsFast(), episode_length_s=0.1)
  result = evaluate(cfg, None, None, episodes=NUM_ENVS)
  assert result.max_episode_steps == 6 and result.steps == 6
  assert result.episodes == NUM_ENVS and result.ended == NUM_ENVS + 2
  assert result.failure_rate == pytest.approx(1 / NUM_ENVS)
  assert result.terminations == pytest.approx({"time_out": 1 - 1 / NUM_ENVS, "fall": 1 / NUM_ENVS})
  assert result.mean_length_s == pytest.approx(((NUM_ENVS - 1) * 6 + 2) / NUM_ENVS * 0.1 / 6)
  # Twice as many: world 0's second and third episodes start in steps 2 and 4, then every world's next
  # in step 6. Counted: the first 2 x NUM_ENVS by start step, then world, so world 0's four failures and
  # the rest time-outs, after the episodes of step 6 have ended (step 11).
  result = evaluate(cfg, None, None, episodes=2 * NUM_ENVS)
  assert result.episodes == 2 * NUM_ENVS and result.steps == 12
  assert result.failure_rate == pytest.approx(4 / (2 * NUM_ENVS))
