"""Motion tracking command: reference clips advanced one frame per control step, BeyondMimic-style.

Each world follows one clip of a MotionLibrary from a start frame chosen by adaptive sampling: every
clip is cut into bins of about `bin_s` seconds, episodes that fail (not time-outs) add to the bin
they failed in, an exponential moving average (alpha) of those counts plus a uniform share weighs
where the next episodes start. `reset_to_motion` (a reset event) draws the start and writes the
reference state into the simulation before the reset's forward, so every term of the first step
sees consistent kinematics; the command then shows the following frame, the one the robot is to
reach by the end of the next step (rewards score each step's end state against it). A clip's
last frame ends the episode as a time-out (`motion_ended`).

The command (2 J) is the reference joint positions and velocities of `command_joints`. Terms read
the reference body poses and the yaw-aligned relative targets through the term's properties:
the relative target of body b puts the reference pose of b, relative to the reference anchor,
onto the robot's anchor with the reference anchor's height and the heading difference of the two
anchors (BeyondMimic's body_pos_relative_w / body_quat_relative_w).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch

from coordex.managers.command_manager import CommandTerm, CommandTermCfg
from coordex.mdp.clip_reset import write_clip_objects
from coordex.mdp.events import _POSE_KEYS, _uniform
from coordex.motion.clip import MotionFormatError
from coordex.motion.library import MotionLibrary, motion_files
from coordex.utils.math import euler_xyz_to_quat, quat_angle, quat_apply, quat_conjugate, quat_mul, yaw_quat


class MotionCommand(CommandTerm):
  cfg: MotionCommandCfg

  def __init__(self, env: Any, cfg: MotionCommandCfg):
    super().__init__(env, cfg)
    if cfg.anchor_body not in cfg.body_names:
      raise ValueError(f"anchor_body {cfg.anchor_body!r} must be one of body_names {list(cfg.body_names)}")
    ent = env.scene[cfg.entity]
    fps = round(1.0 / env.step_dt)
    try:
      self.library = MotionLibrary(cfg.motions, env.scene, cfg.body_names, fps, env.device, prefix=f"{cfg.entity}/",
                                   objects=tuple(cfg.objects), site_names=tuple(cfg.site_names))
    except MotionFormatError as err:  # e.g. clips without an object to replay: say how to make the right ones
      raise MotionFormatError(f"{err} ({cfg.make_hint})") from None
    self._entity = ent
    # Exact names, kept in the config's order: the library's columns follow that order too.
    self.body_ids = ent.body_ids[_positions(cfg.body_names, ent.body_names, "body", ent.name)]
    self.site_ids = ent.site_ids[_positions(cfg.site_names, ent.site_names, "site", ent.name)]
    self.anchor = list(cfg.body_names).index(cfg.anchor_body)
    cmd_cols, _ = ent.find_joints(cfg.command_joints)
    self._cmd_cols = torch.tensor(cmd_cols, device=env.device)
    n = env.num_envs
    self.clip = torch.zeros(n, dtype=torch.long, device=env.device)
    self.frame = torch.zeros(n, dtype=torch.long, device=env.device)
    self._fresh = torch.zeros(n, dtype=torch.bool, device=env.device)
    lib = self.library
    self.bins_per_clip = torch.div(lib.clip_length, round(cfg.bin_s * fps), rounding_mode="floor") + 1
    self.bin_offset = torch.cumsum(self.bins_per_clip, 0) - self.bins_per_clip
    total = int(self.bins_per_clip.sum())
    self.clip_of_bin = torch.repeat_interleave(torch.arange(lib.num_clips, device=env.device), self.bins_per_clip)
    self.bin_failures = torch.zeros(total, device=env.device)
    """Moving average of failures per bin (all clips' bins in a row)."""
    self._step_failures = torch.zeros(total, device=env.device)
    self.metrics = {k: torch.zeros(n, device=env.device) for k in
                    ("error_anchor_pos", "error_anchor_rot", "error_body_pos", "error_joint_pos")}
    self._steps = torch.zeros(n, device=env.device)
    self._keypoint_cols: dict[tuple[str, ...], torch.Tensor] = {}
    self._body_cols: dict[tuple[str, ...] | None, torch.Tensor] = {}
    self.sample(torch.arange(n, device=env.device))

  # -- reference -------------------------------------------------------------------------------
  @property
  def rows(self) -> torch.Tensor:
    return self.library.rows(self.clip, self.frame)

  @property
  def command(self) -> torch.Tensor:
    r = self.rows
    return torch.cat([self.library.joint_pos[r][:, self._cmd_cols], self.library.joint_vel[r][:, self._cmd_cols]], 1)

  @property
  def ref_joint_pos(self) -> torch.Tensor:
    return self.library.joint_pos[self.rows]

  @property
  def ref_body_pos_w(self) -> torch.Tensor:
    return self.library.body_pos_w[self.rows]

  @property
  def ref_body_quat_w(self) -> torch.Tensor:
    return self.library.body_quat_w[self.rows]

  @property
  def ref_body_lin_vel_w(self) -> torch.Tensor:
    return self.library.body_lin_vel_w[self.rows]

  @property
  def ref_body_ang_vel_w(self) -> torch.Tensor:
    return self.library.body_ang_vel_w[self.rows]

  @property
  def ref_site_pos_w(self) -> torch.Tensor:
    return self.library.site_pos_w[self.rows]

  @property
  def robot_site_pos_w(self) -> torch.Tensor:
    return self.env.sim.site_xpos[:, self.site_ids]

  @property
  def robot_body_pos_w(self) -> torch.Tensor:
    return self.env.sim.xpos[:, self.body_ids]

  @property
  def robot_body_quat_w(self) -> torch.Tensor:
    return self.env.sim.xquat[:, self.body_ids]

  def body_columns(self, names: tuple[str, ...] | None) -> torch.Tensor:
    """Device index of the tracked bodies `names` (None: all of them), resolved once per tuple: a
    Python list as an index would be copied to the device on every call, which a capture refuses."""
    key = None if names is None else tuple(names)
    if key not in self._body_cols:
      cols = range(len(self.cfg.body_names)) if key is None else _positions(key, list(self.cfg.body_names),
                                                                            "tracked body", "motion command")
      self._body_cols[key] = torch.tensor(list(cols), dtype=torch.long, device=self.env.device)
    return self._body_cols[key]

  def keypoint_columns(self, names: tuple[str, ...]) -> torch.Tensor:
    """Columns of `names` among the tracked bodies then sites (keypoint_positions' layout), resolved once."""
    key = tuple(names)
    if key not in self._keypoint_cols:
      known = [*self.cfg.body_names, *self.cfg.site_names]
      cols = _positions(key, known, "tracked body or site", "motion command")
      self._keypoint_cols[key] = torch.tensor(cols, device=self.env.device)
    return self._keypoint_cols[key]

  def keypoint_positions(self) -> tuple[torch.Tensor, torch.Tensor]:
    """(N, B + S, 3) reference and robot world positions of the tracked bodies, then the tracked sites."""
    return (torch.cat([self.ref_body_pos_w, self.ref_site_pos_w], dim=1),
            torch.cat([self.robot_body_pos_w, self.robot_site_pos_w], dim=1))

  def relative_targets(self) -> tuple[torch.Tensor, torch.Tensor]:
    """(N, B, 3) positions and (N, B, 4) orientations of the reference bodies moved onto the robot's anchor."""
    return self.onto_robot_anchor(self.ref_body_pos_w, self.ref_body_quat_w)

  def onto_robot_anchor(self, pos: torch.Tensor, quat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Reference-frame poses (N, K, 3) and (N, K, 4), world frame, moved as the reference's anchor is moved
    onto the robot's: the anchor's xy and heading become the robot anchor's, its height stays."""
    ref_anchor_pos, ref_anchor_quat = self.ref_body_pos_w[:, self.anchor], self.ref_body_quat_w[:, self.anchor]
    robot_anchor_pos = self.robot_body_pos_w[:, self.anchor]
    robot_anchor_quat = self.robot_body_quat_w[:, self.anchor]
    delta_pos = torch.cat([robot_anchor_pos[:, :2], ref_anchor_pos[:, 2:]], dim=1)
    delta_quat = yaw_quat(quat_mul(robot_anchor_quat, quat_conjugate(ref_anchor_quat)))
    dq = delta_quat[:, None].expand(-1, pos.shape[1], -1)
    return delta_pos[:, None] + quat_apply(dq, pos - ref_anchor_pos[:, None]), quat_mul(dq, quat)

  # -- sampling --------------------------------------------------------------------------------
  def _record_failures(self, mask: torch.Tensor) -> None:
    tm = getattr(self.env, "termination_manager", None)
    terminated = getattr(tm, "terminated", None)
    if terminated is None:
      return
    failed = (terminated & mask).float()
    clip, frame = self.clip, self.frame
    bins = self.bins_per_clip[clip]
    local = torch.minimum(frame * bins // self.library.clip_length[clip].clamp(min=1), bins - 1)
    self._step_failures.index_add_(0, self.bin_offset[clip] + local, failed)

  def sample(self, env_ids: torch.Tensor) -> None:
    """Draw (clip, start frame) for env_ids by the adaptive bin weights; counts their failures first."""
    mask = torch.zeros_like(self._fresh).index_fill_(0, env_ids, True)
    self.sample_where(mask)

  def sample_where(self, mask: torch.Tensor) -> None:
    """sample() for the worlds where mask is set. Every world draws and only those keep the draw:
    no host read of which worlds they are, so a captured reset replays it."""
    self._record_failures(mask)
    n = mask.numel()
    cdf = torch.cumsum(self.sampling_weights(), 0)
    u = torch.rand(n, device=mask.device) * cdf[-1]
    bins = torch.searchsorted(cdf, u[:, None]).squeeze(1).clamp(max=cdf.numel() - 1)
    clip = self.clip_of_bin[bins]
    local = (bins - self.bin_offset[clip]).float() + torch.rand(n, device=mask.device)
    last = (self.library.clip_length[clip] - 1).float()
    frame = torch.minimum((local / self.bins_per_clip[clip].float() * last).long(), last.long())
    if self.cfg.from_clip_start:
      frame = torch.zeros_like(frame)
    self.clip.copy_(torch.where(mask, clip, self.clip))
    self.frame.copy_(torch.where(mask, frame, self.frame))
    self._fresh |= mask

  def sampling_weights(self) -> torch.Tensor:
    """Probability of each bin (all clips' bins in a row) being the next start."""
    weights = self.bin_failures + self.cfg.uniform_ratio / self.bin_failures.numel()
    return weights / weights.sum()

  def resample(self, env_mask: torch.Tensor) -> None:
    # Starts are drawn at reset (by reset_to_motion, or here if no event did); never by the timer.
    self.sample_where(env_mask & ~self._fresh)

  def update(self, dt: float) -> None:
    lib = self.library
    # A world reset in this step already shows the frame after the one reset_to_motion wrote.
    advance = (self.env.episode_length_buf > 0).long()
    self.frame.copy_(torch.minimum(self.frame + advance, lib.clip_length[self.clip] - 1))
    alpha = self.cfg.failure_alpha
    self.bin_failures.mul_(1 - alpha).add_(alpha * self._step_failures)
    self._step_failures.zero_()
    self._steps += 1
    pos, quat = self.robot_body_pos_w, self.robot_body_quat_w
    ref_pos, ref_quat = self.ref_body_pos_w, self.ref_body_quat_w
    rel_pos, _ = self.relative_targets()
    ent = self._entity
    q = self.env.sim.qpos[:, ent.joint_qpos_adr]
    errors = {
      "error_anchor_pos": torch.linalg.norm(pos[:, self.anchor] - ref_pos[:, self.anchor], dim=1),
      "error_anchor_rot": quat_angle(quat[:, self.anchor], ref_quat[:, self.anchor]),
      "error_body_pos": torch.linalg.norm(pos - rel_pos, dim=2).mean(dim=1),
      "error_joint_pos": torch.linalg.norm(q - lib.joint_pos[self.rows], dim=1),
    }
    for key, value in errors.items():
      self.metrics[key] += (value - self.metrics[key]) / self._steps


@dataclass
class MotionCommandCfg(CommandTermCfg):
  cls: type[CommandTerm] = MotionCommand
  resampling_time_range: tuple[float, float] = (1.0e9, 1.0e9)
  """Unused: starts are drawn at resets, clips end episodes."""
  motions: str | tuple[str, ...] = ""
  """A folder of reference-motion files, or a tuple of files; relative paths not found from the working
  folder are looked up under assets/ ('demos/walkgrab' is the shipped WalkGrab set)."""
  entity: str = "robot"
  objects: tuple[str, ...] = ()
  """Scene objects whose recorded state reset_to_motion writes with the robot's."""
  anchor_body: str = "torso_link"
  """Body whose pose the relative targets are anchored to (one of body_names)."""
  body_names: tuple[str, ...] = field(default_factory=tuple)
  """Tracked bodies, exact names."""
  site_names: tuple[str, ...] = field(default_factory=tuple)
  """Tracked sites (keypoints such as fingertips), exact names."""
  command_joints: tuple[str, ...] = (".*",)
  """Joints whose reference position and velocity form the command."""
  bin_s: float = 1.0
  """Seconds per adaptive-sampling bin."""
  failure_alpha: float = 0.001
  """Per-step weight of new failures in the bins' moving average."""
  from_clip_start: bool = False
  """Start every episode at its clip's first frame (the clip still drawn by the bin weights): for videos
  and for evaluating whole clips."""
  uniform_ratio: float = 0.1
  """Share of the sampling weight spread evenly over all bins."""
  make_hint: str = "coordex-demos records them: task=NAME out=..., or hand_library=demos/hand"
  """How to make the clips this command reads (named when they are missing or lack an object)."""

  def preflight(self, task: Any) -> None:
    """Cheap checks before an env is built: the clips named by `motions` exist (MotionFormatError)."""
    try:
      motion_files(self.motions)
    except MotionFormatError as err:
      raise MotionFormatError(f"commands.motion.motions: {err} (give a folder of .npz clips, e.g. demos/walkgrab, "
                              f"or a list of files; {self.make_hint})") from None


def _positions(wanted: tuple[str, ...], names: list[str], kind: str, owner: str) -> list[int]:
  """Positions of the exact names `wanted` among `names`, in `wanted`'s order."""
  unknown = [n for n in wanted if n not in names]
  if unknown:
    raise ValueError(f"{unknown} are not a {kind} of {owner!r}; its names: {names}")
  return [names.index(n) for n in wanted]


def motion_ended(env: Any, command: str = "motion") -> torch.Tensor:
  """The world's clip reached its last frame (declare as a time-out termination)."""
  term = env.command_manager.terms[command]
  return term.frame >= term.library.clip_length[term.clip] - 1


def reset_to_motion(
  env: Any,
  env_ids: torch.Tensor,
  command: str = "motion",
  pose_range: dict[str, tuple[float, float]] | None = None,
  velocity_range: dict[str, tuple[float, float]] | None = None,
  joint_position_range: tuple[float, float] = (0.0, 0.0),
  soft_limit_factor: float = 0.9,
) -> None:
  """Reference-state initialisation: draw each world's start and write that frame's robot and object
  state, the robot's root pose and velocity perturbed by the ranges (x, y, z, roll, pitch, yaw) and its
  joints offset uniformly, then clamped into the soft joint range (objects exactly as recorded)."""
  term: MotionCommand = env.command_manager.terms[command]
  term.sample(env_ids)
  lib, ent = term.library, term._entity
  clip, frame = term.clip[env_ids], term.frame[env_ids]
  rows = lib.rows(clip, frame)
  # The command shows the frame the robot is to reach by the end of the next step: the one after the
  # state written here (BeyondMimic's order, which rewards score the step against).
  term.frame[env_ids] = torch.minimum(frame + 1, lib.clip_length[clip] - 1)
  n = env_ids.numel()
  qpos, qvel = env.sim.qpos, env.sim.qvel
  pose = _uniform(pose_range or {}, _POSE_KEYS, n, env.device)
  vel = _uniform(velocity_range or {}, _POSE_KEYS, n, env.device)
  a, d = ent.root_qpos_adr, ent.root_dof_adr
  root_quat = quat_mul(lib.root_quat[rows], euler_xyz_to_quat(pose[:, 3:]))
  qpos[env_ids, a : a + 3] = lib.root_pos[rows] + pose[:, :3]
  qpos[env_ids, a + 3 : a + 7] = root_quat
  qvel[env_ids, d : d + 3] = lib.root_lin_vel[rows] + vel[:, :3]
  # MuJoCo's free-joint angular velocity is in the body frame; the clip stores it in the world frame.
  ang_w = lib.root_ang_vel[rows] + vel[:, 3:]
  qvel[env_ids, d + 3 : d + 6] = quat_apply(quat_conjugate(root_quat), ang_w)
  low, high = joint_position_range
  ref_q = lib.joint_pos[rows]
  q = ref_q + low + torch.rand(n, ref_q.shape[1], device=env.device) * (high - low)
  # The offsets stay inside the soft range; a reference already outside it (a thumb at its stop) is kept.
  limits = ent.joint_limits
  mid, half = limits.mean(dim=1), 0.5 * (limits[:, 1] - limits[:, 0]) * soft_limit_factor
  soft_low, soft_high = torch.minimum(mid - half, ref_q), torch.maximum(mid + half, ref_q)
  limited = limits[:, 1] > limits[:, 0]
  q = torch.where(limited, torch.maximum(torch.minimum(q, soft_high), soft_low), q)
  qpos[env_ids[:, None], ent.joint_qpos_adr] = q
  qvel[env_ids[:, None], ent.joint_dof_adr] = lib.joint_vel[rows]
  write_clip_objects(env, env_ids, lib, rows)
