"""WalkGrab demonstrations: walk past the side table, grasp the bottle without stopping, carry it on.

The operator's state machine, per world:

    stand     0.5 s still, then the walking speed ramps up over 1 s
    walk      palm held at its home pose relative to the pelvis
    reach     once the bottle is `reach_distance` ahead: the palm target moves (bounded speed) to a
              pre-grasp pose 5 cm from the bottle, palm facing it (the hand's SideGrasp); walking slows to the
              grasp speed (0.25-0.32 m/s: it never stops)
    approach  the palm target moves slowly (0.3 m/s) to the grasp pose (palm 1.5 cm from the bottle)
    close     the fingers close over `close_time`; the palm target stays with the bottle
    lift      once the fingers are closed and have settled for 0.15 s with the thumb and two more
              fingertips pressing on the bottle (> 1 N): the palm rises by `lift_height` in place
              over `lift_time`, then goes over to riding with the pelvis over `ride_time`
    carry     walking returns to full speed over 1 s, holding it; success (tab:task_success) =
              root x > 2 m, bottle lifted > 2 cm, grasped; the clip ends `tail_s` after success and
              past x = `end_x`
Fails: the bottle drops or is knocked over, no grip after closing, or the robot falls (the env's
termination). Randomized per attempt: start pose, bottle place on the table, walking and grasp
speeds, the grasp's yaw about the bottle axis, closing time.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from coordex.motion.clip import MotionClip
from coordex.motion.demo_cfg import DemoCfg
from coordex.motion.operator import OperatorOutput
from coordex.motion.recorder import DemoSettings
from coordex_tasks.demos.common import (
  PalmOperator,
  finger_pose,
  from_frame,
  quat_mul,
  recording_env_cfg,
  right_arm_ik,
  rotate,
  to_frame,
  yaw_of,
  yaw_quat,
)
from coordex_tasks.objects import BOTTLE_HEIGHT, BOTTLE_RADIUS, SIDE_TABLE_HEIGHT
from coordex_tasks.robots import (
  DEX3,
  DEX3_GRASP_ALONG,
  DEX3_PALM_SURFACE,
  DEX3_SIDE_GRASP_QUAT,
  WUJI,
  WUJI_GRASP_ALONG,
  WUJI_PALM_SURFACE,
  WUJI_SIDE_GRASP_QUAT,
  HandSpec,
  g1_dex3_entity,
  g1_wuji_entity,
)
from coordex_tasks.scenes import WalkGrabLayout, walkgrab_scene

STAND, WALK, REACH, APPROACH, CLOSE, LIFT, CARRY, DONE, FAILED = range(9)
PHASES = ("stand", "walk", "reach", "approach", "close", "lift", "carry", "done", "failed")

SUCCESS_X = 2.0
SUCCESS_LIFT = 0.02
GRASP_TIP_DISTANCE = 0.10
CONTACT_FORCE = 1.0


CLOSING = 0.1
"""The recorded fingers' closure (0 open, 1 the power grasp) past which the operator is closing the hand;
walking sways them by up to 0.04 of it before (the 20 shipped clips)."""


def commanded_fingers(clip: MotionClip, hand: HandSpec = WUJI) -> np.ndarray:
  """(T, J) the finger servo targets the operator commanded along a recorded WalkGrab clip, in `hand`'s
  joint order: the open pose, from the frame before the recorded fingers first leave it a linear close
  to the power grasp over the clip's `close_time` (meta), then the power grasp, held.

  Clips store measured joints. A hand closed on the bottle stalls about 0.3 rad short of the power
  grasp; that gap between target and joint is what presses the fingertips on the bottle."""
  close_time = clip.meta.get("operator", {}).get("close_time")
  if clip.meta.get("task") not in ("WalkGrab", "WalkGrabDex3") or close_time is None:
    raise ValueError(f"commanded fingers: the clip (meta task {clip.meta.get('task')!r}) is no WalkGrab "
                     "demonstration with an operator close_time; give WalkGrab demonstrations (demos/walkgrab, demos/walkgrab_dex3)")
  names = list(clip.robot.joint_names)
  missing = [j for j in hand.joint_names if j not in names]
  if missing:
    raise ValueError(f"commanded fingers: the clip's robot has no {hand.name} joints {missing[:3]}...")
  q = clip.robot.joint_pos[:, [names.index(j) for j in hand.joint_names]]
  open_, closed = hand.pose({}), hand.pose(hand.power_grasp)
  _, closure = hand.closure(q)
  closing = closure > CLOSING
  frames = float(close_time) * clip.fps
  start = int(np.argmax(closing)) - round(CLOSING * frames) - 1 if closing.any() else len(q)
  k = np.clip((np.arange(len(q)) - start) / frames, 0.0, 1.0)[:, None]
  return open_ + k * (closed - open_)


@dataclasses.dataclass(frozen=True)
class SideGrasp:
  """Where a hand's palm link sits when it holds the upright bottle from the side. The grasp frame is the
  bottle's centre turned about z by the attempt's grasp yaw; the palm comes from its -x side."""

  palm_quat: tuple[float, float, float, float]
  """The palm link's orientation in the grasp frame."""
  surface: float
  """Distance from the palm link's origin to its palm face, along the palm normal [m]."""
  along: float
  """Grasp-frame y of the palm link's origin [m]: how far along the fingers the bottle's axis lies."""

  def palm_offset(self, gap: float) -> np.ndarray:
    """The palm link's origin in the grasp frame, `gap` between the palm face and the bottle, at its centre's height."""
    return np.array([-(BOTTLE_RADIUS + self.surface + gap), self.along, 0.0])


WUJI_SIDE_GRASP = SideGrasp(WUJI_SIDE_GRASP_QUAT, WUJI_PALM_SURFACE, WUJI_GRASP_ALONG)
DEX3_SIDE_GRASP = SideGrasp(DEX3_SIDE_GRASP_QUAT, DEX3_PALM_SURFACE, DEX3_GRASP_ALONG)


@dataclasses.dataclass
class WalkGrabOperatorCfg:
  start_x: tuple[float, float] = (-1.0, -0.7)
  """Robot start x [m] (the table is at x = 2): a walk of about 3 m before the bottle is carried past 2 m."""
  start_y: tuple[float, float] = (-0.05, 0.05)
  start_yaw: tuple[float, float] = (-0.05, 0.05)
  bottle_dx: tuple[float, float] = (-0.08, 0.08)
  """Bottle placement on the table around the layout's spot [m]."""
  bottle_dy: tuple[float, float] = (-0.03, 0.0)
  walk_speed: tuple[float, float] = (0.35, 0.6)
  grasp_speed: tuple[float, float] = (0.25, 0.32)
  grasp_yaw_deg: tuple[float, float] = (40.0, 55.0)
  """Rotation of the side grasp about the bottle axis: the fingers point right-forward and the palm
  sits behind the bottle, so the forearm points ahead the way the arm reaches."""
  grasp_height: tuple[float, float] = (0.045, 0.055)
  """Palm link origin above the bottle's centre [m]. WUJI: 6 cm below its top, the thumb comes over the top
  face; the Dex3-1 operator's is lower (WalkGrabDex3Operator)."""
  close_time: tuple[float, float] = (0.25, 0.35)
  reach_distance: float = 1.0
  """Bottle x minus pelvis x at which the reach starts [m]."""
  pregrasp_gap: float = 0.05
  approach_speed: float = 0.3
  """Speed bound of the palm target from pre-grasp to grasp [m/s]."""
  grasp_gap: float = 0.015
  lift_height: float = 0.10
  lift_time: float = 0.5
  ride_time: float = 0.6
  palm_speed: float = 1.0
  """Speed bound of the palm target [m/s]."""
  palm_turn_rate: float = 3.0
  """Angular speed bound of the palm target [rad/s]."""
  end_x: float = 2.4
  tail_s: float = 1.0
  walk_line_y: float = -0.06
  """The operator steers the pelvis along this line [m], a little toward the table."""


class WalkGrabOperator(PalmOperator):
  cfg = WalkGrabOperatorCfg()
  phases = PHASES
  grasp_geometry: SideGrasp = WUJI_SIDE_GRASP

  def __init__(self, env, seed: int):
    super().__init__(env, seed)
    n = self.num_worlds
    self.home_rel = [None] * n
    self.hold_rel = [None] * n
    self.closed = finger_pose(self.hand.power_grasp, self.read.finger_open, self.hand)
    self.bottle_start = np.zeros((n, 3))
    self.speed_log: list[list[float]] = [[] for _ in range(n)]
    self.grasp: list[tuple[np.ndarray, np.ndarray] | None] = [None] * n

  def _draw(self, rng: np.random.Generator) -> dict[str, float]:
    c = self.cfg
    u = lambda r: float(rng.uniform(*r))  # noqa: E731
    return {
      "start_x": u(c.start_x), "start_y": u(c.start_y), "start_yaw": u(c.start_yaw),
      "bottle_dx": u(c.bottle_dx), "bottle_dy": u(c.bottle_dy), "walk_speed": u(c.walk_speed),
      "grasp_speed": u(c.grasp_speed), "grasp_yaw": math.radians(u(c.grasp_yaw_deg)),
      "grasp_height": u(c.grasp_height), "close_time": u(c.close_time),
    }

  def meta(self, world: int) -> dict:
    speeds = self.speed_log[world]
    return {"operator": dict(self.params[world]),
            "mean_speed_while_grasping": float(np.mean(speeds)) if speeds else None}

  def place(self) -> None:
    layout = WalkGrabLayout()
    robot_pos, _ = self.read.root("robot")
    for w, p in enumerate(self.params):
      self.read.set_root("robot", w, (p["start_x"], p["start_y"], robot_pos[w, 2]), yaw_quat(p["start_yaw"]))
      bottle = (layout.bottle_xy[0] + p["bottle_dx"], layout.bottle_xy[1] + p["bottle_dy"],
                SIDE_TABLE_HEIGHT + BOTTLE_HEIGHT / 2 + 0.001)
      self.read.set_root("bottle", w, bottle, (1.0, 0.0, 0.0, 0.0))
      self.bottle_start[w] = bottle

  def _grasp_pose(self, w: int, bottle: np.ndarray, gap: float) -> tuple[np.ndarray, np.ndarray]:
    p = self.params[w]
    turn = yaw_quat(p["grasp_yaw"])
    offset = rotate(turn, self.grasp_geometry.palm_offset(gap))
    pos = bottle + offset + np.array([0.0, 0.0, p["grasp_height"]])
    return pos, quat_mul(turn, np.array(self.grasp_geometry.palm_quat))

  def step(self, t: int) -> OperatorOutput:
    c = self.cfg
    n = self.num_worlds
    root_pos, root_quat = self.read.root("robot")
    yaw = yaw_of(root_quat)
    bottle, bottle_quat = self.read.root("bottle")
    palm_pos, palm_quat = self.read.palm()
    forces = self.read.tip_forces()
    tips = self.read.tips()
    vel = np.zeros((n, 3))
    time_s = t * self.dt
    for w in range(n):
      p = self.params[w]
      if self.home_rel[w] is None:
        self.home_rel[w] = to_frame(palm_pos[w], palm_quat[w], root_pos[w], yaw[w])
        self.palm_target[w], self.palm_target_quat[w] = palm_pos[w], palm_quat[w]
      phase = self.phase[w]
      in_phase = (t - self.phase_start[w]) * self.dt
      speed = p["walk_speed"]
      goal_pos, goal_quat = from_frame(*self.home_rel[w], root_pos[w], yaw[w])
      upright = rotate(bottle_quat[w], np.array([0.0, 0.0, 1.0]))[2] > 0.7  # tilted less than 45 deg
      on_table = bottle[w, 2] > SIDE_TABLE_HEIGHT + BOTTLE_HEIGHT / 2 - 0.03
      gripped = forces[w, 0] > CONTACT_FORCE and (forces[w, 1:] > CONTACT_FORCE).sum() >= 2
      if phase == STAND:
        speed = 0.0
        if time_s >= 0.5:
          self.enter(w, WALK, t)
      elif phase == WALK:
        speed *= min(1.0, (time_s - 0.5) / 1.0)
        if bottle[w, 0] - root_pos[w, 0] < c.reach_distance:
          self.enter(w, REACH, t)
      if phase in (REACH, APPROACH, CLOSE):
        speed = p["grasp_speed"]
        self.speed_log[w].append(float(self._forward_speed(w, yaw[w])))
        if not upright or not on_table:
          self.fail(w, t, f"bottle knocked over in {PHASES[phase]} (tip forces {np.round(forces[w], 1).tolist()} N)")
      if phase == REACH:
        goal_pos, goal_quat = self._grasp_pose(w, bottle[w], c.pregrasp_gap)
        if np.linalg.norm(palm_pos[w] - goal_pos) < 0.02:
          # The grasp pose is fixed here: chasing a bottle the fingers nudge would push it further.
          self.grasp[w] = self._grasp_pose(w, bottle[w], c.grasp_gap)
          self.enter(w, APPROACH, t)
        elif bottle[w, 0] - root_pos[w, 0] < 0.2:
          self.fail(w, t, f"pre-grasp not reached ({np.linalg.norm(palm_pos[w] - goal_pos):.3f} m away)")
      elif phase == APPROACH:
        goal_pos, goal_quat = self.grasp[w]
        if np.linalg.norm(palm_pos[w] - goal_pos) < 0.015 or in_phase > 0.35:
          self.enter(w, CLOSE, t)
      elif phase == CLOSE:
        goal_pos, goal_quat = self.grasp[w]
        k = min(1.0, in_phase / p["close_time"])
        self.fingers[w] = self.read.finger_open + k * (self.closed - self.read.finger_open)
        if k >= 1.0 and gripped and in_phase >= p["close_time"] + 0.15:
          self.hold_rel[w] = to_frame(palm_pos[w], palm_quat[w], root_pos[w], yaw[w])
          self.enter(w, LIFT, t)
        elif in_phase > p["close_time"] + 0.5:
          self.fail(w, t, f"no grip after closing (tip forces {np.round(forces[w], 1).tolist()} N)")
      elif phase in (LIFT, CARRY):
        rel_pos, rel_quat = self.hold_rel[w]
        # First straight up where it gripped (world-fixed), then from there to riding with the pelvis,
        # so the bottle leaves the table before it is carried and is not yanked to walking speed.
        s_up = min(1.0, in_phase / c.lift_time) if phase == LIFT else 1.0
        s_ride = min(1.0, max(0.0, in_phase - c.lift_time) / c.ride_time) if phase == LIFT else 1.0
        up = np.array([0.0, 0.0, s_up * c.lift_height])
        carried_pos, carried_quat = from_frame(rel_pos + up, rel_quat, root_pos[w], yaw[w])
        grasp_pos, grasp_quat = self.grasp[w]
        goal_pos = (1 - s_ride) * (grasp_pos + up) + s_ride * carried_pos
        goal_quat = carried_quat
        if phase == LIFT:
          speed = p["grasp_speed"]
          self.speed_log[w].append(float(self._forward_speed(w, yaw[w])))
          if in_phase >= c.lift_time + c.ride_time:
            self.enter(w, CARRY, t)
        else:
          speed = p["grasp_speed"] + min(1.0, in_phase / 1.0) * (p["walk_speed"] - p["grasp_speed"])
        if bottle[w, 2] < SIDE_TABLE_HEIGHT:
          self.fail(w, t, f"bottle dropped in {PHASES[phase]}")
        grasped = np.linalg.norm(tips[w] - bottle[w], axis=1).mean() < GRASP_TIP_DISTANCE and (
          forces[w, 0] > CONTACT_FORCE and (forces[w] > CONTACT_FORCE).sum() >= 2)
        lifted = bottle[w, 2] - self.bottle_start[w, 2] > SUCCESS_LIFT
        if grasped and lifted and root_pos[w, 0] > SUCCESS_X:
          if not self.success[w]:
            self.success[w] = True
            self.success_step[w] = t
          if root_pos[w, 0] > c.end_x and (t - self.success_step[w]) * self.dt >= c.tail_s:
            self.end_step[w] = t
            self.enter(w, DONE, t)
        elif self.success[w]:  # lost the grip after success: the clip would show a drop
          self.success[w] = False
          self.fail(w, t, "lost the grip after success")
      if self.phase[w] in (DONE, FAILED):
        self.finished[w] = True
        speed = 0.0
      palm_speed = c.approach_speed if self.phase[w] in (APPROACH, CLOSE) else c.palm_speed
      self.move_palm(w, goal_pos, goal_quat, palm_speed)
      # Walk along the line facing +x: small corrections of heading and lateral drift.
      lateral = float(np.clip(-1.0 * (root_pos[w, 1] - c.walk_line_y), -0.2, 0.2))
      vel[w] = (speed, lateral, float(np.clip(-1.5 * yaw[w], -0.5, 0.5)))
    return self.output(vel)

  def _forward_speed(self, w: int, yaw: float) -> float:
    ent = self.env.scene["robot"]
    v = self.env.sim.qvel[w, ent.root_dof_adr : ent.root_dof_adr + 2].cpu().numpy()
    return float(v[0] * math.cos(yaw) + v[1] * math.sin(yaw))


@dataclasses.dataclass
class WalkGrabDemoCfg(DemoCfg, demo="WalkGrab"):
  """Walk past the side table, grasp the bottle while walking, carry it past x = 2 m."""

  def env_cfg(self, num_envs: int):
    scene = walkgrab_scene(g1_wuji_entity(), num_envs)
    return recording_env_cfg(scene, "bottle/body", num_envs, episode_length_s=20.0)

  def settings(self) -> DemoSettings:
    return DemoSettings(operator=WalkGrabOperator, ik=right_arm_ik(), objects=("bottle",))


class WalkGrabDex3Operator(WalkGrabOperator):
  """The same operator for the G1 + Dex3-1: its side grasp holds the bottle between the thumb and the two
  fingers, the palm a little lower (the index above the thumb, the middle below)."""

  cfg = WalkGrabOperatorCfg(grasp_height=(0.025, 0.035))
  hand = DEX3
  grasp_geometry = DEX3_SIDE_GRASP


@dataclasses.dataclass
class WalkGrabDex3DemoCfg(DemoCfg, demo="WalkGrabDex3"):
  """WalkGrab recorded with the G1 + Dex3-1 (the hand-variant's demonstrations)."""

  shipped = "demos/walkgrab_dex3"

  def env_cfg(self, num_envs: int):
    scene = walkgrab_scene(g1_dex3_entity(), num_envs)
    return recording_env_cfg(scene, "bottle/body", num_envs, episode_length_s=20.0, hand=DEX3)

  def settings(self) -> DemoSettings:
    return DemoSettings(operator=WalkGrabDex3Operator, ik=right_arm_ik(DEX3), objects=("bottle",))
