"""Record demonstrations: a scripted operator drives the leg controller, arm IK and fingers in N worlds.

Everything recorded is simulated state: after each control step the qpos/qvel of every world is
kept, and a world's frames become a clip only if its operator met the task's success condition and
the robot never fell. Worlds run side by side (one batch of `num_worlds`), batches follow each other
until `attempts` attempts are done. An attempt's randomness comes from (seed, attempt index), so a
set is regenerated exactly by the same command on the same device.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import mujoco
import numpy as np
import torch

from coordex.motion.clip import EntityMotion, MotionClip, RootMotion, save_clip
from coordex.motion.ik import ArmIk, ArmIkCfg
from coordex.motion.operator import Operator


@dataclass
class DemoSettings:
  """How a task's demonstrations are recorded (a task's DemoCfg fills these)."""

  operator: type[Operator]
  ik: ArmIkCfg
  arm_command: str = "arm_targets"
  finger_command: str = "finger_targets"
  velocity_command: str = "base_velocity"
  min_duration_s: float = 8.0
  max_duration_s: float = 15.0
  objects: tuple[str, ...] = ()
  """Scene entities recorded beside the robot."""
  gravity_feedforward: bool = True
  """Offset each arm target by (gravity torque at the IK solution) / kp: the arm's 10 Hz PD servos
  sag under the hand's weight (the palm hung 17 cm below the IK solution at full reach without it)."""
  velocity_lead_s: float = 0.07
  """[s] Arm targets lead the IK solution by its velocity times this: a PD servo at 10 Hz with
  damping ratio 2 trails a moving target by about 0.064 s, and a world-fixed palm target on a walking
  body is a moving joint target (the palm ran 3.5 cm past a bottle without the lead)."""


@dataclass
class AttemptResult:
  attempt: int
  success: bool
  fell: bool
  frames: int
  file: str | None
  reason: str
  meta: dict[str, Any] = field(default_factory=dict)


@dataclass
class RecordReport:
  task: str
  seed: int
  fps: int
  attempts: list[AttemptResult]

  def summary(self) -> dict[str, Any]:
    kept = [a for a in self.attempts if a.file is not None]
    seconds = sum(a.frames for a in kept) / self.fps
    return {
      "task": self.task, "seed": self.seed, "attempts": len(self.attempts), "clips": len(kept),
      "success_rate": len(kept) / max(len(self.attempts), 1),
      "falls": sum(a.fell for a in self.attempts), "total_seconds": seconds,
    }


def record(
  env: Any,
  policy: Callable[[Any], torch.Tensor],
  settings: DemoSettings,
  task: str,
  attempts: int,
  seed: int,
  out_dir: Path,
  vec_env: Any,
  progress: bool = True,
) -> RecordReport:
  """Run `attempts` demonstrations in batches of env.num_envs and write the successful ones to out_dir."""
  out_dir.mkdir(parents=True, exist_ok=True)
  n = env.num_envs
  fps = round(1.0 / env.step_dt)
  max_steps = int(settings.max_duration_s * fps)
  mjm = env.scene.mj_model
  ik = ArmIk(mjm, settings.ik, n, env.step_dt)
  robot = env.scene["robot"]
  arm_cmd = env.command_manager.terms[settings.arm_command]
  finger_cmd = env.command_manager.terms[settings.finger_command]
  vel_cmd = env.command_manager.terms[settings.velocity_command]
  arm_joints = tuple(j.removeprefix("robot/") for j in settings.ik.joints)
  arm_cols = _columns_in(arm_cmd.joint_names, arm_joints)
  arm_qpos = robot.joint_columns(arm_joints).qpos.cpu().numpy()
  arm_kp = _joint_stiffness(mjm, settings.ik.joints)
  results: list[AttemptResult] = []
  first = 0
  batches = -(-attempts // n)
  start = time.time()
  for batch in range(batches):
    env.reset(seed=seed * 1000 + batch)
    operator = settings.operator(env, seed=seed * 100_000 + first)
    operator.place()
    env.sim.forward()
    env.state_cache.clear()
    obs = vec_env.get_observations()
    qpos0 = env.sim.qpos.cpu().numpy().astype(np.float64)
    for w in range(n):
      ik.reset(w, qpos0[w])
    frames_q = [env.sim.qpos.cpu().numpy().copy()]
    frames_v = [env.sim.qvel.cpu().numpy().copy()]
    fell = np.zeros(n, bool)
    active = np.ones(n, bool)
    previous = qpos0[:, arm_qpos]
    for t in range(max_steps):
      out = operator.step(t)
      qpos = env.sim.qpos.cpu().numpy().astype(np.float64)
      targets = arm_cmd.command.cpu().numpy().copy()
      for w in np.flatnonzero(active):
        solution = ik.solve(w, qpos[w], out.palm_pos[w], out.palm_quat[w])
        feedforward = ik.gravity_torque(w) / arm_kp if settings.gravity_feedforward else 0.0
        lead = settings.velocity_lead_s * (solution - previous[w]) / env.step_dt
        previous[w] = solution
        targets[w, arm_cols] = solution + lead + feedforward
      arm_cmd.command.copy_(torch.as_tensor(targets, dtype=arm_cmd.command.dtype, device=env.device))
      finger_cmd.command.copy_(torch.as_tensor(out.fingers, dtype=finger_cmd.command.dtype, device=env.device))
      vel_cmd.command.copy_(torch.as_tensor(out.base_velocity, dtype=vel_cmd.command.dtype, device=env.device))
      with torch.inference_mode():
        obs, _, dones, extras = vec_env.step(policy(obs))
      ended = dones.bool().cpu().numpy()
      time_outs = extras["time_outs"].cpu().numpy()
      fell |= active & ended & ~time_outs
      active &= ~ended & ~operator.finished
      frames_q.append(env.sim.qpos.cpu().numpy().copy())
      frames_v.append(env.sim.qvel.cpu().numpy().copy())
      if progress and (t % 60 == 59 or not active.any()):
        rate = (t + 1) * n / max(time.time() - start, 1e-9)
        print(f"\rbatch {batch + 1}/{batches}  step {t + 1}/{max_steps}  active {int(active.sum())}/{n}  "
              f"successes so far {sum(r.file is not None for r in results) + int((operator.success & ~fell).sum())}  "
              f"{rate:.0f} world-steps/s", end="", file=sys.stderr, flush=True)
      if not active.any():
        break
    q = np.stack(frames_q)
    v = np.stack(frames_v)
    for w in range(min(n, attempts - first)):
      attempt = first + w
      results.append(_finish(env, settings, task, seed, attempt, w, operator, fell[w], q[:, w], v[:, w], fps, out_dir))
    first += n
    start = time.time()
  if progress:
    print(file=sys.stderr)
  report = RecordReport(task, seed, fps, results)
  (out_dir / "report.json").write_text(report_json(report.summary(), [a.__dict__ for a in results]))
  return report


def report_json(summary: dict, attempts: list[dict]) -> str:
  """The report as JSON: the summary indented, then one attempt a line (a hundred attempts stay readable)."""
  head = json.dumps(summary, indent=2).replace("\n", "\n  ")
  body = "[\n    " + ",\n    ".join(json.dumps(a) for a in attempts) + "\n  ]" if attempts else "[]"
  return f'{{\n  "summary": {head},\n  "attempts": {body}\n}}\n'


def _finish(env, settings: DemoSettings, task: str, seed: int, attempt: int, w: int, operator: Operator,
            fell: bool, q: np.ndarray, v: np.ndarray, fps: int, out_dir: Path) -> AttemptResult:
  meta = {"task": task, "seed": seed, "attempt": attempt, **operator.meta(w)}
  if fell:
    return AttemptResult(attempt, False, True, 0, None, "fell", meta)
  if operator.failure[w]:
    return AttemptResult(attempt, False, False, 0, None, operator.failure[w], meta)
  if not operator.success[w] or not operator.finished[w]:
    phase = operator.describe_phases()[operator.phase[w]]
    return AttemptResult(attempt, False, False, 0, None, f"not done in time (phase {phase})", meta)
  end = int(operator.end_step[w]) + 1
  frames = end + 1
  if frames < settings.min_duration_s * fps:
    return AttemptResult(attempt, True, False, frames, None, f"too short ({frames / fps:.1f} s)", meta)
  clip = MotionClip(
    fps=fps,
    robot=_entity_motion(env, "robot", q[:frames], v[:frames]),
    objects={name: _entity_motion(env, name, q[:frames], v[:frames]) for name in settings.objects},
    meta={**meta, "success_frame": int(operator.success_step[w])},
  )
  path = save_clip(clip, out_dir / f"{task.lower()}_s{seed}_{attempt:03d}.npz")
  return AttemptResult(attempt, True, False, frames, path.name, "success", clip.meta)


def _entity_motion(env, name: str, q: np.ndarray, v: np.ndarray) -> EntityMotion:
  ent = env.scene[name]
  qa = ent.joint_qpos_adr.cpu().numpy()
  da = ent.joint_dof_adr.cpu().numpy()
  root = None
  if ent.is_floating:
    a, d = ent.root_qpos_adr, ent.root_dof_adr
    quat = q[:, a + 3 : a + 7]
    root = RootMotion(
      pos=q[:, a : a + 3], quat=quat,
      lin_vel=v[:, d : d + 3], ang_vel=_rotate(quat, v[:, d + 3 : d + 6]),
    )
  return EntityMotion(joint_names=tuple(ent.joint_names), joint_pos=q[:, qa], joint_vel=v[:, da], root=root)


def _rotate(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
  """Rotate body-frame vectors into the world frame by (w, x, y, z) quaternions, row by row."""
  w, xyz = quat[:, :1], quat[:, 1:]
  t = 2.0 * np.cross(xyz, vec)
  return vec + w * t + np.cross(xyz, t)


def _joint_stiffness(model: mujoco.MjModel, joints: tuple[str, ...]) -> np.ndarray:
  """kp of the position servo driving each joint."""
  kp = []
  for name in joints:
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    acts = [a for a in range(model.nu) if model.actuator_trnid[a, 0] == j]
    if len(acts) != 1:
      raise ValueError(f"joint {name!r} needs exactly one actuator, has {len(acts)}")
    kp.append(float(model.actuator_gainprm[acts[0], 0]))
  return np.array(kp)


def _columns_in(names: tuple[str, ...] | list[str], wanted: tuple[str, ...]) -> list[int]:
  missing = [n for n in wanted if n not in names]
  if missing:
    raise ValueError(f"IK joints {missing} are not in the arm command's joints {list(names)}")
  return [list(names).index(n) for n in wanted]
