"""tools/grip_check.py: from demonstration starts in the carry, the operator's power-grasp targets keep the
bottle grasped (WUJI and Dex3-1), the hand prior at zero residual runs, the shipped grasp priors (WUJI and
Dex3-1) grip within the residual's bound and not at zero residual, the shipped WalkGrab policy
keeps the bottle that the priors alone drop, and a bad mode is refused before any env is built."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "grip_check.py"


@pytest.mark.parametrize("task", ["WalkGrab", "WalkGrabDex3"])
def test_the_power_grasp_holds_from_demonstration_starts(task):
  out = subprocess.run([sys.executable, str(TOOL), f"task={task}", "worlds=2", "steps=12", "fixed:1", "zero"],
                       capture_output=True, text=True, timeout=600)
  assert out.returncode == 0, out.stderr
  fixed, zero = out.stdout.strip().splitlines()
  assert re.match(r"fixed:1: 2 of 2 worlds grasped for 10\+ of 12 steps", fixed), fixed
  assert zero.startswith("zero: ") and "still running" in zero


def _greedy_and_zero(prior: str, task: str = "WalkGrab") -> tuple[int, float, int]:
  """Worlds grasped and mean gap with the hand residual searched in [-1, 1]^12, and worlds grasped at zero."""
  out = subprocess.run([sys.executable, str(TOOL), f"task={task}", f"prior={prior}", "worlds=4", "steps=30", "greedy:1",
                        "zero"], capture_output=True, text=True, timeout=600)
  assert out.returncode == 0, out.stderr
  greedy, zero = out.stdout.strip().splitlines()[-2:]
  found = re.match(r"greedy:1: (\d) of 4 worlds .* mean gap (-?[\d.]+) rad", greedy)
  at_zero = re.match(r"zero: (\d) of 4 worlds", zero)
  assert found and at_zero, (greedy, zero)
  return int(found[1]), float(found[2]), int(at_zero[1])


# The free-space priors distilled from the free-space teachers gripped in 0 of 4 worlds here (gaps 0.11 and
# -0.09 rad; docs/walkgrab.md, docs/hands.md); they are no longer shipped (docs/results.md, "Retired artifacts").
def test_the_grasp_prior_grips_within_the_bound_and_not_at_zero_residual():
  # Measured: greedy 3 of 4 worlds (gap 0.39 rad); zero residual 0 of 4.
  grasped, gap, at_zero = _greedy_and_zero("priors/hand_wuji_grasp/prior")
  assert grasped >= 2 and gap > 0.3 and at_zero == 0, (grasped, gap, at_zero)


def test_the_dex3_grasp_prior_grips_within_the_bound_and_not_at_zero_residual():
  # Measured: greedy 3 of 4 worlds (gap 0.31 rad); zero residual 0 of 4.
  grasped, gap, at_zero = _greedy_and_zero("priors/hand_dex3_grasp/prior", "WalkGrabDex3")
  assert grasped >= 2 and gap > 0.2 and at_zero == 0, (grasped, gap, at_zero)


def test_the_shipped_walkgrab_policy_keeps_the_bottle_the_priors_alone_drop():
  # Measured: the policy 7 of 8 worlds (26.6 grasped steps on average), zero residual 0 of 8 (1.1).
  out = subprocess.run([sys.executable, str(TOOL), "worlds=8", "steps=30", "policy:policies/walkgrab", "zero"],
                       capture_output=True, text=True, timeout=600)
  assert out.returncode == 0, out.stderr
  found = [re.match(r"\S+: (\d) of 8 worlds grasped for 25\+ of 30 steps, mean ([\d.]+) steps", line)
           for line in out.stdout.strip().splitlines()[-2:]]
  assert all(found), out.stdout
  (policy_worlds, policy_steps), (zero_worlds, zero_steps) = [(int(f[1]), float(f[2])) for f in found]
  assert policy_worlds >= 3 and policy_steps > 12, (policy_worlds, policy_steps)
  assert zero_worlds == 0 and zero_steps < 5, (zero_worlds, zero_steps)


@pytest.mark.parametrize("argv, fragment", [
  (["fixed:-1"], "give zero, fixed:A (A > 0), greedy:B (B > 0) or policy:RUN"),
  (["zero", "policy:policies/g1_velocity"], "is a G1Velocity run; give a WalkGrab run"),
  (["task=WalkGrabDex3", "policy:policies/walkgrab"], "is a WalkGrab run; give a WalkGrabDex3 run"),
  (["task=HandGrasp", "zero"], "task='HandGrasp': give one of WalkGrab, WalkGrabDex3"),
  (["prior=", "zero"], "prior='': give a prior folder"),
  (["policy:policies/nope"], "checkpoint=policies/nope does not exist"),
])
def test_a_bad_mode_is_refused(argv, fragment):
  out = subprocess.run([sys.executable, str(TOOL), *argv], capture_output=True, text=True, timeout=60)
  assert out.returncode != 0 and fragment in out.stderr and "Traceback" not in out.stderr, out.stderr
