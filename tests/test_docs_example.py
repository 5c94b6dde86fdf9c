"""The worked example in docs/declaring_tasks.md runs as written and builds a working task."""

from __future__ import annotations

import re
import sys
import types
from pathlib import Path

import torch

DOC = Path(__file__).resolve().parents[1] / "docs" / "declaring_tasks.md"


def test_worked_example_declares_a_working_task():
  blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
  # dataclasses look their module up in sys.modules, so the example runs as a real module.
  module = types.ModuleType("docs_declaring_tasks_example")
  sys.modules[module.__name__] = module
  exec(compile("\n".join(blocks), str(DOC), "exec"), module.__dict__)

  from coordex.envs import ManagerBasedRlEnv, list_tasks, make_task_cfg

  assert "DoublePendulum" in list_tasks()
  cfg = make_task_cfg("DoublePendulum")
  cfg.scene.num_envs = 4
  env = ManagerBasedRlEnv(cfg)
  # 3 joints + 3 velocities + 2 frames of the 1-d action
  assert env.observation_manager.group_dims == {"actor": 8, "critic": 8}
  env.step(torch.zeros(4, 1))
  # Upright poles: the custom tip_height reward pays ~1 per second of episode.
  assert torch.allclose(env.reward_manager.step_values["tip_up"], torch.full((4,), env.step_dt), atol=2e-3)
