"""The captured manager step (CUDA graphs) computes what the eager step computes.

CUDA graphs exist only on a GPU: CI on the cpu skips this file; COORDEX_TEST_DEVICE=cuda:0 runs it.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.sim.tensor_graph import TensorGraph
from coordex.train.overrides import apply_overrides
from coordex_tasks.tracking_hand.hand_library import build_hand_library

DEVICE = os.environ.get("COORDEX_TEST_DEVICE", "cpu")
pytestmark = pytest.mark.skipif(not DEVICE.startswith("cuda"), reason="CUDA graphs need COORDEX_TEST_DEVICE=cuda:N")

NUM_ENVS = 64
DEMO = sorted((Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab").glob("*.npz"))[0]


def make_env(task: str = "G1Velocity", overrides: tuple[str, ...] = ()) -> ManagerBasedRlEnv:
  cfg = apply_overrides(make_task_cfg(task), list(overrides))
  cfg.scene.num_envs = NUM_ENVS
  cfg.device = DEVICE
  cfg.capture_managers = True
  # Short episodes (30 steps), so that episodes end and worlds reset inside the tests.
  cfg.episode_length_s = 0.5
  return ManagerBasedRlEnv(cfg)


SCRATCH = ("env.obs_partial", "env.observation_manager.computed")
"""The observation pass's groups so far (one dict under two names): each pass puts its own tensors in it,
so a replay leaves the graph's there and an eager pass new ones. The groups are compared as outputs."""


def _state_tensors(obj, seen=None, path="env") -> dict[str, torch.Tensor]:
  """Every device tensor reachable from obj's attributes, by its attribute path: the state a step may write."""
  seen = set() if seen is None else seen
  if path in SCRATCH:
    return {}
  # The graphs' own output buffers are what replays write and eager runs do not: not env state.
  if id(obj) in seen or isinstance(obj, (str, bytes, int, float, bool, type(None), torch.device, TensorGraph)):
    return {}
  seen.add(id(obj))
  if isinstance(obj, torch.Tensor):
    return {path: obj} if obj.is_cuda else {}
  if isinstance(obj, dict):
    items = [(f"{path}[{k}]", v) for k, v in obj.items()]  # whole keys: cut ones could coincide
  elif isinstance(obj, (list, tuple)):
    items = [(f"{path}[{i}]", v) for i, v in enumerate(obj)]
  elif hasattr(obj, "__dict__") and type(obj).__module__.startswith(("coordex", "coordex_tasks")):
    items = [(f"{path}.{k}", v) for k, v in vars(obj).items()]
  else:
    return {}
  return {p: t for name, item in items for p, t in _state_tensors(item, seen, name).items()}


@pytest.mark.parametrize("task", ["G1Velocity", "BodyTracking", "WalkGrab", "WalkPickTurn", "OpenFridge"])
def test_captured_step_computes_what_the_eager_step_computes(task):
  # Two runs of the same scoring and observing from the same state: once replayed from the graphs,
  # once eagerly. (Comparing two whole rollouts would not work: GPU contact physics sums in an order
  # that varies from run to run, and the worlds drift apart at float precision.)
  env = make_env(task)
  gen = torch.Generator().manual_seed(3)
  for _ in range(30):  # long enough to capture, fall and reset; 0.5 s episodes are 30 steps
    env.step((0.5 * torch.randn(NUM_ENVS, env.action_manager.action_dim, generator=gen)).to(DEVICE))
  assert env.managers_captured
  env.sim.step()

  sim_ptrs = {v.data_ptr() for v in _state_tensors(env.sim).values()}
  names, state = zip(*[(p, t) for p, t in _state_tensors(env).items() if t.data_ptr() not in sim_ptrs])
  saved = [t.clone() for t in state]
  rng = torch.cuda.get_rng_state(env.device)

  def run(score, observe):
    env.state_cache.clear()
    scored = score()
    env.state_cache.clear()
    return scored, observe(), [t.clone() for t in state]

  replayed = run(env._score_graph, env._observe_graph)
  for t, s in zip(state, saved):
    t.copy_(s)
  torch.cuda.set_rng_state(rng, env.device)
  eager = run(env._score_step_eager, env._observe_eager)

  for name, c, e in zip(("done", "nonfinite", "overflow", "terminated", "time_outs", "reward"), replayed[0], eager[0]):
    torch.testing.assert_close(c, e, msg=f"{name} differs between the captured and the eager step")
  assert replayed[1].keys() == eager[1].keys()
  for group in eager[1]:
    torch.testing.assert_close(replayed[1][group], eager[1][group], msg=f"observation group {group} differs")
  changed = 0
  for name, c, e, s in zip(names, replayed[2], eager[2], saved):
    # NaN is a state too (CarriedForward's start before a lift): equal where both are NaN.
    torch.testing.assert_close(c, e, equal_nan=True, msg=f"{name} {tuple(e.shape)} written differently")
    changed += not torch.equal(e.nan_to_num(), s.nan_to_num()) if e.is_floating_point() else not torch.equal(e, s)
  assert changed >= 5, "the step was expected to update episode sums, timers, commands and histories"


def test_results_of_a_captured_step_survive_the_next_step():
  env = make_env()
  zeros = torch.zeros(NUM_ENVS, env.action_manager.action_dim, device=DEVICE)
  for _ in range(4):
    env.step(zeros)
  obs, reward, *_ = env.step(zeros)
  kept_obs, kept_reward = obs["actor"].clone(), reward.clone()
  env.step(zeros)
  assert torch.equal(obs["actor"], kept_obs) and torch.equal(reward, kept_reward)


def test_nan_in_one_world_is_caught_inside_the_captured_step():
  env = make_env()
  zeros = torch.zeros(NUM_ENVS, env.action_manager.action_dim, device=DEVICE)
  for _ in range(4):
    env.step(zeros)
  assert env._score_graph.captured
  env.sim.qvel[5, 7] = float("nan")
  obs, reward, terminated, time_outs, extras = env.step(zeros)
  assert terminated[5] and not time_outs[5] and reward[5] == 0.0
  assert all(torch.isfinite(group).all() for group in obs.values())
  assert torch.isfinite(env.sim.qvel).all()
  assert extras["log"]["Sim/nonfinite_worlds"] == 1.0


@pytest.mark.parametrize(("task", "overrides"), [
  ("G1Velocity", ()), ("BodyTracking", ()),
  # Half the resets from demonstration frames. Its full reset forward would run the contact solver, whose
  # GPU sums are not bitwise repeatable: the kinematics pass checks the reset itself exactly.
  ("WalkGrab", ("events.demo_start.share=0.5", "sim.reset_forward=kinematics")),
  # The reverse curriculum, its block filled by any one success, so that the replayed reset moves the window.
  ("WalkGrab", ("events.demo_start.share=1.0", "sim.reset_forward=kinematics", "events.demo_start.advance_s=0.5",
                "events.demo_start.advance_episodes=1")),
])
def test_captured_reset_matches_eager_reset_for_other_worlds_of_the_same_count(task, overrides):
  env = make_env(task, overrides)
  zeros = torch.zeros(NUM_ENVS, env.action_manager.action_dim, device=DEVICE)
  for _ in range(10):
    env.step(zeros)
  first = torch.tensor([2, 5, 11], device=DEVICE)
  for _ in range(2):  # one eager run, then the capture
    env._reset_finished(first)
  assert env._reset_graphs[3][2].captured
  for _ in range(5):  # let the episodes run on, so that the reset has sums and timers to clear
    env.step(zeros)

  others = torch.tensor([1, 7, 40], device=DEVICE)  # same count, so the same graph, new ids
  curriculum = next((t._instance for t in env.event_manager.terms["reset"] if t.name == "demo_start"), None)
  if curriculum is not None and curriculum.advancing:
    env.metrics_manager.sums["success"][others] = 1.0
    shift = int(curriculum.shift)
  graph_inputs = {ids.data_ptr() for ids, _, _ in env._reset_graphs.values()}
  # Manager buffers and the simulation's views (qpos, qvel, ctrl, ...), not the graphs' id inputs.
  names, state = zip(*[(p, t) for p, t in _state_tensors(env).items() if t.data_ptr() not in graph_inputs])
  saved = [t.clone() for t in state]
  lengths = env.episode_length_buf.clone()
  rng = torch.cuda.get_rng_state(env.device)
  replayed_log = env._reset_finished(others)
  replayed = [t.clone() for t in state]
  if curriculum is not None and curriculum.advancing:
    assert int(curriculum.shift) == shift + curriculum.step, "the replayed reset did not move the window"
  for t, s in zip(state, saved):
    t.copy_(s)
  torch.cuda.set_rng_state(rng, env.device)
  eager_log = env._reset_idx(others)

  assert replayed_log.keys() == eager_log.keys() and any(k.startswith("Episode_Reward/") for k in eager_log)
  for key in eager_log:
    torch.testing.assert_close(replayed_log[key], eager_log[key].float(), msg=f"log {key}")
  for name, t, c in zip(names, state, replayed):
    torch.testing.assert_close(c, t, equal_nan=True, msg=f"{name} {tuple(t.shape)} reset differently")
  untouched = [i for i in range(NUM_ENVS) if i not in others.tolist()]
  torch.testing.assert_close(env.sim.qpos[untouched], saved[[id(t) for t in state].index(id(env.sim.qpos))][untouched])
  # Untouched worlds keep their timers (one may have ended on its own during the steps above: its timer is 0 then).
  assert env.episode_length_buf[others].eq(0).all() and env.episode_length_buf[untouched].eq(lengths[untouched]).all()


def _tracking_env(task: str, tmp_path: Path) -> ManagerBasedRlEnv:
  cfg = make_task_cfg(task)
  cfg.scene.num_envs = NUM_ENVS
  cfg.device = DEVICE
  cfg.episode_length_s = 0.5
  if task == "HandTracking":
    build_hand_library(DEMO, tmp_path, seed=0, speeds=(1.0,), synthetic=1, synthetic_s=(3.0, 3.0))
    cfg.commands.motion.motions = str(tmp_path)
  return ManagerBasedRlEnv(cfg)


@pytest.mark.parametrize("task", ["BodyTracking", "HandTracking"])
def test_tracking_resets_replay_with_a_forward_after_them(task, tmp_path):
  # Reference-state initialisation writes the start state, then the simulation's forward runs after
  # the captured reset: reset worlds observe the kinematics of the state written, not the last one.
  env = _tracking_env(task, tmp_path)
  ent = env.scene["robot"]
  gen = torch.Generator().manual_seed(0)
  fresh_checked = 0
  for _ in range(90):
    _, _, terminated, time_outs, _ = env.step((0.3 * torch.randn(NUM_ENVS, env.action_manager.action_dim, generator=gen)).to(DEVICE))
    reset = (terminated | time_outs).nonzero().squeeze(-1)
    if env._reset_graphs and reset.numel():
      root = env.sim.xpos[reset, ent.root_body_id]
      torch.testing.assert_close(root, env.sim.qpos[reset, ent.root_qpos_adr : ent.root_qpos_adr + 3], atol=1e-5, rtol=0)
      fresh_checked += reset.numel()
  assert env.managers_captured
  assert env.reset_counts["replayed"] > 0, env.reset_counts
  assert not any(graph.failed for *_, graph in env._reset_graphs.values())
  assert fresh_checked > 0


def every_seventh_step(env, stage):
  """A device-side stage gate for the capture test: pass on steps 3, 10, 17, ... of each episode."""
  return env.episode_length_buf % 7 == 3


def test_nodemo_rsi_captures_snapshots_and_resets_inside_the_graphs():
  from dataclasses import dataclass, field

  from coordex.managers import EventTermCfg
  from coordex.mdp.nodemo_rsi import StageCommandCfg, reset_to_stage_snapshot

  cfg = make_task_cfg("G1Velocity")
  cfg.scene.num_envs, cfg.device, cfg.episode_length_s = NUM_ENVS, DEVICE, 0.5
  base_commands, base_events = cfg.commands, cfg.events

  @dataclass
  class Commands(type(base_commands)):
    stage: StageCommandCfg = field(default_factory=lambda: StageCommandCfg(
      gate=every_seventh_step, min_dwell_steps=(0, 1, 1), min_snapshots=1, max_root_ang_vel=50.0,
      max_root_lin_vel=50.0, max_joint_vel_norm=1e3))

  @dataclass
  class Events(type(base_events)):
    stage_reset: EventTermCfg = field(default_factory=lambda: EventTermCfg(
      func=reset_to_stage_snapshot, mode="reset", params={"command": "stage"}))

  cfg.commands, cfg.events = Commands(), Events()
  for name in vars(base_commands):
    setattr(cfg.commands, name, getattr(base_commands, name))
  for name in vars(base_events):
    setattr(cfg.events, name, getattr(base_events, name))
  env = ManagerBasedRlEnv(cfg)
  term = env.command_manager.terms["stage"]
  term.successes[:], term.attempts[:] = 100.0, 100.0  # every stage succeeds: later stages unlock as they fill
  zeros = torch.zeros(NUM_ENVS, env.action_manager.action_dim, device=DEVICE)
  for _ in range(120):
    env.step(zeros)
  assert env.managers_captured and env.reset_counts["replayed"] > 0, env.reset_counts
  assert not any(graph.failed for *_, graph in env._reset_graphs.values())
  assert int(term.fill[1]) > 0 and bool(term.unlocked[1])
  assert float(term.attempts_total[1:].sum()) > 0.0  # some resets started from a snapshot
