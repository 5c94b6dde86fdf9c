"""Batched MuJoCo-Warp simulation with zero-copy torch views.

Everything Warp-specific lives in this package: device selection, the captured control-step graph,
masked resets and the per-world health check. The rest of coordex only sees torch tensors that alias
Warp's buffers, so writing `sim.ctrl[:] = ...` is what the next physics step reads.
"""

from __future__ import annotations

import contextlib
import ctypes.util
import os
import sys
from dataclasses import dataclass

import mujoco
import mujoco_warp as mjw
import torch
import warp as wp

from coordex.sim.devices import resolve_device
from coordex.sim.sim_cfg import SimCfg

# Kernel-cache chatter (one line per module load) drowns the training log.
wp.config.quiet = True
wp.config.log_level = wp.LOG_WARNING


def _init_warp() -> None:
  """Initialize Warp. On a machine without the CUDA driver, Warp's native init writes a warning to
  stderr that nothing can turn off; there the CLI says itself that it runs on the cpu, so that one
  line is kept out of the output. Any exception still propagates."""
  if ctypes.util.find_library("cuda") is not None:
    wp.init()
    return
  sys.stderr.flush()
  saved = os.dup(2)
  try:
    with open(os.devnull, "w") as null:
      os.dup2(null.fileno(), 2)
      wp.init()
  finally:
    os.dup2(saved, 2)
    os.close(saved)


_init_warp()

# Contact and constraint buffer overflows drop physics: a world that hit one must be reset.
# Solver-iteration limits (also flagged in d.overflow) only mean a less converged step.
_FATAL_OVERFLOW = int(
  mjw.OverflowType.NEFC
  | mjw.OverflowType.NJMAX_NNZ
  | mjw.OverflowType.BROADPHASE
  | mjw.OverflowType.NARROWPHASE
  | mjw.OverflowType.CCD
)

# Fields that set_const derives from a per-world body_mass / inertia / armature: they must be
# per-world too, or every world would share the last world's derived values.
_DERIVED_FIELDS = {
  "body_mass": ("body_subtreemass", "body_invweight0", "dof_invweight0", "actuator_acc0"),
  "body_inertia": ("body_invweight0", "dof_invweight0", "actuator_acc0"),
  "body_ipos": ("body_invweight0", "dof_invweight0", "actuator_acc0"),
  "dof_armature": ("dof_invweight0", "actuator_acc0"),
}

_INTEGRATORS = {
  "euler": mujoco.mjtIntegrator.mjINT_EULER,
  "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
  "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
_SOLVERS = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG}
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}


def apply_sim_options(mjm: mujoco.MjModel, cfg: SimCfg) -> None:
  """Write the SimCfg solver settings into a compiled MuJoCo model."""
  mjm.opt.timestep = cfg.timestep
  mjm.opt.integrator = _INTEGRATORS[cfg.integrator]
  mjm.opt.solver = _SOLVERS[cfg.solver]
  mjm.opt.cone = _CONES[cfg.cone]
  mjm.opt.iterations = cfg.iterations
  mjm.opt.ls_iterations = cfg.ls_iterations
  mjm.opt.impratio = cfg.impratio


@dataclass(frozen=True)
class Contacts:
  """Views of MuJoCo-Warp's shared contact pool, cut to the contacts found in the last step."""

  world: torch.Tensor
  """(ncon,) world of each contact."""
  geom: torch.Tensor
  """(ncon, 2) geom ids of the pair."""
  dist: torch.Tensor
  """(ncon,) signed distance (negative: penetration)."""
  pos: torch.Tensor
  """(ncon, 3) contact point in the world frame."""
  normal: torch.Tensor
  """(ncon, 3) contact normal (first row of the contact frame)."""
  efc_address: torch.Tensor
  """(ncon,) first constraint row of the contact (-1: excluded by margin/gap)."""


class Simulation:
  """`num_worlds` copies of one MuJoCo model stepped together on a Warp device.

  State tensors (shape `(num_worlds, ...)`, float32, on `device`) alias the Warp arrays:
  qpos, qvel, qacc, ctrl, act, qfrc_applied, xfrc_applied, xpos, xquat, xipos (body CoM), xmat, cvel, subtree_com,
  site_xpos, site_xmat, geom_xpos, sensordata, actuator_force, mocap_pos, mocap_quat, time.
  """

  def __init__(self, mjm: mujoco.MjModel, cfg: SimCfg, num_worlds: int, device: str, substeps: int):
    if num_worlds < 1:
      raise ValueError(f"num_worlds must be >= 1, got {num_worlds}")
    if substeps < 1:
      raise ValueError(f"substeps (decimation) must be >= 1, got {substeps}")
    self.cfg = cfg
    self.mj_model = mjm
    self.num_worlds = num_worlds
    self.substeps = substeps
    self.device, self.wp_device = resolve_device(device)
    self._stream = self._share_stream_with_torch() if self.device.type == "cuda" else None
    apply_sim_options(mjm, cfg)

    self.per_world_fields = self._expand_per_world_fields(cfg.per_world_fields)
    with self._on_device():
      self.model = mjw.put_model(mjm, batch_sizes={f: num_worlds for f in self.per_world_fields})
      self.model.opt.warn_overflow = _FATAL_OVERFLOW
      self.data = mjw.make_data(mjm, nworld=num_worlds, nconmax=cfg.nconmax, njmax=cfg.njmax)
      self._reset_mask = wp.zeros(num_worlds, dtype=bool)
    self._bind_views()
    self._graphs: dict[str, wp.Graph] = {}

  def _share_stream_with_torch(self) -> wp.Stream:
    # Warp kernels and torch ops must run on one stream so that their order is the program's order,
    # and graph capture is refused on CUDA's legacy default stream (torch's default). So torch is
    # switched to Warp's own stream of this device, for the rest of the process.
    stream = wp.get_device(self.wp_device).stream
    torch.cuda.set_stream(wp.stream_to_torch(stream))
    return stream

  @contextlib.contextmanager
  def _on_device(self):
    with wp.ScopedDevice(self.wp_device):
      if self._stream is None:
        yield
      else:
        with wp.ScopedStream(self._stream):
          yield

  # ----------------------------------------------------------------------------------------------
  # views
  def _bind_views(self) -> None:
    d = self.data
    t = wp.to_torch
    self.qpos = t(d.qpos)
    self.qvel = t(d.qvel)
    self.qacc = t(d.qacc)
    self.ctrl = t(d.ctrl)
    self.act = t(d.act)
    self.qfrc_applied = t(d.qfrc_applied)
    self.xfrc_applied = t(d.xfrc_applied)
    self.xpos = t(d.xpos)
    self.xquat = t(d.xquat)
    self.xipos = t(d.xipos)
    self.xmat = t(d.xmat).view(self.num_worlds, -1, 3, 3)
    self.cvel = t(d.cvel)
    self.subtree_com = t(d.subtree_com)
    self.site_xpos = t(d.site_xpos)
    self.site_xmat = t(d.site_xmat).view(self.num_worlds, -1, 3, 3)
    self.geom_xpos = t(d.geom_xpos)
    self.sensordata = t(d.sensordata)
    self.actuator_force = t(d.actuator_force)
    self.mocap_pos = t(d.mocap_pos)
    self.mocap_quat = t(d.mocap_quat)
    self.time = t(d.time)
    self.overflow = t(d.overflow)
    self._nacon = t(d.nacon)
    self._reset_mask_t = t(self._reset_mask)

  def contacts(self) -> Contacts:
    """The active contacts of all worlds (one pool; each row says its world)."""
    n = int(self._nacon[0])
    c = self.data.contact
    t = wp.to_torch
    return Contacts(
      world=t(c.worldid)[:n], geom=t(c.geom)[:n], dist=t(c.dist)[:n], pos=t(c.pos)[:n],
      normal=t(c.frame)[:n, 0], efc_address=t(c.efc_address)[:n, 0],
    )

  def model_field(self, name: str) -> torch.Tensor:
    """Torch view of a model field, shape (num_worlds, ...) if it was made per-world."""
    if name not in self.per_world_fields:
      raise KeyError(
        f"model field {name!r} is shared by all worlds; add it to sim.per_world_fields to randomize it "
        f"(per-world now: {sorted(self.per_world_fields)})"
      )
    return wp.to_torch(getattr(self.model, name))

  @staticmethod
  def _expand_per_world_fields(fields: tuple[str, ...]) -> tuple[str, ...]:
    out = list(dict.fromkeys(fields))
    for name in fields:
      for derived in _DERIVED_FIELDS.get(name, ()):
        if derived not in out:
          out.append(derived)
    return tuple(out)

  # ----------------------------------------------------------------------------------------------
  # stepping
  def _launch_control_step(self) -> None:
    for _ in range(self.substeps):
      mjw.step(self.model, self.data)
    # mjw.step leaves kinematics and sensors at the state before its last integration; one forward
    # makes everything that observations read agree with qpos/qvel.
    mjw.forward(self.model, self.data)

  def step(self) -> None:
    """Advance every world by `substeps` physics steps (one control step), then forward."""
    self._run_captured("step", self._launch_control_step)

  def forward(self) -> None:
    """Recompute positions, velocities-dependent quantities and sensors from qpos/qvel."""
    self._run_captured("forward", lambda: mjw.forward(self.model, self.data))

  def _launch_kinematics(self) -> None:
    mjw.kinematics(self.model, self.data)
    mjw.com_pos(self.model, self.data)
    mjw.com_vel(self.model, self.data)

  def forward_kinematics(self) -> None:
    """Recompute only the poses of bodies, sites and geoms and the body velocities (cvel) from
    qpos/qvel: no collision, constraints, forces or sensors."""
    self._run_captured("kinematics", self._launch_kinematics)

  def _run_captured(self, name: str, fn) -> None:
    """Run fn through its captured graph (eagerly when sim.use_graph is off).

    The first call runs fn eagerly, which is that call's real work and compiles every kernel, then
    captures it; capture records without executing (on cuda and on Warp's cpu device alike), so the
    state advances exactly once. Later calls replay the graph.

    Inside a CUDA graph that torch is capturing (a captured env reset, sim.tensor_graph), a graph
    cannot be launched: fn's kernels are then recorded straight into the enclosing graph. That works
    for reset_data, whose kernels are plain launches; forward and step run solver loops as
    conditional graph nodes and cannot be recorded that way.
    """
    with self._on_device():
      if not self.cfg.use_graph or (self._stream is not None and torch.cuda.is_current_stream_capturing()):
        fn()
      elif name not in self._graphs:
        fn()
        with wp.ScopedCapture(device=self.wp_device) as capture:
          fn()
        self._graphs[name] = capture.graph
      else:
        wp.capture_launch(self._graphs[name])

  def set_const(self) -> None:
    """Propagate edits of masses, inertias or armature to the quantities MuJoCo derives from them."""
    with self._on_device():
      mjw.set_const(self.model, self.data)

  # ----------------------------------------------------------------------------------------------
  # resets and health
  def reset(self, env_ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
    """Reset the worlds `env_ids` to (qpos, qvel); other worlds are not touched.

    Clears time, warm-start, applied forces, controls and overflow flags of those worlds. Call
    forward() once all reset-time edits are written, before anything reads kinematics or sensors.
    """
    if env_ids.numel() == 0:
      return
    env_ids = env_ids.to(device=self.qpos.device, dtype=torch.long)
    qpos, qvel = qpos.to(self.qpos), qvel.to(self.qvel)
    n = env_ids.numel()
    if qpos.shape != (n, self.qpos.shape[1]) or qvel.shape != (n, self.qvel.shape[1]):
      raise ValueError(
        f"reset of {n} worlds needs qpos {(n, self.qpos.shape[1])} and qvel {(n, self.qvel.shape[1])}, "
        f"got {tuple(qpos.shape)} and {tuple(qvel.shape)}"
      )
    self._reset_mask_t.zero_()
    self._reset_mask_t.index_fill_(0, env_ids, True)
    # reset_data builds its kernels anew on every call (host-side codegen hashing, ~1 ms): the mask
    # is a fixed array, so the call is captured once and replayed like the step.
    self._run_captured("reset", lambda: mjw.reset_data(self.model, self.data, self._reset_mask))
    self.qpos.index_copy_(0, env_ids, qpos)
    self.qvel.index_copy_(0, env_ids, qvel)

  def faulty_worlds(self) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-world masks (non-finite state, contact/constraint buffer overflow)."""
    nonfinite = ~(torch.isfinite(self.qpos).all(dim=1) & torch.isfinite(self.qvel).all(dim=1))
    overflow = (self.overflow & _FATAL_OVERFLOW) != 0
    return nonfinite, overflow
