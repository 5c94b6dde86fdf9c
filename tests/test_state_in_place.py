"""Term state is updated in place: on CUDA the scoring and observe steps are captured graphs whose
replays read and write the tensors seen at capture, so a term that rebinds an attribute to a new
tensor silently stops updating. Checked on the CPU by tensor storage, across steps and resets."""

from __future__ import annotations

import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, make_task_cfg
from coordex.train.overrides import apply_overrides

MANAGERS = ("command_manager", "action_manager", "termination_manager", "reward_manager", "metrics_manager")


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


def _snapshot(env) -> dict[str, int]:
  out: dict[str, int] = {}
  for name in MANAGERS:
    _storage(getattr(env, name), name, out, set())
  return out


@pytest.mark.parametrize("task", ["WalkGrab", "WalkPickTurn", "OpenFridge"])
def test_term_state_keeps_its_storage_across_steps_and_resets(task, tiny_priors):
  overrides = ["scene.num_envs=2", "device=cpu", "episode_length_s=0.1", f"actions.body.prior={tiny_priors['body']}",
               f"actions.hand.prior={tiny_priors['hand']}"]
  env = ManagerBasedRlEnv(apply_overrides(make_task_cfg(task), overrides))
  env.reset()
  before = _snapshot(env)
  gen = torch.Generator().manual_seed(0)
  for _ in range(10):  # 0.1 s episodes: every world resets on the 6th step
    env.step(torch.randn(2, env.action_manager.action_dim, generator=gen))
  after = _snapshot(env)
  assert len(before) > 50
  rebound = [path for path, ptr in before.items() if path in after and after[path] != ptr]
  assert not rebound, f"{task}: these tensors were replaced instead of written in place: {rebound}"
