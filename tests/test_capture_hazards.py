"""On CUDA the scoring, observing and resetting of each step are captured graphs. Two faults break
them, and both show only on a GPU: an op that reads on the host (the capture fails, the env runs
eagerly for good, with a warning), and a term that rebinds a state attribute to a new tensor (replays
keep reading and writing the old one, silently). Here every task's captured functions run on the CPU
across steps and partial resets, under `CaptureHazards`, and every manager's state tensors must keep
their storage."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.sim.capture_check import CaptureHazards
from coordex.train.overrides import apply_overrides

DEMO = sorted((Path(__file__).resolve().parents[1] / "assets" / "demos" / "walkgrab").glob("*.npz"))[0]
NUM_ENVS = 4


@pytest.fixture(scope="module")
def hand_clips(tmp_path_factory) -> Path:
  from coordex_tasks.tracking_hand.hand_library import build_hand_library

  out = tmp_path_factory.mktemp("hand")
  build_hand_library(DEMO, out, seed=0, speeds=(1.0,), synthetic=1, synthetic_s=(2.0, 2.0), objects=True)
  return out  # with the bottle, which HandGraspTracking needs and HandTracking ignores


MANAGERS = ("command_manager", "action_manager", "termination_manager", "reward_manager", "metrics_manager",
            "event_manager")


def _storage(obj, path: str, out: dict[str, int], seen: set[int]) -> None:
  if id(obj) in seen:
    return
  seen.add(id(obj))
  if isinstance(obj, torch.Tensor):
    out[path] = obj.data_ptr()
    return
  if isinstance(obj, dict):
    items = [(f"{path}[{k!r}]", v) for k, v in obj.items()]
  elif isinstance(obj, (list, tuple)):
    items = [(f"{path}[{i}]", v) for i, v in enumerate(obj)]
  elif hasattr(obj, "__dict__") and type(obj).__module__.startswith(("coordex", "coordex_tasks")):
    items = [(f"{path}.{k}", v) for k, v in vars(obj).items() if k not in ("env", "_env", "cfg")]
  else:
    return
  for p, v in items:
    _storage(v, p, out, seen)


def _snapshot(env: ManagerBasedRlEnv) -> dict[str, int]:
  """Storage address of every tensor the managers and their terms hold, by attribute path."""
  out: dict[str, int] = {}
  for name in MANAGERS:
    _storage(getattr(env, name), name, out, set())
  return out


# Demonstration starts with the reverse curriculum, scored in blocks of two episodes (an untrained
# policy in 0.15 s episodes succeeds in none, so the window stays, but every op of the count runs).
CLIP_CURRICULUM = ("events.demo_start.share=0.5", "events.demo_start.advance_s=0.5",
                   "events.demo_start.advance_episodes=2", "events.demo_start.advance_success=0.01")


@pytest.mark.parametrize(("task", "extra"), [
  *[pytest.param(task, (), id=task) for task in (
    "G1Velocity", "G1WujiVelocity", "BodyTracking", "HandTracking", "HandGraspTracking", "BodyPrior", "HandPrior",
    "WalkGrab", "WalkGrabAllJoint", "WalkGrabMonolithic", "WalkPickTurn", "OpenFridge")],
  pytest.param("WalkGrab", CLIP_CURRICULUM, id="WalkGrab-clip-curriculum"),
])
def test_the_captured_step_reads_nothing_on_the_host_and_keeps_its_state_in_place(task, extra, tiny_priors, hand_clips):
  overrides = [f"scene.num_envs={NUM_ENVS}", "device=cpu", "episode_length_s=0.15", *extra]
  cfg = make_task_cfg(task)
  if task in ("HandTracking", "HandGraspTracking", "HandPrior"):
    overrides.append(f"commands.motion.motions={hand_clips}")
  if hasattr(cfg.actions, "body") and hasattr(cfg.actions.body, "prior"):
    overrides.append(f"actions.body.prior={tiny_priors['body']}")
  if hasattr(cfg.actions, "hand") and hasattr(cfg.actions.hand, "prior"):
    overrides.append(f"actions.hand.prior={tiny_priors['hand']}")
  env = ManagerBasedRlEnv(apply_overrides(cfg, overrides))
  env.reset()
  before = _snapshot(env)
  hazards = env.record_capture_hazards()
  # Staggered episode clocks: worlds end on different steps, so resets of one, two and all worlds run.
  env.episode_length_buf.copy_(torch.arange(NUM_ENVS) * 2)
  gen = torch.Generator().manual_seed(0)
  resets = 0
  for _ in range(14):
    done_before = env.episode_length_buf.clone()
    env.step(0.5 * torch.randn(NUM_ENVS, env.action_manager.action_dim, generator=gen))
    resets += int((env.episode_length_buf < done_before).sum())
  assert resets >= NUM_ENVS, "every world was meant to reset at least once"
  assert not hazards.report(), f"{task}: ops a CUDA graph capture cannot hold:\n" + "\n".join(hazards.report())
  after = _snapshot(env)
  assert len(before) > 20
  rebound = [path for path, ptr in before.items() if path in after and after[path] != ptr]
  assert not rebound, f"{task}: these tensors were replaced instead of written in place: {rebound}"


def test_the_recorder_names_each_host_read_and_where_it_came_from():
  hazards = CaptureHazards()
  x = torch.arange(6.0)
  with hazards:
    mask = x > 2
    x.sum().item()
    x[mask]
    x[torch.arange(2)] = 0.0
    x[0] = 1.0
    torch.tensor([1.0, 2.0])
    torch.bincount(torch.arange(3))
    x * torch.tensor(2.0)
    # The capturable forms.
    torch.where(mask, x, 0.0)
    x.index_fill_(0, torch.arange(2), 0.0)
    x[0].fill_(1.0)
    x[:2] = 1.0
    x[mask] = 0.0
  ops = [op for _, op, _ in hazards.found]
  assert ops == ["aten._local_scalar_dense", "aten.index", "aten.index_put_", "aten.copy_", "aten.lift_fresh",
                 "aten.bincount", "aten.lift_fresh"], ops
  assert all(where.startswith("outside coordex") for where, _, _ in hazards.found)
