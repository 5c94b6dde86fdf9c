"""WalkPickTurn demonstrations: walk up to the table, pick the cube with a top pinch, turn 180 degrees.

The operator's state machine, per world:

    stand     0.5 s still
    walk      toward the stop point (the pelvis `standoff` behind the cube and `side_offset` to its left), the
              speed ramping up over 1 s and down near the stop; the palm rides at its home pose
    settle    the walking command is zero until the pelvis is still (0.5 s at least)
    reach     the palm target moves (bounded speed) to `pregrasp_height` above the grasp pose: palm
              facing down, fingers forward, pre-shaped (thumb open, fingers bent at the knuckles)
    descend   down to the grasp pose: the palm centre `grasp_offset` behind and above the cube's
              centre, so the fingertips come down in front of it and the thumb behind it. The target
              is corrected by the palm's measured error while the robot stands (closed loop)
    close     the thumb and fingers close over `close_time` (a pinch: thumb on the back face,
              fingers on the front face); lift once a fingertip presses (> 1 N) after settling
    lift      the palm rises `lift_height` in place over `lift_time`, then is drawn `carry_retract`
              in toward the body over `ride_time`, riding with the pelvis from then on
    turn      the yaw-rate command turns the robot toward the target heading (yaw pi, away from the
              table), holding the cube; success (tab:task_success) = nearest fingertip within 8 cm
              and one pressing, cube lifted > 0.10 m, heading error < 0.4 rad; the turn goes on to
              within `final_heading` and the clip ends `tail_s` after that
Fails: the cube falls off the table or out of the hand, no contact after closing, or the robot falls.
Randomized per attempt: the robot's start, the cube's place and yaw (a multiple of 90 degrees off
by up to 10 degrees: the pinch wants faces square to the hand), walking speed, the turn rate and the
closing time.

How the grasp was found: the floating WUJI hand over the cube on the table (plain MuJoCo, the task's
physics settings) lifted it 11-12 cm of a 15 cm lift with the palm centre 7.5-8.5 cm behind and 4.5
cm above the cube's centre, within about -1..+0.5 cm sideways (tests/test_pinch_grasp.py); WalkGrab's
side grasp did not fit, and the power grasp, which lifts it there too, dropped it on the robot in all
8 attempts of seed 1 where the pinch succeeded in 2. On the robot 5 of 20
attempts succeed (seed 0); most failures drop the cube in the lift, where a hand landing off-centre
sideways squeezes it out (docs/demonstrations.md).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from coordex.motion.demo_cfg import DemoCfg
from coordex.motion.operator import OperatorOutput
from coordex.motion.recorder import DemoSettings
from coordex_tasks.demos.common import (
  PalmOperator,
  from_frame,
  quat_mul,
  recording_env_cfg,
  right_arm_ik,
  rotate,
  to_frame,
  yaw_of,
  yaw_quat,
)
from coordex_tasks.objects import CUBE_SIZE, PICK_TABLE_HEIGHT
from coordex_tasks.robots import WUJI_JOINT_NAMES, g1_wuji_entity
from coordex_tasks.scenes import WalkPickTurnLayout, walkpickturn_scene

STAND, WALK, SETTLE, REACH, DESCEND, CLOSE, LIFT, TURN, DONE, FAILED = range(10)
PHASES = ("stand", "walk", "settle", "reach", "descend", "close", "lift", "turn", "done", "failed")

SUCCESS_LIFT = 0.10
GRASP_TIP_DISTANCE = 0.08
CONTACT_FORCE = 1.0
HEADING_TOLERANCE = 0.4
TARGET_HEADING = math.pi

PALM_DOWN_QUAT = np.array([math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0])
"""Palm normal (+x palm) straight down, fingers (+z palm) along +x, thumb (+y palm) along +y."""
PRESHAPE = {"thumb": (0.05, 0.0, 0.0, 0.0), "fingers": (0.5, 0.0, 0.2, 0.2)}
"""Joints 1-4 of the thumb and of each other finger before the pinch: thumb open, fingers bent at the
knuckles so their tips point down ahead of the cube."""
PINCH = {"thumb": (1.6, 0.5, 1.3, 1.3), "fingers": (1.4, 0.0, 1.0, 0.9)}
"""The closed pinch's targets (past the contact, so the servos press)."""


def _finger_pose(pose: dict[str, tuple[float, ...]]) -> np.ndarray:
  """(20,) WUJI targets in WUJI_JOINT_NAMES order (finger 1, the thumb, first)."""
  return np.array([*pose["thumb"], *pose["fingers"] * (len(WUJI_JOINT_NAMES) // 4 - 1)], float)


@dataclasses.dataclass
class WalkPickTurnOperatorCfg:
  start_x: tuple[float, float] = (0.55, 0.7)
  """Robot start x [m]: 0.8-1.0 m of walking to the stop point (the whole clip has to fit in 15 s)."""
  start_y: tuple[float, float] = (-0.05, 0.05)
  start_yaw: tuple[float, float] = (-0.1, 0.1)
  cube_dx: tuple[float, float] = (-0.03, 0.03)
  cube_dy: tuple[float, float] = (-0.03, 0.03)
  cube_yaw_deg: tuple[float, float] = (-10.0, 10.0)
  walk_speed: tuple[float, float] = (0.4, 0.5)
  turn_rate: tuple[float, float] = (0.8, 1.0)
  close_time: tuple[float, float] = (0.3, 0.45)
  standoff: float = 0.27
  """Pelvis x behind the cube's centre where the robot stops [m]."""
  side_offset: float = 0.16
  """Pelvis y left of the cube's centre [m]: the right hand works in front of the right shoulder."""
  grasp_offset: tuple[float, float, float] = (-0.080, -0.002, 0.045)
  """Palm centre (palm site) relative to the cube's centre in the hand's heading frame [m]."""
  pregrasp_height: float = 0.10
  """The hand comes down on the cube from this far above the grasp pose (it rises there first)."""
  descend_speed: float = 0.1
  lift_height: float = 0.15
  lift_time: float = 1.2
  ride_time: float = 0.5
  """Time to draw the lifted cube `carry_retract` in toward the body before the turn [s]."""
  carry_retract: float = 0.08
  palm_speed: float = 0.6
  palm_turn_rate: float = 2.5
  correction_gain: float = 0.5
  """Share of the palm's measured position error added to its target each step while descending."""
  max_correction: float = 0.04
  """Largest correction of the palm target per axis [m]."""
  final_heading: float = 0.15
  tail_s: float = 1.0


class WalkPickTurnOperator(PalmOperator):
  cfg = WalkPickTurnOperatorCfg()
  phases = PHASES

  def __init__(self, env, seed: int):
    super().__init__(env, seed)
    n = self.num_worlds
    self.home_rel = [None] * n
    self.hold_rel = [None] * n
    self.grasp = [None] * n
    self.correction = np.zeros((n, 3))
    self.hand_yaw = np.zeros(n)
    self.preshape_step = np.full(n, -1)
    self.preshape = _finger_pose(PRESHAPE)
    self.pinch = _finger_pose(PINCH)
    self.cube_start = np.zeros((n, 3))
    self.site_offset = self._palm_site_offset()
    self.landing: list[dict[str, list[float]]] = [{} for _ in range(n)]
    """Per world, in the report: the palm site's offset from its grasp pose relative to the cube (hand heading
    frame, cm), the palm's tilt from its grasp orientation (degrees) and how far the cube has moved (cm),
    when the fingers start to close and when the lift starts; and the palm's drift while closing."""

  def _palm_site_offset(self) -> np.ndarray:
    """The palm site's position in the palm body's frame."""
    mjm = self.env.scene.mj_model
    return np.array(mjm.site_pos[mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_SITE, "robot/right_palm")], float)

  def _draw(self, rng: np.random.Generator) -> dict[str, float]:
    c = self.cfg
    u = lambda r: float(rng.uniform(*r))  # noqa: E731
    return {
      "start_x": u(c.start_x), "start_y": u(c.start_y), "start_yaw": u(c.start_yaw), "cube_dx": u(c.cube_dx),
      "cube_dy": u(c.cube_dy), "cube_yaw": math.radians(u(c.cube_yaw_deg) + 90.0 * int(rng.integers(4))),
      "walk_speed": u(c.walk_speed), "turn_rate": u(c.turn_rate), "close_time": u(c.close_time),
    }

  def meta(self, world: int) -> dict:
    return {"operator": dict(self.params[world]), "landing": self.landing[world]}

  def _note_landing(self, w: int, key: str, palm_site: np.ndarray, cube: np.ndarray, hand_yaw: float,
                    palm_quat: np.ndarray) -> None:
    rel = rotate(yaw_quat(-hand_yaw), palm_site - cube) - np.array(self.cfg.grasp_offset)
    self.landing[w][key] = [round(float(v) * 100, 2) for v in rel]
    tilt = np.zeros(3)
    mujoco.mju_subQuat(tilt, palm_quat, self.grasp[w][1])  # palm = target * exp(tilt), in the palm frame
    self.landing[w][key + "_tilt_deg"] = [round(math.degrees(float(v)), 1) for v in tilt]
    self.landing[w][key + "_cube_moved"] = round(float(np.linalg.norm(cube[:2] - self.cube_start[w, :2])) * 100, 2)

  def place(self) -> None:
    layout = WalkPickTurnLayout()
    robot_pos, _ = self.read.root("robot")
    for w, p in enumerate(self.params):
      self.read.set_root("robot", w, (layout.robot_xy[0] + p["start_x"], layout.robot_xy[1] + p["start_y"],
                                      robot_pos[w, 2]), yaw_quat(p["start_yaw"]))
      cube = (layout.cube_xy[0] + p["cube_dx"], layout.cube_xy[1] + p["cube_dy"], PICK_TABLE_HEIGHT + CUBE_SIZE / 2 + 0.001)
      self.read.set_root("cube", w, cube, yaw_quat(p["cube_yaw"]))
      self.cube_start[w] = cube

  def _palm_body_target(self, site_pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
    return site_pos - rotate(quat, self.site_offset)

  def step(self, t: int) -> OperatorOutput:
    c = self.cfg
    n = self.num_worlds
    root_pos, root_quat = self.read.root("robot")
    yaw = yaw_of(root_quat)
    cube, cube_quat = self.read.root("cube")
    cube_yaw = yaw_of(cube_quat)
    palm_pos, palm_quat = self.read.palm()
    forces = self.read.tip_forces()
    tips = self.read.tips()
    vel = np.zeros((n, 3))
    time_s = t * self.dt
    ent = self.env.scene["robot"]
    root_vel = self.env.sim.qvel[:, ent.root_dof_adr : ent.root_dof_adr + 6].cpu().numpy()
    for w in range(n):
      p = self.params[w]
      palm_site = palm_pos[w] + rotate(palm_quat[w], self.site_offset)
      if self.home_rel[w] is None:
        self.home_rel[w] = to_frame(palm_pos[w], palm_quat[w], root_pos[w], yaw[w])
        self.palm_target[w], self.palm_target_quat[w] = palm_pos[w], palm_quat[w]
      phase = self.phase[w]
      in_phase = (t - self.phase_start[w]) * self.dt
      goal_pos, goal_quat = from_frame(*self.home_rel[w], root_pos[w], yaw[w])
      cmd = np.zeros(3)
      stop = cube[w, :2] + np.array([-c.standoff, c.side_offset])
      pressing = (forces[w] > CONTACT_FORCE).any()
      grasped = np.linalg.norm(tips[w] - cube[w], axis=1).min() < GRASP_TIP_DISTANCE and pressing
      lift = cube[w, 2] - self.cube_start[w, 2]
      heading_error = abs(math.remainder(yaw[w] - TARGET_HEADING, 2 * math.pi))
      if phase == STAND:
        if time_s >= 0.5:
          self.enter(w, WALK, t)
      elif phase == WALK:
        to_stop = stop - root_pos[w, :2]
        ahead = float(to_stop[0])
        speed = p["walk_speed"] * min(1.0, (time_s - 0.5) / 1.0)
        speed = min(speed, max(0.2, 0.8 * ahead))  # slow down over the last half metre
        cmd = np.array([speed if ahead > 0.02 else 0.0, float(np.clip(1.0 * to_stop[1], -0.15, 0.15)),
                        float(np.clip(-1.5 * yaw[w], -0.5, 0.5))])
        if ahead <= 0.02:
          self.enter(w, SETTLE, t)
      elif phase == SETTLE:
        cmd = np.array([0.0, 0.0, float(np.clip(-1.5 * yaw[w], -0.3, 0.3))])
        still = np.linalg.norm(root_vel[w, :2]) < 0.05 and abs(root_vel[w, 5]) < 0.1
        if in_phase >= 0.5 and still:
          self.enter(w, REACH, t)
        elif in_phase > 3.0:
          self.fail(w, t, "robot did not come to rest")
      if phase in (REACH, DESCEND, CLOSE):
        if cube[w, 2] < PICK_TABLE_HEIGHT:
          self.fail(w, t, f"cube fell off the table in {PHASES[phase]}")
      if phase == REACH:
        # Square to the cube: the hand's heading is the cube face direction nearest the robot's.
        hand_yaw = yaw[w] + math.remainder(cube_yaw[w] - yaw[w], math.pi / 2)
        grasp_site = cube[w] + rotate(yaw_quat(hand_yaw), np.array(c.grasp_offset))
        hand_quat = quat_mul(yaw_quat(hand_yaw), PALM_DOWN_QUAT)
        goal_quat = hand_quat
        goal_pos = self._palm_body_target(grasp_site + np.array([0.0, 0.0, c.pregrasp_height]), hand_quat)
        if self.palm_target[w, 2] < goal_pos[2] - 0.02:  # rise first, then go over: never sweep the table
          goal_pos = np.array([*self.palm_target[w, :2], goal_pos[2]])
        if self.preshape_step[w] < 0 and np.linalg.norm(palm_pos[w] - goal_pos) < 0.03:
          self.preshape_step[w] = t  # over the cube: pre-shape the fingers (they point down from here on)
        k = 0.0 if self.preshape_step[w] < 0 else min(1.0, (t - self.preshape_step[w]) * self.dt / 0.4)
        self.fingers[w] = self.read.finger_open + k * (self.preshape - self.read.finger_open)
        if np.linalg.norm(palm_pos[w] - goal_pos) < 0.015 and k >= 1.0:
          self.grasp[w] = (self._palm_body_target(grasp_site, hand_quat), hand_quat)
          self.hand_yaw[w] = hand_yaw
          self.correction[w] = 0.0
          self.enter(w, DESCEND, t)
        elif in_phase > 3.0:
          self.fail(w, t, f"pre-grasp not reached ({np.linalg.norm(palm_pos[w] - goal_pos):.3f} m away)")
      if phase in (DESCEND, CLOSE):
        grasp_pos, goal_quat = self.grasp[w]
        # Closed loop while the robot stands and descends: once the target has arrived, add part of the
        # palm's measured error to it (the servos sag and the IK is not exact). Feeding back the palm's
        # drift and tilt while closing as well did not help (docs/demonstrations.md).
        if phase == DESCEND and np.linalg.norm(self.palm_target[w] - (grasp_pos + self.correction[w])) < 0.005:
          step = c.correction_gain * (grasp_pos - palm_pos[w])
          self.correction[w] = np.clip(self.correction[w] + step, -c.max_correction, c.max_correction)
        goal_pos = grasp_pos + self.correction[w]
      if phase == DESCEND:
        err = np.linalg.norm(palm_pos[w] - grasp_pos)
        if (err < 0.004 and in_phase > 0.6) or in_phase > 2.0:
          self._note_landing(w, "close", palm_site, cube[w], self.hand_yaw[w], palm_quat[w])
          self.enter(w, CLOSE, t)
      elif phase == CLOSE:
        k = min(1.0, in_phase / p["close_time"])
        self.fingers[w] = self.preshape + k * (self.pinch - self.preshape)
        if k >= 1.0 and in_phase >= p["close_time"] + 0.2 and pressing:
          self.hold_rel[w] = to_frame(self.palm_target[w], self.palm_target_quat[w], root_pos[w], yaw[w])
          self._note_landing(w, "lift", palm_site, cube[w], self.hand_yaw[w], palm_quat[w])
          drift = rotate(yaw_quat(-self.hand_yaw[w]), palm_pos[w] - self.grasp[w][0])
          self.landing[w]["lift_palm_drift"] = [round(float(v) * 100, 2) for v in drift]
          self.enter(w, LIFT, t)
        elif in_phase > p["close_time"] + 0.6:
          self.fail(w, t, f"no contact after closing (tip forces {np.round(forces[w], 1).tolist()} N)")
      elif phase in (LIFT, TURN):
        rel_pos, rel_quat = self.hold_rel[w]
        s_up = min(1.0, in_phase / c.lift_time) if phase == LIFT else 1.0
        s_in = min(1.0, max(0.0, in_phase - c.lift_time) / c.ride_time) if phase == LIFT else 1.0
        # Up where it was picked, then drawn in toward the body: a shorter lever swings less in the turn.
        offset = np.array([-s_in * c.carry_retract, 0.0, s_up * c.lift_height])
        goal_pos, goal_quat = from_frame(rel_pos + offset, rel_quat, root_pos[w], yaw[w])
        if phase == LIFT:
          if in_phase >= c.lift_time + c.ride_time:
            self.enter(w, TURN, t)
        else:
          cmd = np.array([0.0, 0.0, p["turn_rate"] if heading_error > c.final_heading else 0.0])
        near = np.linalg.norm(tips[w] - cube[w], axis=1).min() < GRASP_TIP_DISTANCE
        if cube[w, 2] < PICK_TABLE_HEIGHT - 0.05 or (in_phase > c.lift_time and (not near or lift < 0.05)):
          self.fail(w, t, f"cube dropped in {PHASES[phase]}")
        elif phase == TURN and grasped and lift > SUCCESS_LIFT and heading_error < HEADING_TOLERANCE:
          if not self.success[w]:
            self.success[w] = True
            self.success_step[w] = t
          if heading_error <= c.final_heading and (t - self.success_step[w]) * self.dt >= c.tail_s:
            self.end_step[w] = t
            self.enter(w, DONE, t)
        elif self.success[w]:
          self.success[w] = False
          self.fail(w, t, "lost the cube after success")
      if self.phase[w] in (DONE, FAILED):
        self.finished[w] = True
        cmd = np.zeros(3)
      palm_speed = c.descend_speed if self.phase[w] in (DESCEND, CLOSE) else c.palm_speed
      self.move_palm(w, goal_pos, goal_quat, palm_speed)
      vel[w] = cmd
    return self.output(vel)


@dataclasses.dataclass
class WalkPickTurnDemoCfg(DemoCfg, demo="WalkPickTurn"):
  """Walk to the table, pick the cube up with a top pinch, turn 180 degrees holding it."""

  def env_cfg(self, num_envs: int):
    scene = walkpickturn_scene(g1_wuji_entity(), num_envs)
    return recording_env_cfg(scene, "cube/body", num_envs, episode_length_s=20.0)

  def settings(self) -> DemoSettings:
    return DemoSettings(operator=WalkPickTurnOperator, ik=right_arm_ik(), objects=("cube",))
