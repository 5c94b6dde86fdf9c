"""Can a hand prior keep WalkGrab's bottle in the hand? Starts from demonstration frames in the carry
(1.0-2.0 s before each clip's end, the bottle held) and counts, per world, the steps the grasp
predicate holds while the body prior runs at zero residual and the hand is driven by:

    zero           the hand prior at zero residual
    fixed:A        fixed finger targets: start pose + A x (power grasp - start pose)
    greedy:B       each step, the hand residual in [-B, B]^12 (30 Adam steps through the decoder) that
                   puts the targets furthest past the joints in the closing direction
    policy:RUN     a trained run's (of task=) mean action for body and hand, in the env of its task.json
                   (its priors, not prior=)

    python tools/grip_check.py [prior=priors/hand_wuji_grasp/prior] [worlds=16] [steps=60] zero fixed:0.75 greedy:1
    python tools/grip_check.py policy:policies/walkgrab
    python tools/grip_check.py task=WalkGrabDex3 [prior=priors/hand_dex3_grasp/prior] zero greedy:1

task= is WalkGrab (G1 + WUJI, the default) or WalkGrabDex3 (G1 + Dex3-1, starting from its own
demonstrations); prior= defaults to the task's hand prior.

Prints, per mode, the worlds grasped for at least 5/6 of the steps, the mean grasped steps and the
share of episodes still running; greedy modes also the mean gap of the decoded targets [rad] (before
the hand term's EMA, which smooths them toward the last target).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import torch

from coordex.cli.args import UsageError, load_run
from coordex.envs import ManagerBasedRlEnv
from coordex.envs.registry import make_task_cfg
from coordex.mdp.state import joint_pos
from coordex.train.overrides import apply_overrides
from coordex_tasks.robots import DEX3, WUJI, HandSpec

_STARTS = ["device=cpu", "events.demo_start.share=1.0", "events.demo_start.window_s=[2.0,1.0]"]
TASKS = {"WalkGrab": WUJI, "WalkGrabDex3": DEX3}
"""Task -> the hand its robot carries."""


def _policy_run(mode: str, task: str) -> tuple[Path, dict]:
  """The checkpoint and task.json of a policy:RUN mode's run; refused unless it is a run of `task`."""
  arg = mode.partition(":")[2]
  try:
    checkpoint, info = load_run("checkpoint", arg)
  except (UsageError, FileNotFoundError, ValueError) as err:
    raise SystemExit(f"error: mode {mode!r}: {str(err).removeprefix('error: ')}") from None
  if info["task"] != task:
    raise SystemExit(f"error: mode {mode!r}: {arg} is a {info['task']} run; give a {task} run (task={task})")
  return checkpoint, info


def _env(task: str, prior: str, worlds: int, policy_run: tuple[Path, dict] | None) -> ManagerBasedRlEnv:
  if policy_run is not None:
    overrides = [o for o in policy_run[1]["overrides"] if not o.startswith("events.demo_start.")]
  else:
    overrides = [f"actions.hand.prior={prior}"]
  cfg = apply_overrides(make_task_cfg(task), [*overrides, f"scene.num_envs={worlds}", *_STARTS])
  return ManagerBasedRlEnv(cfg)


def _check(mode: str) -> None:
  kind, _, arg = mode.partition(":")
  try:
    ok = kind == "zero" and not arg or kind == "policy" and bool(arg) or kind in ("fixed", "greedy") and float(arg) > 0
  except ValueError:
    ok = False
  if not ok:
    raise SystemExit(f"error: mode {mode!r}: give zero, fixed:A (A > 0), greedy:B (B > 0) or policy:RUN")


def run(env: ManagerBasedRlEnv, mode: str, steps: int, policy_run: tuple[Path, dict] | None = None,
        spec: HandSpec = WUJI) -> str:
  kind, _, arg = mode.partition(":")
  torch.manual_seed(0)
  hand = env.action_manager.terms["hand"]
  robot = env.scene["robot"]
  names = tuple(spec.joint_names)
  cols = [robot.joint_names.index(j) for j in names]
  default = robot.default_joint_pos[:, cols]
  closed = torch.as_tensor(spec.pose(spec.power_grasp), dtype=torch.float32)
  sign = torch.sign(closed - torch.as_tensor(spec.pose({}), dtype=torch.float32))
  sign[sign == 0] = 1.0
  n = env.num_envs
  env.reset()
  policy = None
  if policy_run is not None:
    from coordex.train.play import load_policy
    vec_env, policy = load_policy(env, env.cfg, *policy_run)
    obs = vec_env.get_observations()
  start = joint_pos(env, "robot", names).clone()
  apply = hand.apply
  if kind == "fixed":
    fixed = start + float(arg) * (closed - start)

    def apply_fixed():
      hand.target[:] = fixed
      apply()

    hand.apply = apply_fixed
  held = torch.zeros(n)
  alive = torch.ones(n, dtype=torch.bool)
  gaps = []
  try:
    for _ in range(steps):
      action = torch.zeros(n, env.action_manager.action_dim)
      if kind == "greedy":
        bound = float(arg)
        obs, q = env.obs[hand.cfg.obs_group], joint_pos(env, "robot", names)
        u = torch.zeros(n, hand.action_dim, requires_grad=True)
        opt = torch.optim.Adam([u], lr=0.3)
        for _ in range(30):
          target = (default + hand.action_scale * hand.prior(obs, hand.cfg.residual_scale * bound * torch.tanh(u)))
          gap = ((target.clamp(*hand.joint_range) - q) * sign).mean(1)
          opt.zero_grad()
          (-gap.sum()).backward()
          opt.step()
        gaps.append(float(gap.detach().mean()))
        action[:, -hand.action_dim:] = bound * torch.tanh(u.detach())
      if policy is not None:
        with torch.inference_mode():
          obs, _, dones, _ = vec_env.step(policy(obs))
        alive &= ~dones.bool()
      else:
        _, _, terminated, truncated, _ = env.step(action)
        alive &= ~(terminated | truncated)
      held += ((env.reward_manager.step_values["hold_bottle"] > 0) & alive).float()
  finally:
    hand.apply = apply
  enough = math.ceil(steps * 5 / 6)
  line = (f"{mode}: {int((held >= enough).sum())} of {n} worlds grasped for {enough}+ of {steps} steps, "
          f"mean {held.mean():.1f} steps, {alive.float().mean():.2f} still running")
  return line + (f", mean gap {sum(gaps) / len(gaps):.3f} rad" if gaps else "")


def main() -> None:
  opts = {"task": "WalkGrab", "prior": None, "worlds": "16", "steps": "60"}
  modes = []
  for arg in sys.argv[1:]:
    key, sep, value = arg.partition("=")
    if sep:
      if key not in opts:
        raise SystemExit(f"error: {arg!r}: options are {', '.join(k + '=' for k in opts)}")
      opts[key] = value
    else:
      _check(arg)
      modes.append(arg)
  if opts["task"] not in TASKS:
    raise SystemExit(f"error: task={opts['task']!r}: give one of {', '.join(TASKS)}")
  if opts["prior"] == "":
    raise SystemExit("error: prior='': give a prior folder (a distillation run's <run>/prior) or leave prior= out")
  spec = TASKS[opts["task"]]
  prior = opts["prior"] or make_task_cfg(opts["task"]).actions.hand.prior
  runs = {mode: _policy_run(mode, opts["task"]) for mode in modes if mode.startswith("policy:")}  # before any env
  for key in ("worlds", "steps"):
    if not opts[key].isdigit() or int(opts[key]) < 1:
      raise SystemExit(f"error: {key}={opts[key]!r}: give a whole number of at least 1")
  for mode in modes or ["zero"]:  # a new env each, so that a mode's starts do not depend on the ones before
    torch.manual_seed(0)
    env = _env(opts["task"], prior, int(opts["worlds"]), runs.get(mode))
    print(run(env, mode, int(opts["steps"]), runs.get(mode), spec), flush=True)


if __name__ == "__main__":
  main()
