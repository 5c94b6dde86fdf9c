"""G1 model, actuator gains and the G1Velocity task on a few CPU worlds."""

from __future__ import annotations

import math

import mujoco
import pytest
import torch

from coordex.envs import ManagerBasedRlEnv, list_tasks, make_task_cfg
from coordex.scene import Scene, SceneCfg
from coordex_tasks.robots import G1_ARM_JOINTS, G1_HOME_PELVIS_HEIGHT, G1_JOINT_NAMES, g1_entity
from coordex_tasks.robots.g1 import standing_pelvis_height

CPU = torch.device("cpu")
NUM_ENVS = 4


def _expected_gains(rotors, gears, effort, motors_per_joint=1.0):
  """kp, kd, effort and armature written out from the motor facts, independent of g1.py."""
  armature = motors_per_joint * (rotors[0] * (gears[1] * gears[2]) ** 2 + rotors[1] * gears[2] ** 2 + rotors[2])
  omega = 2 * math.pi * 10.0
  return armature * omega**2, 2 * 2.0 * armature * omega, effort * motors_per_joint, armature


MOTOR_CASES = {
  "left_hip_pitch_joint": _expected_gains((0.489e-4, 0.098e-4, 0.533e-4), (1, 4.5, 1 + 48 / 22), 88.0),
  "right_knee_joint": _expected_gains((0.489e-4, 0.109e-4, 0.738e-4), (1, 4.5, 5.0), 139.0),
  "left_elbow_joint": _expected_gains((0.139e-4, 0.017e-4, 0.169e-4), (1, 1 + 46 / 18, 1 + 56 / 16), 25.0),
  "right_wrist_yaw_joint": _expected_gains((0.068e-4, 0.0, 0.0), (1, 5.0, 5.0), 5.0),
  "left_ankle_pitch_joint": _expected_gains((0.139e-4, 0.017e-4, 0.169e-4), (1, 1 + 46 / 18, 1 + 56 / 16), 25.0, 2.0),
  "waist_roll_joint": _expected_gains((0.139e-4, 0.017e-4, 0.169e-4), (1, 1 + 46 / 18, 1 + 56 / 16), 25.0, 2.0),
}


@pytest.fixture(scope="module")
def g1_model() -> mujoco.MjModel:
  return Scene(SceneCfg(entities={"robot": g1_entity()}), CPU).mj_model


def _small_cfg():
  cfg = make_task_cfg("G1Velocity")
  cfg.scene.num_envs = NUM_ENVS
  cfg.device = "cpu"
  return cfg


@pytest.fixture(scope="module")
def env() -> ManagerBasedRlEnv:
  return ManagerBasedRlEnv(_small_cfg())


@pytest.fixture(scope="module")
def quiet_env() -> ManagerBasedRlEnv:
  """Home pose without reset noise or pushes, arms held at home."""
  cfg = _small_cfg()
  cfg.events.reset_joints = None
  cfg.events.push_robot = None
  cfg.commands.arm_targets.external = True
  return ManagerBasedRlEnv(cfg)


def _zero_action(env: ManagerBasedRlEnv) -> torch.Tensor:
  return torch.zeros(env.num_envs, env.action_manager.action_dim)


def test_task_is_registered():
  assert "G1Velocity" in list_tasks()


def test_model_has_29_actuated_joints_in_file_order(g1_model):
  m = g1_model
  assert (m.nq, m.nv, m.nu) == (36, 35, 29)
  hinges = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(1, m.njnt)]
  assert hinges == [f"robot/{n}" for n in G1_JOINT_NAMES]
  targets = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, m.actuator_trnid[a, 0]) for a in range(m.nu)]
  assert targets == hinges


@pytest.mark.parametrize("joint", sorted(MOTOR_CASES))
def test_actuator_gains_follow_motor_formula(g1_model, joint):
  m = g1_model
  kp, kd, effort, armature = MOTOR_CASES[joint]
  a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"robot/{joint}")
  dof = m.jnt_dofadr[m.actuator_trnid[a, 0]]
  assert m.actuator_gainprm[a, 0] == pytest.approx(kp, rel=1e-9)
  assert m.actuator_biasprm[a, 1] == pytest.approx(-kp, rel=1e-9)
  assert m.actuator_biasprm[a, 2] == pytest.approx(-kd, rel=1e-9)
  assert tuple(m.actuator_forcerange[a]) == pytest.approx((-effort, effort))
  assert m.dof_armature[dof] == pytest.approx(armature, rel=1e-9)


def test_home_pelvis_height_puts_feet_on_the_ground():
  assert standing_pelvis_height() == pytest.approx(G1_HOME_PELVIS_HEIGHT, abs=1e-3)


def test_observation_dims(env):
  base = 3 + 3 + 3 + 14 + 29 + 29 + 15  # ang vel, gravity, velocity cmd, arm cmd, joint pos, joint vel, action
  assert env.observation_manager.group_dims == {"actor": base, "critic": base + 3}
  assert env.action_manager.action_dim == 15
  obs, *_ = env.step(_zero_action(env))
  assert obs["actor"].shape == (NUM_ENVS, base) and obs["critic"].shape == (NUM_ENVS, base + 3)


def test_arm_actuators_receive_arm_targets(env):
  robot = env.scene["robot"]
  arm_ctrl = robot.actuator_ids[robot.find_actuators(G1_ARM_JOINTS)[0]]
  command = env.command_manager.terms["arm_targets"]
  for _ in range(5):
    applied = command.command.clone()  # what this step sends; the command moves on after physics
    env.step(_zero_action(env))
    torch.testing.assert_close(env.sim.ctrl[:, arm_ctrl], applied)


def test_external_arm_targets_reach_the_actuators(quiet_env):
  robot = quiet_env.scene["robot"]
  arm_ctrl = robot.actuator_ids[robot.find_actuators(G1_ARM_JOINTS)[0]]
  command = quiet_env.command_manager.terms["arm_targets"]
  target = command.command + 0.1
  command.command.copy_(target)
  quiet_env.step(_zero_action(quiet_env))
  torch.testing.assert_close(quiet_env.sim.ctrl[:, arm_ctrl], target)
  quiet_env.reset()


def test_stands_for_a_second_with_zero_action(quiet_env):
  # The 10 Hz PD gains do not hold the robot passively (ankle stiffness is below m g h), so it
  # tips over after about 1.2 s; for the first second it must stay up on its feet.
  quiet_env.reset()
  feet = [quiet_env.scene.sensor(s).adr for s in ("left_foot_contact", "right_foot_contact")]
  torso = quiet_env.scene.sensor("torso_contact").adr
  for _ in range(60):
    _, _, terminated, _, _ = quiet_env.step(_zero_action(quiet_env))
    assert not terminated.any()
    assert (quiet_env.sim.qpos[:, 2] > 0.6).all()
  assert (quiet_env.sim.sensordata[:, feet] > 0).all()
  assert (quiet_env.sim.sensordata[:, torso] == 0).all()


def test_contact_sensors_count_only_the_ground(env):
  m = env.scene.mj_model
  for name in ("left_foot_contact", "right_foot_contact", "torso_contact"):
    s = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
    assert (m.sensor_reftype[s], m.sensor_refid[s]) == (mujoco.mjtObj.mjOBJ_BODY, 0)


def test_foot_friction_is_randomized_per_world(env):
  robot = env.scene["robot"]
  feet = robot.geom_ids[robot.find_geoms((r"(left|right)_foot\d_collision",))[0]]
  friction = env.sim.model_field("geom_friction")[:, feet, 0]
  assert ((friction >= 0.3) & (friction <= 1.2)).all()
  assert friction[:, 0].unique().numel() == NUM_ENVS


def test_observations_see_the_velocity_a_push_just_set():
  # Base-frame velocity is computed once per state and shared by terms; a push changes the state
  # after rewards were computed, so the observation must be computed from the pushed velocity.
  from coordex.utils.math import quat_apply_inverse

  cfg = _small_cfg()
  cfg.events.push_robot.interval_range_s = (0.0, 0.0)  # push every step
  cfg.events.push_robot.params["velocity_range"] = {"x": (1.0, 1.0)}
  env = ManagerBasedRlEnv(cfg)
  obs, *_ = env.step(_zero_action(env))
  ent = env.scene["robot"]
  quat = env.sim.qpos[:, ent.root_qpos_adr + 3 : ent.root_qpos_adr + 7]
  lin_b = quat_apply_inverse(quat, env.sim.qvel[:, ent.root_dof_adr : ent.root_dof_adr + 3])
  assert torch.allclose(obs["critic"][:, :3], lin_b, atol=1e-6)


def test_skipping_the_forward_after_resets_leaves_observations_unchanged():
  # G1Velocity turns the reset forward off (sim.reset_forward="none") because its observations read only qpos/qvel; this
  # checks that claim: with and without the forward, reset worlds observe the same values.
  observations = []
  for forward in ("full", "none"):
    torch.manual_seed(3)
    cfg = _small_cfg()
    cfg.seed = 3
    cfg.sim.reset_forward = forward
    env = ManagerBasedRlEnv(cfg)
    env.sim.qvel[0, 0] = float("nan")  # world 0 blows up and is reset in the next step
    obs, *_ = env.step(_zero_action(env))
    observations.append(obs)
  for group in ("actor", "critic"):
    assert torch.equal(observations[0][group][0], observations[1][group][0])
