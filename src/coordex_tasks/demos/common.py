"""What the three tasks' operators share: the recording env, grasp poses, world reads and smoothing.

The recording env is the leg controller's task (G1WujiVelocity) in a task scene: the policy walks
on the operator's base-velocity command while the arms and fingers follow the operator's targets
(the commands are external). Randomization of masses and gains and the pushes are off: the
demonstrations show the nominal robot; the operator randomizes the layout itself.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import Any

import mujoco
import numpy as np

from coordex.motion.ik import ArmIkCfg
from coordex.motion.operator import Operator, OperatorOutput
from coordex.scene import SceneCfg
from coordex.scene.names import resolve_values
from coordex_tasks.robots import G1_RIGHT_ARM_JOINTS, WUJI, HandSpec
from coordex_tasks.velocity.g1_wuji_env_cfg import G1WujiVelocityCfg


def recording_env_cfg(scene: SceneCfg, object_body: str, num_envs: int, episode_length_s: float,
                      hand: HandSpec = WUJI) -> G1WujiVelocityCfg:
  """G1WujiVelocity in `scene` (whose robot carries `hand`), with fingertip sensors against `object_body` and
  external commands. The leg controller reads the body joints only, so it walks the G1 whichever hand it
  carries."""
  cfg = G1WujiVelocityCfg()
  base = cfg.scene
  cfg.scene = dataclasses.replace(
    scene, num_envs=num_envs,
    contact_sensors=(*base.contact_sensors, *scene.contact_sensors, *hand.contact_sensors(object_body)),
  )
  cfg.commands.finger_targets.joint_names = hand.joint_names
  cfg.episode_length_s = episode_length_s
  cfg.commands.base_velocity.external = True
  cfg.commands.arm_targets.external = True
  cfg.commands.finger_targets.external = True
  for name in ("link_mass", "torso_com", "pd_gains", "encoder_offset", "foot_friction", "push_robot", "reset_base",
               "reset_joints"):
    setattr(cfg.events, name, None)
  cfg.sim.per_world_fields = ()
  cfg.cpu_num_envs = num_envs
  return cfg


def right_arm_ik(hand: HandSpec = WUJI) -> ArmIkCfg:
  """IK of the right arm's 7 joints for `hand`'s palm link."""
  return ArmIkCfg(frame=f"robot/{hand.palm_body}", joints=tuple(f"robot/{j}" for j in G1_RIGHT_ARM_JOINTS))


def finger_pose(values: dict[str, float], open_pose: np.ndarray, hand: HandSpec = WUJI) -> np.ndarray:
  """A finger target (`hand`'s joints) from {pattern: value} over the open pose (a later pattern wins)."""
  pose = open_pose.copy()
  for index, value in resolve_values(values, list(hand.joint_names), f"{hand.name} joint").items():
    pose[index] = value
  return pose


class WorldReader:
  """Numpy reads of the worlds' state that operators need, names resolved once, for the robot's `hand`."""

  def __init__(self, env: Any, hand: HandSpec = WUJI):
    self.env = env
    mjm = env.scene.mj_model
    self.robot = env.scene["robot"]
    self.palm_body = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, f"robot/{hand.palm_body}")
    self.tip_sites = [mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_SITE, f"robot/{s}") for s in hand.fingertip_sites]
    missing = [name for name, i in zip(("palm", *hand.fingertip_sites), (self.palm_body, *self.tip_sites)) if i < 0]
    if missing:
      raise ValueError(f"WorldReader: the scene's robot has no {hand.name} {missing}; give the hand it carries")
    self.tip_sensors = [env.scene.sensor(name) for name in hand.tip_sensors]
    self.finger_open = self.robot.nominal_joint_pos[self.robot.joint_columns(hand.joint_names).index].cpu().numpy()

  def root(self, entity: str = "robot") -> tuple[np.ndarray, np.ndarray]:
    ent = self.env.scene[entity]
    q = self.env.sim.qpos[:, ent.root_qpos_adr : ent.root_qpos_adr + 7].cpu().numpy().astype(np.float64)
    return q[:, :3], q[:, 3:]

  def palm(self) -> tuple[np.ndarray, np.ndarray]:
    return (self.env.sim.xpos[:, self.palm_body].cpu().numpy().astype(np.float64),
            self.env.sim.xquat[:, self.palm_body].cpu().numpy().astype(np.float64))

  def tips(self) -> np.ndarray:
    """(N, fingers, 3) fingertip site positions, thumb first."""
    return self.env.sim.site_xpos[:, self.tip_sites].cpu().numpy().astype(np.float64)

  def tip_forces(self) -> np.ndarray:
    """(N, fingers) contact force magnitude of each fingertip link on the object, thumb first."""
    data = self.env.sim.sensordata.cpu().numpy()
    return np.stack([np.linalg.norm(data[:, s.adr + 1 : s.adr + 4], axis=1) for s in self.tip_sensors], axis=1)

  def set_root(self, entity: str, world: int, pos, quat=None) -> None:
    ent = self.env.scene[entity]
    a = ent.root_qpos_adr
    self.env.sim.qpos[world, a : a + 3] = self.env.sim.qpos.new_tensor(np.asarray(pos, float))
    if quat is not None:
      self.env.sim.qpos[world, a + 3 : a + 7] = self.env.sim.qpos.new_tensor(np.asarray(quat, float))


def yaw_of(quat: np.ndarray) -> np.ndarray:
  """Heading of (N, 4) wxyz quaternions [rad]."""
  w, x, y, z = quat.T
  return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def yaw_quat(yaw: float) -> np.ndarray:
  return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
  out = np.zeros(4)
  mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
  return out


def rotate(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
  out = np.zeros(3)
  mujoco.mju_rotVecQuat(out, np.asarray(vec, float), np.asarray(quat, float))
  return out


def to_frame(pos: np.ndarray, quat: np.ndarray, frame_pos: np.ndarray, frame_yaw: float) -> tuple[np.ndarray, np.ndarray]:
  """A world pose expressed in a heading frame (frame_pos, yaw about world z)."""
  inv = yaw_quat(-frame_yaw)
  return rotate(inv, pos - frame_pos), quat_mul(inv, quat)


def from_frame(pos: np.ndarray, quat: np.ndarray, frame_pos: np.ndarray, frame_yaw: float) -> tuple[np.ndarray, np.ndarray]:
  q = yaw_quat(frame_yaw)
  return frame_pos + rotate(q, pos), quat_mul(q, quat)


def step_toward(current: np.ndarray, goal: np.ndarray, max_step: float) -> np.ndarray:
  """Move a point toward a goal by at most max_step (a bounded-speed target)."""
  delta = goal - current
  dist = float(np.linalg.norm(delta))
  return goal.copy() if dist <= max_step else current + delta * (max_step / dist)


def slerp_toward(current: np.ndarray, goal: np.ndarray, max_angle: float) -> np.ndarray:
  """Rotate a quaternion toward a goal by at most max_angle [rad]."""
  if np.dot(current, goal) < 0:
    goal = -goal
  diff = np.zeros(3)
  mujoco.mju_subQuat(diff, goal, current)  # goal = current * exp(diff)
  angle = float(np.linalg.norm(diff))
  if angle <= max_angle:
    return goal / np.linalg.norm(goal)
  out = current.copy()
  mujoco.mju_quatIntegrate(out, diff / angle, max_angle)
  return out / np.linalg.norm(out)


class PalmOperator(Operator):
  """What the task operators share: world reads, one draw of the attempt's randomness per world (`_draw`,
  in the constructor, so a seed gives the same attempts), and the palm and finger targets they move.
  Subclasses set `cfg` (with a `palm_turn_rate`) and `phases`, and `hand` if the robot carries another."""

  cfg: Any
  hand: HandSpec = WUJI

  def __init__(self, env: Any, seed: int):
    super().__init__(env, seed)
    self.read = WorldReader(env, self.hand)
    self.dt = env.step_dt
    n = self.num_worlds
    self.params = [self._draw(rng) for rng in self.rngs]
    self.palm_target = np.zeros((n, 3))
    self.palm_target_quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    self.fingers = np.tile(self.read.finger_open, (n, 1))

  @abc.abstractmethod
  def _draw(self, rng: np.random.Generator) -> dict[str, float]:
    """This world's attempt: start pose, placements, speeds, timings."""

  def move_palm(self, w: int, goal_pos: np.ndarray, goal_quat: np.ndarray, speed: float) -> None:
    """Move world w's palm target toward the goal pose at `speed` [m/s] and the config's turn rate."""
    self.palm_target[w] = step_toward(self.palm_target[w], goal_pos, speed * self.dt)
    self.palm_target_quat[w] = slerp_toward(self.palm_target_quat[w], goal_quat, self.cfg.palm_turn_rate * self.dt)

  def output(self, base_velocity: np.ndarray) -> OperatorOutput:
    return OperatorOutput(base_velocity=base_velocity, palm_pos=self.palm_target.copy(),
                          palm_quat=self.palm_target_quat.copy(), fingers=self.fingers.copy())
