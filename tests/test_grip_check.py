"""tools/grip_check.py: from demonstration starts in the carry, the operator's power-grasp targets keep the
bottle grasped, the hand prior at zero residual runs, and a bad mode is refused before any env is built."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

TOOL = Path(__file__).resolve().parents[1] / "tools" / "grip_check.py"


def test_the_power_grasp_holds_from_demonstration_starts():
  out = subprocess.run([sys.executable, str(TOOL), "worlds=2", "steps=12", "fixed:1", "zero"], capture_output=True,
                       text=True, timeout=600)
  assert out.returncode == 0, out.stderr
  fixed, zero = out.stdout.strip().splitlines()
  assert re.match(r"fixed:1: 2 of 2 worlds grasped for 10\+ of 12 steps", fixed), fixed
  assert zero.startswith("zero: ") and "still running" in zero


def test_a_bad_mode_is_refused():
  out = subprocess.run([sys.executable, str(TOOL), "fixed:-1"], capture_output=True, text=True, timeout=60)
  assert out.returncode != 0 and "give zero, fixed:A (A > 0) or greedy:B (B > 0)" in out.stderr
