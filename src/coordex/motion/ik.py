"""Arm inverse kinematics for a scripted operator, with mink (one configuration per world).

Only the chosen joints (the right arm) move; the floating base, legs, waist, other arm, fingers and
objects are frozen at the world's measured state. The arm starts each solve from its previous
solution, not from the measured arm, so the commanded targets form a smooth trajectory that the PD
servos follow. Joint ranges and a joint-speed limit hold exactly (mink's QP limits).

mink solves one configuration at a time on the CPU: about 0.3 ms per iteration for the 7-DoF arm, so
a few dozen worlds cost a few milliseconds per control step. mink (and its QP solver) is imported
when an ArmIk is made, so importing the tasks does not need it (the training machines record nothing).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass
class ArmIkCfg:
  frame: str = "robot/right_palm_link"
  """Body whose pose is commanded (the palm link of the hand)."""
  joints: tuple[str, ...] = ()
  """Full model names of the joints the solver may move."""
  position_cost: float = 1.0
  orientation_cost: float = 0.3
  """Lower than the position cost: where both cannot hold, the palm keeps its place and gives up some angle."""
  posture_cost: float = 1e-2
  """Pull toward the home arm pose, resolving the arm's redundancy (higher values pull the palm off its target)."""
  max_joint_speed: float = 4.0
  """[rad/s] bound of each moving joint's speed."""
  iterations: int = 2
  """Solver iterations per control step."""
  damping: float = 1e-3


class ArmIk:
  """Batched-by-loop IK: `solve(qpos, pos, quat)` turns palm targets into joint targets, per world."""

  def __init__(self, model: mujoco.MjModel, cfg: ArmIkCfg, num_worlds: int, dt: float):
    self.model, self.cfg, self.dt = model, cfg, dt
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in cfg.joints]
    missing = [n for n, j in zip(cfg.joints, ids) if j < 0]
    if missing:
      raise ValueError(f"IK joints {missing} are not in the model")
    self._joint_ids = np.array(ids)
    self.qpos_adr = np.array([model.jnt_qposadr[j] for j in ids])
    self.dof_adr = np.array([model.jnt_dofadr[j] for j in ids])
    moving = {int(d) for d in self.dof_adr}
    frozen = [d for d in range(model.nv) if d not in moving]
    import mink

    self._mink = mink
    self._configs = [mink.Configuration(model) for _ in range(num_worlds)]
    self._frame = mink.FrameTask(cfg.frame, "body", position_cost=cfg.position_cost,
                                 orientation_cost=cfg.orientation_cost, lm_damping=1.0)
    self._posture = mink.PostureTask(model, cost=cfg.posture_cost)
    self._freeze = mink.DofFreezingTask(model, dof_indices=frozen)
    self._limits = [
      mink.ConfigurationLimit(model),
      mink.VelocityLimit(model, {name: cfg.max_joint_speed for name in cfg.joints}),
    ]
    # The QP's joint-range rows cover every joint: a frozen joint measured a hair past its range (a
    # servo pushed against its stop) would make it infeasible, so frozen joints are read clamped into
    # their range (limited hinges and slides).
    scalar = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    limited = [j for j in range(model.njnt) if model.jnt_limited[j] and j not in ids and int(model.jnt_type[j]) in scalar]
    self._clamp_adr = np.array([model.jnt_qposadr[j] for j in limited], int)
    margin = 1e-4
    self._clamp_low = np.array([model.jnt_range[j, 0] + margin for j in limited])
    self._clamp_high = np.array([model.jnt_range[j, 1] - margin for j in limited])
    self._solution = np.zeros((num_worlds, len(ids)))
    self._home = np.zeros((num_worlds, model.nq))

  def reset(self, world: int, qpos: np.ndarray) -> None:
    """Start world's arm from its measured pose; that pose is also the posture the solver leans to."""
    low, high = self.model.jnt_range[self._joint_ids].T
    self._solution[world] = np.clip(qpos[self.qpos_adr], low + 1e-4, high - 1e-4)
    self._home[world] = qpos

  def solve(self, world: int, qpos: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """Joint targets (of cfg.joints) that bring the frame toward (pos, quat wxyz) from the measured qpos."""
    config = self._configs[world]
    q = qpos.astype(np.float64).copy()
    q[self._clamp_adr] = np.clip(q[self._clamp_adr], self._clamp_low, self._clamp_high)
    q[self.qpos_adr] = self._solution[world]
    config.update(q)
    mink = self._mink
    self._frame.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(np.asarray(quat, float)), np.asarray(pos, float)))
    home = q.copy()
    home[self.qpos_adr] = self._home[world][self.qpos_adr]
    self._posture.set_target(home)
    for _ in range(self.cfg.iterations):
      velocity = mink.solve_ik(config, [self._frame, self._posture], self.dt / self.cfg.iterations, "daqp",
                               damping=self.cfg.damping, limits=self._limits, constraints=[self._freeze])
      config.integrate_inplace(velocity, self.dt / self.cfg.iterations)
    self._solution[world] = config.q[self.qpos_adr]
    return self._solution[world].copy()

  def gravity_torque(self, world: int) -> np.ndarray:
    """Joint torques that hold the last solution against gravity (for the IK joints), from the solver's state."""
    data = self._configs[world].data
    data.qvel[:] = 0.0
    mujoco.mj_comPos(self.model, data)
    torque = np.zeros(self.model.nv)
    mujoco.mj_rne(self.model, data, 0, torque)
    return torque[self.dof_adr]

  def frame_pose(self, world: int) -> tuple[np.ndarray, np.ndarray]:
    """Where the solution puts the frame (position, wxyz quaternion)."""
    pose = self._configs[world].get_transform_frame_to_world(self.cfg.frame, "body")
    return pose.translation(), pose.rotation().wxyz
