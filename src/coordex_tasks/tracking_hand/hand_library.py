"""The hand motion library: reference clips of the floating WUJI hand (a free palm and 20 fingers).

The paper's hand prior learns from retargeted human hand-object motions; none are available here, so
the library is made from the demonstrations and broadened so the prior does not collapse onto a few
grasps:

- **from the demonstrations**: every clip's palm pose and velocity (forward kinematics of the
  recorded state) and its finger joints, each at the speeds `speeds` (re-timed: positions
  interpolated, velocities scaled);
- **synthetic**: the palm drifting smoothly around a pose taken from a random demonstration frame
  (up to 6 cm and 0.3 rad, 0.1-0.5 Hz) while the fingers move through a random sequence of hand
  poses (open, power grasp, pre-shape, pinch, hook), each reached with a smooth step in
  0.3-0.8 s and held 0.3-1.0 s, with small per-joint offsets; everything inside the joint ranges.
  Synthetic clips are kinematic references (there is no object): the hand teacher tracks them
  with a kinematic wrist.

Each clip is a valid reference-motion file whose robot is the floating hand (`floating_wuji_hand_entity`).
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import torch

from coordex.motion.clip import EntityMotion, MotionClip, RootMotion, load_clip, save_clip
from coordex.motion.edit import body_as_floating, retime
from coordex.motion.kinematics import forward_kinematics
from coordex.motion.library import motion_files
from coordex.scene import Scene, SceneCfg
from coordex.scene.names import resolve_values
from coordex_tasks.robots import (
  WUJI_JOINT_NAMES,
  WUJI_OPEN_JOINT_POS,
  WUJI_PALM_BODY,
  WUJI_POWER_GRASP,
  g1_wuji_entity,
)

CLOSED = WUJI_POWER_GRASP
HAND_POSES = {
  "open": {},
  "power": CLOSED,
  "preshape": {k: 0.5 * v for k, v in CLOSED.items()},
  "pinch": {"right_finger1_joint1": 0.9, "right_finger1_joint2": 0.6, "right_finger1_joint3": 0.5,
            "right_finger1_joint4": 0.5, "right_finger2_joint1": 0.8, "right_finger2_joint3": 0.7,
            "right_finger2_joint4": 0.5, "right_finger[3-5]_joint1": 0.2},
  "hook": {"right_finger[2-5]_joint1": 0.3, "right_finger[2-5]_joint3": 1.2, "right_finger[2-5]_joint4": 1.0},
}
"""Named finger poses over the open hand ({pattern: rad})."""


def _pose(values: dict[str, float], limits: np.ndarray) -> np.ndarray:
  pose = np.zeros(len(WUJI_JOINT_NAMES))
  for index, value in resolve_values({**WUJI_OPEN_JOINT_POS, **values}, list(WUJI_JOINT_NAMES), "joint").items():
    pose[index] = value
  return np.clip(pose, limits[:, 0], limits[:, 1])


def _robot_scene() -> Scene:
  return Scene(SceneCfg(num_envs=1, entities={"robot": g1_wuji_entity()}), torch.device("cpu"))


def _finger_limits(model: mujoco.MjModel) -> np.ndarray:
  ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"robot/{n}") for n in WUJI_JOINT_NAMES]
  return np.array([model.jnt_range[j] for j in ids])


def demonstration_hand_clips(source, speeds: tuple[float, ...], scene: Scene | None = None) -> list[MotionClip]:
  """Palm-and-fingers clips of every demonstration in `source`, at each speed."""
  scene = scene or _robot_scene()
  out = []
  for path in motion_files(source):
    clip = load_clip(path, fps=60, joint_names=tuple(scene["robot"].joint_names))
    kin = forward_kinematics(clip, scene.mj_model)
    hand = body_as_floating(clip, kin, WUJI_PALM_BODY, WUJI_JOINT_NAMES, meta={"source": path.name})
    out += [hand if speed == 1.0 else retime(hand, speed) for speed in speeds]
  return out


def _quat_from_rotvec(r: np.ndarray) -> np.ndarray:
  q = np.zeros((len(r), 4))
  for t, v in enumerate(r):
    mujoco.mju_axisAngle2Quat(q[t], v / max(np.linalg.norm(v), 1e-12), np.linalg.norm(v))
  return q


def _world_ang_vel(quat: np.ndarray, fps: int) -> np.ndarray:
  """Central differences: the rotation from q_{t-1} to q_{t+1}, in the world frame, over 2 dt."""
  T = len(quat)
  out = np.zeros((T, 3))
  for t in range(T):
    a, b = quat[max(t - 1, 0)], quat[min(t + 1, T - 1)]
    span = (min(t + 1, T - 1) - max(t - 1, 0)) / fps
    if span == 0:
      continue
    rel = np.zeros(4)
    conj = a * np.array([1, -1, -1, -1])
    mujoco.mju_mulQuat(rel, b, conj)  # world-frame rotation from a to b
    vel = np.zeros(3)
    mujoco.mju_quat2Vel(vel, rel, span)
    out[t] = vel
  return out


def synthetic_hand_clip(rng: np.random.Generator, palm_pos: np.ndarray, palm_quat: np.ndarray, limits: np.ndarray,
                        duration_s: float, fps: int = 60) -> MotionClip:
  """A kinematic clip: the palm drifting around (palm_pos, palm_quat), the fingers through random hand poses."""
  T = int(round(duration_s * fps))
  t = np.arange(T) / fps
  pos = np.tile(palm_pos, (T, 1)).astype(float)
  rotvec = np.zeros((T, 3))
  for _ in range(3):
    amp, freq, phase = rng.uniform(0.0, 0.02, 3), rng.uniform(0.1, 0.5, 3), rng.uniform(0, 2 * np.pi, 3)
    pos += amp * (np.sin(2 * np.pi * freq * t[:, None] + phase) - np.sin(phase))
    amp = rng.uniform(0.0, 0.1, 3)
    rotvec += amp * (np.sin(2 * np.pi * freq * t[:, None] + phase) - np.sin(phase))
  quat = np.stack([np.zeros(4)] * T)
  delta = _quat_from_rotvec(rotvec)
  for k in range(T):
    mujoco.mju_mulQuat(quat[k], palm_quat, delta[k])
  names = list(HAND_POSES)
  fingers = np.zeros((T, len(WUJI_JOINT_NAMES)))
  current = _pose({}, limits)
  k = 0
  sequence = []
  while k < T:
    goal = _pose(HAND_POSES[names[rng.integers(len(names))]], limits)
    goal = np.clip(goal + rng.uniform(-0.05, 0.05, goal.shape), limits[:, 0], limits[:, 1])
    move, hold = int(rng.uniform(0.3, 0.8) * fps), int(rng.uniform(0.3, 1.0) * fps)
    s = np.linspace(0.0, 1.0, move, endpoint=False)
    s = s * s * (3 - 2 * s)  # smoothstep: zero speed at both ends
    segment = np.concatenate([current + s[:, None] * (goal - current), np.tile(goal, (hold, 1))])
    fingers[k : k + len(segment)] = segment[: T - k]
    k += len(segment)
    current = goal
    sequence.append(goal.round(3).tolist())
  robot = EntityMotion(
    WUJI_JOINT_NAMES, fingers.astype(np.float32), (np.gradient(fingers, axis=0) * fps).astype(np.float32),
    RootMotion(pos.astype(np.float32), quat.astype(np.float32), (np.gradient(pos, axis=0) * fps).astype(np.float32),
               _world_ang_vel(quat, fps).astype(np.float32)),
  )
  return MotionClip(fps, robot, {}, {"synthetic": True, "finger_goals": len(sequence)})


def build_hand_library(source, out: Path, seed: int = 0, speeds: tuple[float, ...] = (0.8, 1.0, 1.25),
                       synthetic: int = 40, synthetic_s: tuple[float, float] = (6.0, 10.0)) -> dict:
  """Write the library's clips into `out` (hand_<k>.npz) and `library.json`; returns that summary."""
  if synthetic < 0 or not speeds or min(speeds) <= 0:
    raise ValueError(f"synthetic={synthetic} must be >= 0 and speeds {speeds} positive")
  scene = _robot_scene()
  limits = _finger_limits(scene.mj_model)
  clips = demonstration_hand_clips(source, speeds, scene)
  rng = np.random.default_rng(seed)
  for _ in range(synthetic):
    donor = clips[rng.integers(len(clips))]
    frame = rng.integers(donor.num_frames)
    clips.append(synthetic_hand_clip(rng, donor.robot.root.pos[frame].astype(float),
                                     donor.robot.root.quat[frame].astype(float), limits, rng.uniform(*synthetic_s)))
  out.mkdir(parents=True, exist_ok=True)
  for k, clip in enumerate(clips):
    save_clip(clip, out / f"hand_{k:03d}.npz")
  summary = {
    "clips": len(clips), "from_demonstrations": len(clips) - synthetic, "synthetic": synthetic,
    "seconds": round(sum(c.duration_s for c in clips), 2), "speeds": list(speeds), "seed": seed,
  }
  (out / "library.json").write_text(json.dumps(summary, indent=2))
  return summary
