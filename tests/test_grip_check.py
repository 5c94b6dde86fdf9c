"""tools/grip_check.py: from demonstration starts in the carry, the operator's power-grasp targets keep the
bottle grasped, the hand prior at zero residual runs, the shipped grasp prior grips within the residual's bound
where the free-space prior does not, and a bad mode is refused before any env is built."""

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


def _greedy(prior: str) -> tuple[int, float]:
  out = subprocess.run([sys.executable, str(TOOL), f"prior={prior}", "worlds=4", "steps=30", "greedy:1"],
                       capture_output=True, text=True, timeout=600)
  assert out.returncode == 0, out.stderr
  line = out.stdout.strip().splitlines()[-1]
  found = re.match(r"greedy:1: (\d) of 4 worlds .* mean gap (-?[\d.]+) rad", line)
  assert found, line
  return int(found[1]), float(found[2])


def test_the_grasp_prior_grips_within_the_bound_and_the_free_space_prior_does_not():
  # Measured: the grasp prior 3 of 4 worlds (gap 0.39 rad), the free-space prior 0 of 4 (gap 0.11 rad).
  grasped, gap = _greedy("priors/hand_wuji_grasp/prior")
  assert grasped >= 2 and gap > 0.3, (grasped, gap)
  grasped, gap = _greedy("priors/hand_wuji/prior")
  assert grasped == 0 and gap < 0.2, (grasped, gap)


def test_a_bad_mode_is_refused():
  out = subprocess.run([sys.executable, str(TOOL), "fixed:-1"], capture_output=True, text=True, timeout=60)
  assert out.returncode != 0 and "give zero, fixed:A (A > 0) or greedy:B (B > 0)" in out.stderr
