"""Joint trajectories of a rollout, for replay on hardware through joint-position control (paper App.
Real-World Demos): per control step the PD targets sent to the robot's position actuators and the
joint positions measured after the step, with the joint names, gains and default pose.

    coordex-play checkpoint=assets/policies/g1_velocity steps=300 export=traj.npz    (or traj.csv)

Joints are the robot's actuated hinges in model order; for the G1 that is the Unitree SDK's motor
order (left leg, right leg, waist, left arm, right arm), then the hand's joints. `.npz` holds every
field; `.csv` holds one row per step (time, target/<joint>..., measured/<joint>...) after `#` header
lines with the control period, gains and default pose as JSON.

`replay_open_loop` checks an export in native MuJoCo (`mujoco.mj_step` on the CPU): it starts from
the recorded state and sends the recorded targets open loop, so the exported names, order, gains and
timing are those the simulation ran.
"""

from __future__ import annotations

import copy
import csv
import json
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import torch

_META = ("joint_names", "control_dt", "substeps", "kp", "kd", "default_joint_pos")


@dataclass
class JointTrajectory:
  joint_names: list[str]
  control_dt: float
  """Seconds between rows (the policy's control period)."""
  substeps: int
  """Physics steps per control step."""
  kp: np.ndarray
  """(J,) nominal position gain of each joint's actuator [N m / rad] (what the hardware is given; a
  randomized simulation ran with its world's own, which `native_model` reproduces)."""
  kd: np.ndarray
  """(J,) nominal damping gain [N m s / rad]."""
  default_joint_pos: np.ndarray
  """(J,) the default pose the policy's targets are offsets from [rad]."""
  time: np.ndarray
  """(T,) seconds since the first row's target was sent."""
  target: np.ndarray
  """(T, J) joint-position targets sent at each step [rad], inside the actuators' control ranges."""
  measured: np.ndarray
  """(T, J) joint positions after that step's physics [rad]."""
  initial_qpos: np.ndarray | None = None
  """The simulation's full qpos and qvel before the first step (npz only: what a replay starts from)."""
  initial_qvel: np.ndarray | None = None

  def __post_init__(self) -> None:
    t, j = self.target.shape
    if self.measured.shape != (t, j) or self.time.shape != (t,) or len(self.joint_names) != j:
      raise ValueError(f"trajectory fields disagree: {len(self.joint_names)} names, target {self.target.shape}, "
                       f"measured {self.measured.shape}, time {self.time.shape}")


def actuated_joints(env, entity: str = "robot") -> tuple[list[int], list[str], torch.Tensor]:
  """(joint positions in the entity, names, actuator ids) of the entity's actuated joints, model order."""
  ent = env.scene[entity]
  driven = sorted(int(j) for j in ent.actuator_joint_index.tolist() if int(j) >= 0)
  return driven, [ent.joint_names[j] for j in driven], ent.joint_actuators(driven)


def record_trajectory(env, policy, vec_env, steps: int, world: int = 0, entity: str = "robot") -> JointTrajectory:
  """Step the policy `steps` times and record world `world`'s targets and joint positions."""
  joints, names, actuators = actuated_joints(env, entity)
  ent = env.scene[entity]
  qpos_cols = ent.joint_qpos_adr[joints]
  mjm = env.scene.mj_model
  acts = actuators.cpu().numpy()
  kp = mjm.actuator_gainprm[acts, 0].astype(np.float64)
  kd = -mjm.actuator_biasprm[acts, 2].astype(np.float64)
  # MuJoCo clamps a limited actuator's control to its range: export what the actuator acted on.
  limited = mjm.actuator_ctrllimited[acts].astype(bool)
  low = np.where(limited, mjm.actuator_ctrlrange[acts, 0], -np.inf)
  high = np.where(limited, mjm.actuator_ctrlrange[acts, 1], np.inf)
  default = ent.default_joint_pos[world, joints].cpu().numpy().astype(np.float64)
  initial_qpos = env.sim.qpos[world].cpu().numpy().astype(np.float64)
  initial_qvel = env.sim.qvel[world].cpu().numpy().astype(np.float64)
  targets, measured = [], []
  obs = vec_env.get_observations()
  with torch.inference_mode():
    for _ in range(steps):
      obs, _, dones, _ = vec_env.step(policy(obs))
      if bool(dones[world]):
        break  # the world was reset: what follows is another episode
      targets.append(np.clip(env.sim.ctrl[world, actuators].cpu().numpy(), low, high))
      measured.append(env.sim.qpos[world, qpos_cols].cpu().numpy())
  if not targets:
    raise RuntimeError(f"world {world}'s episode ended on the first step; nothing to export")
  n = len(targets)
  return JointTrajectory(names, env.step_dt, env.cfg.decimation, kp, kd, default,
                         np.arange(n) * env.step_dt, np.asarray(targets, np.float64), np.asarray(measured, np.float64),
                         initial_qpos, initial_qvel)


def save_trajectory(traj: JointTrajectory, path: str | Path) -> Path:
  path = Path(path)
  meta = {"joint_names": traj.joint_names, "control_dt": traj.control_dt, "substeps": traj.substeps,
          "kp": traj.kp.tolist(), "kd": traj.kd.tolist(), "default_joint_pos": traj.default_joint_pos.tolist()}
  if path.suffix == ".npz":
    arrays = {"time": traj.time, "target": traj.target, "measured": traj.measured, "meta": json.dumps(meta)}
    if traj.initial_qpos is not None:
      arrays.update(initial_qpos=traj.initial_qpos, initial_qvel=traj.initial_qvel)
    np.savez_compressed(path, **arrays)
  elif path.suffix == ".csv":
    with open(path, "w", newline="") as f:
      for key in _META:
        f.write(f"# {key}: {json.dumps(meta[key])}\n")
      writer = csv.writer(f)
      writer.writerow(["time", *(f"target/{n}" for n in traj.joint_names), *(f"measured/{n}" for n in traj.joint_names)])
      for t, a, q in zip(traj.time, traj.target, traj.measured):
        writer.writerow([repr(float(t)), *(repr(float(v)) for v in a), *(repr(float(v)) for v in q)])
  else:
    raise ValueError(f"export={path}: give a .npz or .csv file")
  return path


def load_trajectory(path: str | Path) -> JointTrajectory:
  path = Path(path)
  if path.suffix == ".npz":
    with np.load(path) as data:
      meta = json.loads(str(data["meta"]))
      extra = {k: data[k] for k in ("initial_qpos", "initial_qvel") if k in data}
      arrays = {k: data[k] for k in ("time", "target", "measured")}
  elif path.suffix == ".csv":
    meta, rows = {}, []
    with open(path) as f:
      for line in f:
        if line.startswith("# "):
          key, _, value = line[2:].partition(": ")
          meta[key] = json.loads(value)
          continue
        rows.append(line)
    table = list(csv.reader(rows))
    values = np.asarray(table[1:], dtype=np.float64)
    j = len(meta["joint_names"])
    arrays = {"time": values[:, 0], "target": values[:, 1 : 1 + j], "measured": values[:, 1 + j :]}
    extra = {}
  else:
    raise ValueError(f"{path}: a trajectory is a .npz or .csv file")
  return JointTrajectory(meta["joint_names"], meta["control_dt"], meta["substeps"], np.asarray(meta["kp"]),
                         np.asarray(meta["kd"]), np.asarray(meta["default_joint_pos"]), **arrays, **extra)


def native_model(env, world: int = 0) -> mujoco.MjModel:
  """A copy of the env's compiled model with world `world`'s randomized fields (friction, masses, gains)."""
  mjm = copy.deepcopy(env.scene.mj_model)
  for name in env.sim.per_world_fields:
    getattr(mjm, name)[...] = env.sim.model_field(name)[world].cpu().numpy().reshape(getattr(mjm, name).shape)
  return mjm


REPLAY_SOLVER_ITERATIONS = 100
"""Newton iterations of the native replay's constraint solver (line search as many). At the grasp physics'
20, native MuJoCo departed from the MuJoCo-Warp recording by 0.03 rad within one step in the first second
(G1WujiVelocity); with 50 or more it stays within 1e-5 rad for 1 s and 1.1e-4 rad for 2 s."""


def replay_open_loop(traj: JointTrajectory, mjm: mujoco.MjModel,
                     solver_iterations: int | None = REPLAY_SOLVER_ITERATIONS) -> np.ndarray:
  """(T, J) joint positions when native MuJoCo starts from the recorded state and receives the recorded
  targets open loop, `substeps` physics steps per row. The solver's iteration caps are raised to
  `solver_iterations` on a copy of the model (None: the model's own), so each step's contact problem is
  solved to convergence as in the recording."""
  if traj.initial_qpos is None:
    raise ValueError("this trajectory has no initial state (a .csv export); replay a .npz export")
  if solver_iterations is not None:
    mjm = copy.deepcopy(mjm)
    mjm.opt.iterations = max(mjm.opt.iterations, solver_iterations)
    mjm.opt.ls_iterations = max(mjm.opt.ls_iterations, solver_iterations)
  data = mujoco.MjData(mjm)
  data.qpos[:], data.qvel[:] = traj.initial_qpos, traj.initial_qvel
  names = traj.joint_names
  act = []
  for name in names:
    a = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_ACTUATOR, f"robot/{name}")
    if a < 0:
      raise ValueError(f"the model has no actuator robot/{name}")
    act.append(a)
  qadr = [mjm.jnt_qposadr[mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_JOINT, f"robot/{n}")] for n in names]
  out = np.zeros_like(traj.measured)
  mujoco.mj_forward(mjm, data)
  for k, target in enumerate(traj.target):
    data.ctrl[act] = target
    for _ in range(traj.substeps):
      mujoco.mj_step(mjm, data)
    out[k] = data.qpos[qadr]
  return out
