"""Starting episodes from recorded clips: write a frame's robot and object state into the simulation.

`write_clip_state` writes frames of a MotionLibrary exactly (root pose and velocity, joints, the
objects'), for the worlds a mask selects; `ResetFromClips` (demonstration starts for a downstream task)
uses it. `reset_to_motion` (the tracking teachers' reference-state initialisation) writes its perturbed
robot itself and the objects with `write_clip_objects`.

`ResetFromClipsCfg` declares a reset event, after the task's own reset events: each resetting world
starts, with probability `share`, from a frame drawn uniformly from the last `window_s` seconds of a
uniformly drawn clip; the others keep the default reset. It is DeepMimic's reference-state
initialisation from demonstrations (VIRAL's RSI, of which the paper's NoDemoRSI is the
demonstration-free variant): a task whose policy has never found the grasp starts some episodes
with the hand already closing on the object, so that the value of a grasp is learned before the
policy can reach one from the start.

With `advance_s` > 0 the window is a reverse curriculum (Florensa et al. 2017, "Reverse Curriculum
Generation"): the episodes that started from a clip are counted in blocks of `advance_episodes`; when
at least `advance_success` of a block succeeded (a 0/1 metric of the task, read as the episode ends),
the window moves `advance_s` earlier in every clip, toward the approach, until it reaches the clips'
first frames. A policy that completes the task from the grasp is thus started a little further back
each time it masters where it starts. The window's position and the last block's success rate are
logged (`Curriculum/clip_window_from_s`, `_to_s`, `_success`) and saved with each training checkpoint:
a resumed run (`coordex-train resume=`) carries on from the window where it stopped.

Only episodes drawn from the window as it is count toward a block. Under torchrun each rank keeps
its own window, from its own worlds; rank 0 writes the checkpoints, so a resumed run starts every rank
from rank 0's window. Everything is tensor code without host reads, so that it can
run inside the captured resets on CUDA (tests/test_env_capture.py compares the fixed window's reset
with the eager one there; tests/test_capture_hazards.py checks the curriculum on the CPU).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch

from coordex.managers.event_manager import EventTermCfg
from coordex.motion.library import MotionLibrary, motion_files
from coordex.utils.math import quat_apply, quat_conjugate


def _put(dst: torch.Tensor, env_ids: torch.Tensor, cols: torch.Tensor | slice, value: torch.Tensor,
         where: torch.Tensor | None) -> None:
  """dst[env_ids, cols] = value, only in the rows where `where` holds (all of them for None)."""
  index = (env_ids, cols) if isinstance(cols, slice) else (env_ids[:, None], cols)
  dst[index] = value if where is None else torch.where(where[:, None], value, dst[index])


def write_clip_objects(env: Any, env_ids: torch.Tensor, lib: MotionLibrary, rows: torch.Tensor,
                       where: torch.Tensor | None = None) -> None:
  """Write the state of each of the library's objects at rows `rows` (one per world of env_ids), exactly as
  recorded; with `where` ((n,) bool), only in the worlds where it holds."""
  qpos, qvel = env.sim.qpos, env.sim.qvel
  for name, table in lib.objects.items():
    obj = env.scene[name]
    if obj.joint_qpos_adr.numel():
      _put(qpos, env_ids, obj.joint_qpos_adr, table["joint_pos"][rows], where)
      _put(qvel, env_ids, obj.joint_dof_adr, table["joint_vel"][rows], where)
    if "root_pos" in table:
      oa, od = obj.root_qpos_adr, obj.root_dof_adr
      _put(qpos, env_ids, slice(oa, oa + 3), table["root_pos"][rows], where)
      _put(qpos, env_ids, slice(oa + 3, oa + 7), table["root_quat"][rows], where)
      _put(qvel, env_ids, slice(od, od + 3), table["root_lin_vel"][rows], where)
      # MuJoCo's free-joint angular velocity is in the body frame; the clip stores it in the world frame.
      _put(qvel, env_ids, slice(od + 3, od + 6),
           quat_apply(quat_conjugate(table["root_quat"][rows]), table["root_ang_vel"][rows]), where)


def write_clip_state(env: Any, env_ids: torch.Tensor, lib: MotionLibrary, rows: torch.Tensor,
                     where: torch.Tensor | None = None, entity: str = "robot") -> None:
  """Write library rows `rows` (one per world of env_ids) into those worlds: the robot's root pose, root
  velocity and joints, and the state of each of the library's objects, exactly as recorded. With
  `where` ((n,) bool), only the worlds where it holds are written."""
  qpos, qvel = env.sim.qpos, env.sim.qvel
  ent = env.scene[entity]
  a, d = ent.root_qpos_adr, ent.root_dof_adr
  _put(qpos, env_ids, slice(a, a + 3), lib.root_pos[rows], where)
  _put(qpos, env_ids, slice(a + 3, a + 7), lib.root_quat[rows], where)
  _put(qvel, env_ids, slice(d, d + 3), lib.root_lin_vel[rows], where)
  _put(qvel, env_ids, slice(d + 3, d + 6), quat_apply(quat_conjugate(lib.root_quat[rows]), lib.root_ang_vel[rows]), where)
  _put(qpos, env_ids, ent.joint_qpos_adr, lib.joint_pos[rows], where)
  _put(qvel, env_ids, ent.joint_dof_adr, lib.joint_vel[rows], where)
  write_clip_objects(env, env_ids, lib, rows, where)


class ResetFromClips:
  """Reset event (`ResetFromClipsCfg`): a share of the resetting worlds starts from a frame of the clips."""

  def __init__(self, env: Any, cfg: ResetFromClipsCfg):
    self.cfg = cfg
    self.lib: MotionLibrary | None = None
    if cfg.share == 0.0:
      return
    self.fps = fps = round(1.0 / env.step_dt)
    self.lib = MotionLibrary(cfg.clips, env.scene, (), fps=fps, device=env.device, objects=tuple(cfg.objects))
    self.final = self.lib.clip_length - 1
    """Each clip's last frame."""
    self.longest = int(self.final.max())  # host read: once
    """The longest clip's last frame: no start lies further back than that."""
    window = (self.longest / fps, 0.0) if cfg.window_s is None else cfg.window_s
    self.window = (round(window[0] * fps), round(window[1] * fps))
    """The window's (from, to) in frames before a clip's last frame, before any advance."""
    self.shift = torch.zeros((), dtype=torch.long, device=env.device)
    """How many frames the reverse curriculum has moved the window toward the clips' start."""
    self.step = round(cfg.advance_s * fps)
    if cfg.advance_s > 0.0 and self.step == 0:
      raise ValueError(f"ResetFromClipsCfg: advance_s={cfg.advance_s} is less than one control step (1/{fps} s); "
                       f"give at least {1.0 / fps:.4f} s, or 0 to keep the window fixed")
    if self.step > 0:
      cfg.check_success_metric(env.cfg)
    self.max_shift = max(self.longest - self.window[1], 0)
    self.start_shift = torch.full((env.num_envs,), -1, dtype=torch.long, device=env.device)
    """Per world: the shift its current episode's clip start was drawn under, -1 for a default start
    (only those at the current shift count toward a block: episodes from an earlier window still end
    after the window moved)."""
    self.block = torch.zeros(2, device=env.device)
    """Clip-started episodes that ended in the current block, and how many of them succeeded."""
    self.last_success = torch.full((), float("nan"), device=env.device)
    """The success rate of the last full block (nan before the first)."""

  @property
  def advancing(self) -> bool:
    return self.lib is not None and self.step > 0

  def frame_range(self) -> tuple[torch.Tensor, torch.Tensor]:
    """Per clip, the first and last frame starts are drawn from (the window, moved by the curriculum)."""
    first = (self.final - self.window[0] - self.shift).clamp(min=0)
    last = (self.final - self.window[1] - self.shift).clamp(min=0)
    return first, last

  def _count_outcomes(self, env: Any, env_ids: torch.Tensor) -> None:
    """Score the ending episodes that started from a clip; move the window when a full block did well."""
    # Only clip-started episodes that ran (the env's construction resets every world before any step),
    # drawn from the window as it is now.
    ended = (env.episode_length_buf[env_ids] > 0) & (self.start_shift[env_ids] == self.shift)
    won = ended & (env.metrics_manager.sums[self.cfg.success_metric][env_ids] > 0.5)
    self.block += torch.stack([ended.sum(), won.sum()]).float()
    full = self.block[0] >= self.cfg.advance_episodes
    rate = self.block[1] / self.block[0].clamp(min=1.0)
    move = full & (rate >= self.cfg.advance_success)
    self.shift.copy_(torch.clamp(self.shift + move.long() * self.step, max=self.max_shift))
    self.last_success.copy_(torch.where(full, rate, self.last_success))
    self.block.copy_(torch.where(full, torch.zeros_like(self.block), self.block))

  def __call__(self, env: Any, env_ids: torch.Tensor) -> None:
    if self.lib is None:
      return
    if self.advancing:
      self._count_outcomes(env, env_ids)
    n, lib = env_ids.numel(), self.lib
    use = torch.rand(n, device=env.device) < self.cfg.share
    clip = (torch.rand(n, device=env.device) * lib.num_clips).long().clamp(max=lib.num_clips - 1)
    first, last = self.frame_range()
    span = (last - first + 1)[clip]
    frame = first[clip] + torch.minimum((torch.rand(n, device=env.device) * span).long(), span - 1)
    write_clip_state(env, env_ids, lib, lib.clip_start[clip] + frame, where=use)
    self.start_shift[env_ids] = torch.where(use, self.shift, -1)

  def state_dict(self) -> dict[str, Any]:
    """The reverse curriculum's progress, saved with a training checkpoint: a resumed run carries on from
    the window where it stopped, scoring the block it was in ({} while the window is fixed)."""
    if not self.advancing:
      return {}
    return {"shift_s": int(self.shift) / self.fps, "block": self.block.tolist(),
            "last_success": float(self.last_success)}

  def load_state_dict(self, state: dict[str, Any]) -> None:
    """Restore state_dict's progress into the tensors the captured resets read (in place). The shift
    counts from this run's window_s; worlds reset before the restore keep the starts they drew."""
    shift = round(float(state["shift_s"]) * self.fps)
    if shift < 0:
      raise ValueError(f"ResetFromClips: saved shift_s={state['shift_s']} is negative; a saved window only moves back")
    self.shift.fill_(min(shift, self.max_shift))
    self.block.copy_(torch.tensor(state["block"], dtype=self.block.dtype))
    self.last_success.fill_(float(state["last_success"]))

  def reset(self, env_ids: torch.Tensor) -> dict[str, torch.Tensor]:
    """The curriculum's state, logged with each reset's episode logs."""
    if not self.advancing:
      return {}
    key = "Curriculum/clip_window"
    return {f"{key}_from_s": (self.window[0] + self.shift).clamp(max=self.longest).float() / self.fps,
            f"{key}_to_s": (self.window[1] + self.shift).clamp(max=self.longest).float() / self.fps,
            f"{key}_success": self.last_success.clone()}


@dataclass
class ResetFromClipsCfg(EventTermCfg):
  """Demonstration starts: declare after the task's own reset events, which it overwrites where it applies."""

  func: Callable[..., Any] | type = ResetFromClips
  mode: str = "reset"
  clips: str = ""
  """A folder or file of clips (paths relative to assets/ work, e.g. "demos/walkgrab")."""
  objects: tuple[str, ...] = ()
  """The clips' objects to write with the robot (each must be an entity of the scene)."""
  share: float = 0.0
  """Probability that a resetting world starts from a clip; 0 turns the term off (nothing is loaded)."""
  window_s: tuple[float, float] | None = None
  """(from, to): starts are drawn from `from` to `to` seconds before each clip's last frame; None: the whole clip."""
  advance_s: float = 0.0
  """Reverse curriculum: how far [s] the window moves toward the clips' start each time a block of
  clip-started episodes succeeded often enough; 0 keeps it fixed."""
  advance_success: float = 0.6
  """The share of a block's episodes that must succeed for the window to move."""
  advance_episodes: int = 512
  """Clip-started episodes per block (its success rate is measured over them, then it starts afresh)."""
  success_metric: str = "success"
  """The task's 0/1 per-episode metric (a "last" or "max" MetricTermCfg) that says an episode succeeded."""

  def __post_init__(self) -> None:
    super().__post_init__()
    if self.mode != "reset":
      raise ValueError(f"ResetFromClipsCfg: mode={self.mode!r}; demonstration starts are a reset event (mode='reset')")
    if not 0.0 <= self.share <= 1.0:
      raise ValueError(f"ResetFromClipsCfg: share={self.share} must be a probability in [0, 1] (0 turns it off)")
    if self.window_s is not None and not (len(self.window_s) == 2 and self.window_s[0] > self.window_s[1] >= 0.0):
      raise ValueError(f"ResetFromClipsCfg: window_s={self.window_s} must be (from, to) seconds before a clip's end "
                       "with from > to >= 0, e.g. (3.5, 0.0), or None for the whole clip")
    if not (self.advance_s >= 0.0 and math.isfinite(self.advance_s)):
      raise ValueError(f"ResetFromClipsCfg: advance_s={self.advance_s} must be a finite number of seconds >= 0 "
                       "(0 keeps the window fixed)")
    if not 0.0 < self.advance_success <= 1.0:
      raise ValueError(f"ResetFromClipsCfg: advance_success={self.advance_success} must be a success rate in (0, 1]")
    if self.advance_episodes < 1:
      raise ValueError(f"ResetFromClipsCfg: advance_episodes={self.advance_episodes} must be at least 1")

  def preflight(self, task: Any) -> None:
    """Before the env is built: the clips exist (when the term is on), and the curriculum's
    success_metric is one of the task's 0/1 per-episode metrics."""
    if self.share > 0.0:
      motion_files(self.clips)
    if self.share > 0.0 and self.advance_s > 0.0:
      self.check_success_metric(task)

  def check_success_metric(self, task: Any) -> None:
    """success_metric is one of the task's 0/1 per-episode metrics (reduce "last" or "max")."""
    from coordex.managers.metrics_manager import MetricTermCfg
    from coordex.managers.term import iter_terms

    outcomes = sorted(name for name, t in iter_terms(task.metrics, MetricTermCfg) if t.reduce in ("last", "max"))
    if self.success_metric not in outcomes:
      raise ValueError(f"ResetFromClipsCfg: success_metric={self.success_metric!r} is not a per-episode outcome "
                       f"metric of the task (reduce 'last' or 'max'); give one of {outcomes}")
