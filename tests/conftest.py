"""Fixtures shared by test modules."""

from __future__ import annotations

from pathlib import Path

import pytest

import coordex  # noqa: F401  (chooses the headless GL backend before a test module imports mujoco)

ASSETS = Path(__file__).resolve().parents[1] / "assets"
TINY_DISTILLATION = ["scene.num_envs=2", "agent.max_iterations=1", "agent.num_steps_per_env=4", "device=cpu"]


@pytest.fixture(scope="session")
def tiny_priors(tmp_path_factory) -> dict[str, Path]:
  """Body and hand prior folders from one-iteration CPU distillations of the shipped teachers: the
  downstream tasks' CPU chain (untrained, but of the real layouts)."""
  from coordex.envs import make_task_cfg
  from coordex.train.overrides import apply_overrides
  from coordex.train.runner import train
  from coordex_tasks.tracking_hand.hand_library import build_hand_library

  root = tmp_path_factory.mktemp("priors")
  demo = sorted((ASSETS / "demos" / "walkgrab").glob("*.npz"))[0]
  build_hand_library(demo, root / "hand", seed=0, speeds=(1.0,), synthetic=1, synthetic_s=(3.0, 3.0))
  body = train(apply_overrides(make_task_cfg("BodyPrior"), TINY_DISTILLATION), TINY_DISTILLATION, log_root=root)
  hand_overrides = [*TINY_DISTILLATION, f"commands.motion.motions={root / 'hand'}",
                    "agent.teacher=policies/hand_grasp_tracking_wuji"]
  hand = train(apply_overrides(make_task_cfg("HandPrior"), hand_overrides), hand_overrides, log_root=root)
  return {"body": body / "prior", "hand": hand / "prior"}
