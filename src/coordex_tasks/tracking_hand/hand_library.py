"""The hand motion library: reference clips of a floating hand (a free palm and its fingers), WUJI by default.

The paper's hand prior learns from retargeted human hand-object motions; none are available here, so
the library is made from the demonstrations and broadened so the prior does not collapse onto a few
grasps:

- **from the demonstrations**: every clip's palm pose and velocity (forward kinematics of the
  recorded state) and its finger joints, each at the speeds `speeds` (re-timed: positions
  interpolated, velocities scaled). For a hand other than the recorded one (Dex3-1 from the WUJI
  demonstrations), the palm pose comes from the same body motion on the G1 carrying that hand, and
  the fingers are retargeted by closure (`coordex_tasks.robots.hands.retarget_fingers`);
- **synthetic**: the palm drifting smoothly around a pose taken from a random demonstration frame
  (up to 6 cm and 0.3 rad, 0.1-0.5 Hz) while the fingers move through a random sequence of hand
  poses (open, power grasp, pre-shape, pinch, hook), each reached with a smooth step in
  0.3-0.8 s and held 0.3-1.0 s, with small per-joint offsets; everything inside the joint ranges.
  Synthetic clips are kinematic references with nothing to touch: the hand teacher tracks them
  with a kinematic wrist (with `objects`, the demonstrations' objects are parked out of reach).

Each clip is a valid reference-motion file whose robot is the floating hand (`HandSpec.floating`).
"""

from __future__ import annotations

import json
import typing
from pathlib import Path

import mujoco
import numpy as np
import torch

from coordex.motion.clip import EntityMotion, MotionClip, RootMotion, load_clip, save_clip
from coordex.motion.edit import body_as_floating, retime
from coordex.motion.kinematics import forward_kinematics
from coordex.motion.library import motion_files
from coordex.scene import Scene, SceneCfg
from coordex.train.pipeline import HandLibraryFingers
from coordex_tasks.robots import G1_JOINT_NAMES, HANDS, WUJI, HandSpec
from coordex_tasks.robots.hands import retarget_fingers

HAND_POSES = WUJI.library_poses
"""The WUJI hand's named finger poses ({pattern: rad} over the open hand)."""


def _pose(hand: HandSpec, values: dict[str, float], limits: np.ndarray) -> np.ndarray:
  """A named pose inside the joint ranges (the WUJI thumb's open stop sits at its range's end)."""
  return np.clip(hand.pose(values), limits[:, 0], limits[:, 1])


def _robot_scene(hand: HandSpec) -> Scene:
  return Scene(SceneCfg(num_envs=1, entities={"robot": hand.robot()}), torch.device("cpu"))


def _finger_limits(model: mujoco.MjModel, hand: HandSpec) -> np.ndarray:
  ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"robot/{n}") for n in hand.joint_names]
  return np.array([model.jnt_range[j] for j in ids])


def recorded_hand(joint_names: tuple[str, ...]) -> HandSpec:
  """The hand whose joints a recorded robot carries."""
  for hand in HANDS.values():
    if set(hand.joint_names) <= set(joint_names):
      return hand
  raise ValueError(f"the clip's robot carries none of the known hands {sorted(HANDS)}")


def _on_hand(clip: MotionClip, hand: HandSpec) -> MotionClip:
  """The clip's body motion with `hand`'s fingers (retargeted from the recorded hand's)."""
  names = clip.robot.joint_names
  source = recorded_hand(names)
  if source is hand:
    return clip
  body = [names.index(n) for n in G1_JOINT_NAMES]
  fingers = retarget_fingers(clip.robot.joint_pos[:, [names.index(n) for n in source.joint_names]], source, hand)
  robot = EntityMotion(
    (*G1_JOINT_NAMES, *hand.joint_names),
    np.concatenate([clip.robot.joint_pos[:, body], fingers], axis=1).astype(np.float32),
    np.concatenate([clip.robot.joint_vel[:, body], np.gradient(fingers, axis=0) * clip.fps], axis=1).astype(np.float32),
    clip.robot.root,
  )
  return MotionClip(clip.fps, robot, clip.objects, {**clip.meta, "fingers_retargeted_from": source.name})


FINGERS = typing.get_args(HandLibraryFingers)


def _with_commanded_fingers(clip: MotionClip) -> MotionClip:
  """The clip with the recorded hand's finger joints replaced by the operator's commanded targets."""
  from coordex_tasks.demos.walkgrab import commanded_fingers

  source = recorded_hand(clip.robot.joint_names)
  names = list(clip.robot.joint_names)
  cols = [names.index(j) for j in source.joint_names]
  q, v = clip.robot.joint_pos.copy(), clip.robot.joint_vel.copy()
  q[:, cols] = commanded_fingers(clip, source)
  v[:, cols] = np.gradient(q[:, cols], axis=0) * clip.fps
  robot = EntityMotion(clip.robot.joint_names, q, v, clip.robot.root)
  return MotionClip(clip.fps, robot, clip.objects, {**clip.meta, "fingers": "commanded"})


def demonstration_hand_clips(source, speeds: tuple[float, ...], scene: Scene | None = None,
                             hand: HandSpec = WUJI, fingers: str = "recorded", objects: bool = False) -> list[MotionClip]:
  """Palm-and-fingers clips of `hand` for every demonstration in `source`, at each speed; `scene` holds
  the G1 carrying that hand (built when not given). `fingers`: the recorded finger joints, or the
  targets the operator commanded (WalkGrab demonstrations: a closed hand's targets lie beyond the
  joints stalled on the bottle, the grip). `objects`: keep the demonstrations' objects (world frame)."""
  if fingers not in FINGERS:
    raise ValueError(f"fingers={fingers!r}: give one of {FINGERS}")
  scene = scene or _robot_scene(hand)
  paths = motion_files(source)
  loaded = [load_clip(path, fps=60) for path in paths]
  if objects:
    _check_objects(paths, loaded)
  out = []
  for path, clip in zip(paths, loaded):
    clip = _on_hand(_with_commanded_fingers(clip) if fingers == "commanded" else clip, hand)
    kin = forward_kinematics(clip, scene.mj_model)
    floating = body_as_floating(clip, kin, hand.palm_body, hand.joint_names, meta={"source": path.name},
                                objects=objects)
    out += [floating if speed == 1.0 else retime(floating, speed) for speed in speeds]
  return out


def _check_objects(paths, clips: list[MotionClip]) -> None:
  """Objects to keep must be the same free bodies in every demonstration (synthetic clips park them)."""
  names = sorted(clips[0].objects)
  if not names:
    raise ValueError(f"objects=true: the demonstrations ({paths[0].parent}) carry no objects to keep")
  for path, clip in zip(paths, clips):
    if sorted(clip.objects) != names:
      raise ValueError(f"objects=true needs the same objects in every demonstration: {path.name} has "
                       f"{sorted(clip.objects)}, {paths[0].name} {names}")
    jointed = [n for n, m in clip.objects.items() if m.root is None or len(m.joint_names)]
    if jointed:
      raise ValueError(f"objects=true keeps free bodies only; {path.name}'s {jointed} have joints or no free root "
                       "(a fridge door is not parked out of reach)")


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


PARKED_BELOW = 1.0
"""How far below a synthetic clip's palm its objects are parked [m] (out of the fingers' reach)."""


def parked_objects(names, palm_pos: np.ndarray, frames: int) -> dict[str, EntityMotion]:
  """Objects at rest PARKED_BELOW under `palm_pos`, for a clip that has none to touch (a library whose
  clips carry objects needs them in every clip)."""
  pos = np.tile(np.asarray(palm_pos, dtype=np.float32) - np.array([0.0, 0.0, PARKED_BELOW], np.float32), (frames, 1))
  quat = np.tile(np.array([1.0, 0.0, 0.0, 0.0], np.float32), (frames, 1))
  zero = np.zeros((frames, 3), np.float32)
  empty = np.zeros((frames, 0), np.float32)
  return {n: EntityMotion((), empty, empty, RootMotion(pos.copy(), quat.copy(), zero.copy(), zero.copy())) for n in names}


def synthetic_hand_clip(rng: np.random.Generator, palm_pos: np.ndarray, palm_quat: np.ndarray, limits: np.ndarray,
                        duration_s: float, fps: int = 60, hand: HandSpec = WUJI, objects=()) -> MotionClip:
  """A kinematic clip: the palm drifting around (palm_pos, palm_quat), the fingers through random poses of
  `hand.library_poses`; `limits` (joints, 2) are the finger joints' ranges; `objects` (names) parked."""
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
  names = list(hand.library_poses)
  fingers = np.zeros((T, len(hand.joint_names)))
  current = _pose(hand, {}, limits)
  k = 0
  sequence = []
  while k < T:
    goal = _pose(hand, hand.library_poses[names[rng.integers(len(names))]], limits)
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
    hand.joint_names, fingers.astype(np.float32), (np.gradient(fingers, axis=0) * fps).astype(np.float32),
    RootMotion(pos.astype(np.float32), quat.astype(np.float32), (np.gradient(pos, axis=0) * fps).astype(np.float32),
               _world_ang_vel(quat, fps).astype(np.float32)),
  )
  return MotionClip(fps, robot, parked_objects(objects, palm_pos, T), {"synthetic": True, "finger_goals": len(sequence)})


def build_hand_library(source, out: Path, seed: int = 0, speeds: tuple[float, ...] = (0.8, 1.0, 1.25),
                       synthetic: int = 40, synthetic_s: tuple[float, float] = (6.0, 10.0), hand: HandSpec = WUJI,
                       fingers: str = "recorded", objects: bool = False) -> dict:
  """Write `hand`'s library clips into `out` (hand_<k>.npz) and `library.json`; returns that summary.
  `fingers` and `objects` as in `demonstration_hand_clips`; with `objects`, synthetic clips park the
  demonstrations' objects out of reach."""
  if synthetic < 0 or not speeds or min(speeds) <= 0:
    raise ValueError(f"synthetic={synthetic} must be >= 0 and speeds {speeds} positive")
  scene = _robot_scene(hand)
  limits = _finger_limits(scene.mj_model, hand)
  clips = demonstration_hand_clips(source, speeds, scene, hand, fingers, objects)
  names = sorted(clips[0].objects) if clips else []
  rng = np.random.default_rng(seed)
  for _ in range(synthetic):
    donor = clips[rng.integers(len(clips))]
    frame = rng.integers(donor.num_frames)
    clips.append(synthetic_hand_clip(rng, donor.robot.root.pos[frame].astype(float),
                                     donor.robot.root.quat[frame].astype(float), limits, rng.uniform(*synthetic_s),
                                     hand=hand, objects=names))
  out.mkdir(parents=True, exist_ok=True)
  for k, clip in enumerate(clips):
    save_clip(clip, out / f"hand_{k:03d}.npz")
  summary = {
    "hand": hand.name, "clips": len(clips), "from_demonstrations": len(clips) - synthetic, "synthetic": synthetic,
    "seconds": round(sum(c.duration_s for c in clips), 2), "speeds": list(speeds), "seed": seed, "fingers": fingers,
    "objects": names,
  }
  (out / "library.json").write_text(json.dumps(summary, indent=2))
  return summary
