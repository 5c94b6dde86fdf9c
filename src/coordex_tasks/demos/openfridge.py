"""OpenFridge demonstrations: hook the fridge's bar handle, step back pulling the door open, hold it.

The operator's state machine, per world:

    stand     `stand_s` still
    reach     the palm target moves (bounded speed) to the pre-hook pose `slide` to the right of the
              hook pose: palm facing left (+y), thumb up, fingers toward the door (rolled 20 degrees so
              the knuckles line up with the bar) and bent at the knuckles (the hook's pre-shape)
    align     the target is corrected by the palm's measured error there (closed loop while the robot
              stands: the servos sag and the IK is not exact)
    slide     the palm moves left onto the bar, the bent fingers passing between the bar and the door,
              still corrected
    close     the fingers curl round the bar over `close_time`
    pull      a planned door angle runs at `pull_rate` but waits for the door (at most two leads ahead
              of its measured angle) and for the pelvis (within `plan_slack` of its plan); the palm
              target is the handle's place at the measured angle plus `pull_lead` (plus the hook's
              offset; orientation fixed in the world: the bar turns inside the hook); the pelvis
              follows its plan with the plan's velocity fed forward: backward first, out of the
              door's swing, then left, ending at `end_offset` from the palm
    hold      at the final angle (or once the pull stalls past `hold_angle`) the robot stands and the
              palm holds the handle; success (tab:task_success) = door at least 60 degrees open and
              held open (>= 35 degrees with a fingertip pressing) for 30 control steps; the clip
              ends `tail_s` after success
Fails: the handle slips out of the hook (the palm `lost_distance` from its hook pose), or the robot
falls. Randomized per attempt: the robot's start, the pull rate, the final angle, the closing time.

How the hook was found: with the floating WUJI hand (plain MuJoCo, the task's physics settings), a
scan of palm placements, rolls and finger shapes for clearance left at most 4 mm between the fingers
and the bar or the door with the handle's original 3.5 cm of clear space, 13 mm with 5 cm (the
fridge's handle now). With its wrist following the door's arc, the hook then opened the door to 72-74
of a commanded 75 degrees with the palm 1 cm off in any direction, orientation fixed in the world
(tests/test_fridge_hook.py). The bar presses on the bent proximal phalanges, so the knuckle servos
hold it with a short lever, where a fingertip hook gave way.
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
  recording_env_cfg,
  right_arm_ik,
  yaw_of,
  yaw_quat,
)
from coordex_tasks.robots import WUJI_JOINT_NAMES, g1_wuji_entity
from coordex_tasks.scenes import OpenFridgeLayout, openfridge_scene

STAND, REACH, ALIGN, SLIDE, CLOSE, PULL, HOLD, DONE, FAILED = range(9)
PHASES = ("stand", "reach", "align", "slide", "close", "pull", "hold", "done", "failed")

SUCCESS_ANGLE = math.radians(60.0)
HELD_ANGLE = math.radians(35.0)
HELD_STEPS = 30
CONTACT_FORCE = 1.0

HOOK_ROLL = math.radians(-20.0)
"""The hook's palm orientation: palm normal (+x palm) along world +y, thumb (+y palm) up and fingers (+z palm)
along world +x, then rolled this much about the palm normal, so that the knuckles (the little finger's sits
2 cm nearer the wrist than the index finger's) line up with the vertical bar."""
HOOK_BAR = np.array([0.055, 0.0, 0.065])
"""The bar's axis in the palm frame at the hook: 4 cm in front of the palm face, under the knuckles."""
HOOK_DROP = 0.035
"""The palm sits this far below the handle's grasp point [m]: the thumb points up along the bar and has to
stay clear of the upper standoff."""
HOOK_PRESHAPE = {"thumb": (0.05, 0.0, 0.0, 0.0), "fingers": (1.3, 0.0, 0.25, 0.25)}
"""Joints 1-4 of the thumb and of each other finger while sliding in: bent at the knuckles, so they pass
between the bar and the door (1.3 cm clear of both)."""
HOOK_CLOSED = {"thumb": (0.05, 0.0, 0.0, 0.0), "fingers": (1.4, 0.0, 1.2, 1.1)}
"""The closed hook: the fingers curl round the bar's far side (the thumb stays clear of it)."""


def _hook_frame() -> tuple[np.ndarray, np.ndarray]:
  """The hook's palm orientation (w, x, y, z) and the palm body's offset from the handle point (world, door closed)."""
  base = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # columns: palm x, y, z in the world
  c, s = math.cos(HOOK_ROLL), math.sin(HOOK_ROLL)
  rot = base @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
  quat = np.zeros(4)
  mujoco.mju_mat2Quat(quat, rot.reshape(-1))
  return quat, -rot @ HOOK_BAR - np.array([0.0, 0.0, HOOK_DROP])


HOOK_QUAT, HOOK_OFFSET = _hook_frame()


def hook_pose(pose: dict[str, tuple[float, ...]]) -> np.ndarray:
  """(20,) WUJI targets in WUJI_JOINT_NAMES order (finger 1, the thumb, first)."""
  return np.array([*pose["thumb"], *pose["fingers"] * (len(WUJI_JOINT_NAMES) // 4 - 1)], float)


def _rotz(angle: float) -> np.ndarray:
  c, s = math.cos(angle), math.sin(angle)
  return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclasses.dataclass
class OpenFridgeOperatorCfg:
  start_x: tuple[float, float] = (-0.03, 0.03)
  start_y: tuple[float, float] = (-0.03, 0.03)
  start_yaw: tuple[float, float] = (-0.05, 0.05)
  stand_s: tuple[float, float] = (0.5, 0.8)
  pull_rate: tuple[float, float] = (0.35, 0.45)
  """Door opening speed asked for [rad/s]."""
  final_angle_deg: tuple[float, float] = (64.0, 72.0)
  close_time: tuple[float, float] = (0.3, 0.45)
  slide: float = 0.07
  """The hook pose's pre-pose lies this far right of it [m]: the bent fingers slide in behind the bar."""
  slide_speed: float = 0.08
  palm_speed: float = 0.5
  palm_turn_rate: float = 2.5
  correction_gain: float = 0.3
  max_correction: float = 0.04
  pull_lead: float = math.radians(10.0)
  """The palm target runs this far ahead of the door's measured angle [rad]."""
  end_offset: tuple[float, float] = (-0.33, 0.22)
  """Pelvis relative to the palm at the final angle [m] (world x, y): behind the palm and to its left,
  clear of the door's swing."""
  plan_slack: float = 0.12
  """The planned door angle waits while the pelvis is further than this from its plan [m]."""
  back_share: float = 0.5
  """The pelvis reaches its final distance behind the palm at this share of the final angle."""
  walk_gain: float = 1.5
  """Base-velocity command per metre of pelvis error [1/s]."""
  max_walk_speed: float = 0.45
  min_walk_speed: float = 0.2
  walk_tolerance: float = 0.04
  """Pelvis distance from its plan below which the robot stands [m]."""
  stall_s: float = 0.8
  hold_angle: float = math.radians(62.0)
  """A pull that has made no progress for `stall_s` past this angle goes over to holding."""
  lost_distance: float = 0.08
  tail_s: float = 1.5


class OpenFridgeOperator(PalmOperator):
  cfg = OpenFridgeOperatorCfg()
  phases = PHASES

  def __init__(self, env, seed: int):
    super().__init__(env, seed)
    n = self.num_worlds
    self.correction = np.zeros((n, 3))
    self.grasp_rel = np.zeros((n, 2))
    self.held_steps = np.zeros(n, int)
    self.max_angle = np.zeros(n)
    self.pull_best = np.zeros(n)
    self.planned = np.zeros(n)
    self.pull_best_step = np.zeros(n, int)
    self.started = np.zeros(n, bool)
    self.preshape = hook_pose(HOOK_PRESHAPE)
    self.closed = hook_pose(HOOK_CLOSED)
    mjm = env.scene.mj_model
    self.handle_site = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_SITE, "fridge/handle_grasp")
    self.door_body = mujoco.mj_name2id(mjm, mujoco.mjtObj.mjOBJ_BODY, "fridge/door")
    fridge = env.scene["fridge"]
    self.hinge_qpos = int(fridge.joint_columns(("hinge",)).qpos[0])

  def _draw(self, rng: np.random.Generator) -> dict[str, float]:
    c = self.cfg
    u = lambda r: float(rng.uniform(*r))  # noqa: E731
    return {
      "start_x": u(c.start_x), "start_y": u(c.start_y), "start_yaw": u(c.start_yaw), "stand_s": u(c.stand_s),
      "pull_rate": u(c.pull_rate), "final_angle": math.radians(u(c.final_angle_deg)), "close_time": u(c.close_time),
    }

  def meta(self, world: int) -> dict:
    return {"operator": dict(self.params[world]), "max_door_deg": round(math.degrees(self.max_angle[world]), 1)}

  def place(self) -> None:
    layout = OpenFridgeLayout()
    robot_pos, _ = self.read.root("robot")
    for w, p in enumerate(self.params):
      self.read.set_root("robot", w, (layout.robot_xy[0] + p["start_x"], layout.robot_xy[1] + p["start_y"],
                                      robot_pos[w, 2]), yaw_quat(p["start_yaw"]))

  def _handle_at(self, handle: np.ndarray, hinge: np.ndarray, angle: float, target: float) -> np.ndarray:
    """Where the handle point is with the door at `target`, from where it is at `angle` (the hinge turns
    about -z: a positive angle swings the free edge toward -x)."""
    return hinge + _rotz(-(target - angle)) @ (handle - hinge)

  def _pelvis_plan(self, w: int, handle: np.ndarray, hinge: np.ndarray, angle: float, planned: float,
                   final: float) -> np.ndarray:
    """Where the pelvis should be (x, y) with the door at `planned`: the palm's place there plus the pelvis
    offset, which goes over from the grasp's to `end_offset` as the door opens."""
    # Backward first: the door's free edge sweeps a 0.58 m circle about the hinge that covers the start
    # pose from about 50 degrees (and the right foot from about 40), so the pelvis is behind it by then.
    share = np.array([min(1.0, planned / (self.cfg.back_share * final)), min(1.0, planned / final)])
    rel = (1.0 - share) * self.grasp_rel[w] + share * np.array(self.cfg.end_offset)
    return self._handle_at(handle, hinge, angle, planned)[:2] + HOOK_OFFSET[:2] + rel

  def step(self, t: int) -> OperatorOutput:
    c = self.cfg
    n = self.num_worlds
    root_pos, root_quat = self.read.root("robot")
    yaw = yaw_of(root_quat)
    palm_pos, palm_quat = self.read.palm()
    forces = self.read.tip_forces()
    sim = self.env.sim
    handle = sim.site_xpos[:, self.handle_site].cpu().numpy().astype(np.float64)
    hinge = sim.xpos[:, self.door_body].cpu().numpy().astype(np.float64)
    angle = sim.qpos[:, self.hinge_qpos].cpu().numpy().astype(np.float64)
    vel = np.zeros((n, 3))
    time_s = t * self.dt
    for w in range(n):
      p = self.params[w]
      if not self.started[w]:
        self.started[w] = True
        self.palm_target[w], self.palm_target_quat[w] = palm_pos[w], palm_quat[w]
      self.max_angle[w] = max(self.max_angle[w], angle[w])
      phase = self.phase[w]
      in_phase = (t - self.phase_start[w]) * self.dt
      goal_pos, goal_quat = self.palm_target[w].copy(), self.palm_target_quat[w].copy()
      cmd = np.zeros(3)
      hook = handle[w] + HOOK_OFFSET
      pressing = bool((forces[w] > CONTACT_FORCE).any())
      if angle[w] >= HELD_ANGLE and pressing:
        self.held_steps[w] += 1
      if phase == STAND:
        if time_s >= p["stand_s"]:
          self.enter(w, REACH, t)
      elif phase == REACH:
        goal_quat = HOOK_QUAT
        goal_pos = hook + np.array([0.0, -c.slide, 0.0])
        k = min(1.0, in_phase / 0.6)
        self.fingers[w] = self.read.finger_open + k * (self.preshape - self.read.finger_open)
        if np.linalg.norm(palm_pos[w] - goal_pos) < 0.02 and k >= 1.0:
          self.correction[w] = 0.0
          self.enter(w, ALIGN, t)
        elif in_phase > 3.0:
          self.fail(w, t, f"pre-hook pose not reached ({np.linalg.norm(palm_pos[w] - goal_pos):.3f} m away)")
      if phase in (ALIGN, SLIDE, CLOSE):
        # Closed loop while the robot stands: once the target has arrived, add part of the palm's
        # measured error to it (the servos sag and the IK is not exact; the fingers pass the bar with
        # about 7 mm to spare).
        goal_quat = HOOK_QUAT
        aim = hook + (np.array([0.0, -c.slide, 0.0]) if phase == ALIGN else 0.0)
        if np.linalg.norm(self.palm_target[w] - (aim + self.correction[w])) < 0.005:
          step = c.correction_gain * (aim - palm_pos[w])
          self.correction[w] = np.clip(self.correction[w] + step, -c.max_correction, c.max_correction)
        goal_pos = aim + self.correction[w]
        if phase == ALIGN and ((np.linalg.norm(palm_pos[w] - aim) < 0.005 and in_phase > 0.4) or in_phase > 2.0):
          self.enter(w, SLIDE, t)
      if phase == SLIDE:
        if (np.linalg.norm(palm_pos[w] - hook) < 0.006 and in_phase > 0.8) or in_phase > 2.5:
          self.enter(w, CLOSE, t)
      elif phase == CLOSE:
        k = min(1.0, in_phase / p["close_time"])
        self.fingers[w] = self.preshape + k * (self.closed - self.preshape)
        if k >= 1.0 and in_phase >= p["close_time"] + 0.2:
          self.grasp_rel[w] = root_pos[w, :2] - (handle[w, :2] + HOOK_OFFSET[:2])
          self.enter(w, PULL, t)
      elif phase in (PULL, HOLD):
        goal_quat = HOOK_QUAT
        final = p["final_angle"]
        # The plan runs at the pull rate but waits for both: for the door (a pelvis that walks on while the
        # door lags leaves the palm out of reach) and for the pelvis (the door's edge must not catch the legs).
        if phase == PULL:
          step = min(final, self.planned[w] + p["pull_rate"] * self.dt, angle[w] + 2.0 * c.pull_lead)
          lag = np.linalg.norm(self._pelvis_plan(w, handle[w], hinge[w], angle[w], step, final) - root_pos[w, :2])
          if step < self.planned[w] or lag < c.plan_slack:
            self.planned[w] = step
        planned = self.planned[w] if phase == PULL else final
        target = min(planned, angle[w] + c.pull_lead)
        # The slide's correction fits the arm's pose at the hook; it fades out as the arm moves away from it
        # (the lead on the measured door angle closes the loop from here on).
        fade = max(0.0, 1.0 - in_phase / 1.0) if phase == PULL else 0.0
        goal_pos = self._handle_at(handle[w], hinge[w], angle[w], target) + HOOK_OFFSET + fade * self.correction[w]
        # The pelvis follows a plan drawn from the planned door angle (with its velocity fed forward:
        # the leg controller is slow to start), so the palm stays where the arm reaches.
        here = self._pelvis_plan(w, handle[w], hinge[w], angle[w], planned, final)
        ahead = self._pelvis_plan(w, handle[w], hinge[w], angle[w], min(final, planned + p["pull_rate"] * self.dt), final)
        world = (ahead - here) / self.dt * (phase == PULL) + c.walk_gain * (here - root_pos[w, :2])
        speed = _rotz(-yaw[w])[:2, :2] @ world
        norm = float(np.linalg.norm(speed))
        if norm > c.max_walk_speed:
          speed *= c.max_walk_speed / norm
        elif norm < c.min_walk_speed and np.linalg.norm(here - root_pos[w, :2]) > c.walk_tolerance:
          speed *= c.min_walk_speed / max(norm, 1e-9)  # the leg controller stands still below about 0.15 m/s
        elif norm < c.min_walk_speed:
          speed[:] = 0.0
        cmd = np.array([speed[0], speed[1], float(np.clip(-1.5 * yaw[w], -0.3, 0.3))])
        if phase == PULL:
          if angle[w] > self.pull_best[w] + math.radians(0.5):
            self.pull_best[w], self.pull_best_step[w] = angle[w], t
          stalled = (t - self.pull_best_step[w]) * self.dt > c.stall_s and angle[w] >= c.hold_angle
          if angle[w] >= final - math.radians(2.0) or stalled:
            self.enter(w, HOLD, t)
        if phase == HOLD:
          cmd[:2] = 0.0
        if np.linalg.norm(palm_pos[w] - (handle[w] + HOOK_OFFSET)) > c.lost_distance:
          self.fail(w, t, f"the handle slipped out of the hook in {PHASES[phase]} (door {math.degrees(angle[w]):.0f} deg)")
        elif phase == HOLD and angle[w] >= SUCCESS_ANGLE and self.held_steps[w] >= HELD_STEPS:
          if not self.success[w]:
            self.success[w] = True
            self.success_step[w] = t
          if (t - self.success_step[w]) * self.dt >= c.tail_s:
            self.end_step[w] = t
            self.enter(w, DONE, t)
        elif self.success[w]:
          self.success[w] = False
          self.fail(w, t, f"the door closed to {math.degrees(angle[w]):.0f} deg after success")
      if self.phase[w] in (DONE, FAILED):
        self.finished[w] = True
        cmd = np.zeros(3)
      speed = c.slide_speed if self.phase[w] in (SLIDE, CLOSE) else c.palm_speed
      self.move_palm(w, goal_pos, goal_quat, speed)
      vel[w] = cmd
    return self.output(vel)


@dataclasses.dataclass
class OpenFridgeDemoCfg(DemoCfg, demo="OpenFridge"):
  """Hook the fridge handle, step back pulling the door past 60 degrees, hold it."""

  view_azimuth: float = 95.0
  """From the robot's right: from the front right the fridge hides it."""

  def env_cfg(self, num_envs: int):
    scene = openfridge_scene(g1_wuji_entity(), num_envs)
    return recording_env_cfg(scene, "fridge/door", num_envs, episode_length_s=20.0)

  def settings(self) -> DemoSettings:
    return DemoSettings(operator=OpenFridgeOperator, ik=right_arm_ik(), objects=("fridge",))
