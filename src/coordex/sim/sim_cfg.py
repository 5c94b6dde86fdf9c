"""Physics settings of a scene: step, solver, contact buffers, per-world fields."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class SimCfg:
  """How the MuJoCo-Warp model is stepped."""

  timestep: float = 1.0 / 240.0
  """Physics step in seconds."""
  integrator: str = "implicitfast"
  """MuJoCo integrator: euler, implicit or implicitfast."""
  solver: str = "newton"
  """Constraint solver: newton or cg."""
  iterations: int = 10
  """Constraint solver iterations per physics step."""
  ls_iterations: int = 20
  """Line-search iterations per solver iteration."""
  cone: str = "pyramidal"
  """Friction cone: pyramidal or elliptic."""
  impratio: float = 1.0
  """Ratio of frictional to normal constraint impedance (>1 makes grasps stick)."""
  nconmax: int | None = None
  """Contacts allocated per world (None: MuJoCo-Warp's estimate from the home pose)."""
  njmax: int | None = None
  """Constraint rows allocated per world (None: MuJoCo-Warp's estimate)."""
  per_world_fields: tuple[str, ...] = ()
  """Model fields given one copy per world, so events can randomize them (e.g. geom_friction)."""
  use_graph: bool = True
  """Capture the control step (all substeps) once and replay it (CUDA graph; also on Warp's cpu device)."""
  reset_forward: str = "full"
  """What runs over all worlds after resets, so that the next observation sees the written state:
  - "full": MuJoCo's forward, so everything agrees with it (about a fifth of a control step);
  - "kinematics": only the poses of bodies, sites and geoms and the body velocities (kinematics,
    com_pos, com_vel), which is all that pose and velocity observations read, at a fraction of the
    cost. Contacts, sensors and constraint forces are not recomputed for the written state until the
    next control step (and a reset of world 0 clears the contact list MuJoCo-Warp shares across
    worlds): only for tasks whose observations read none of them;
  - "none": nothing, for tasks whose observations read only qpos/qvel, commands and actions; reset
    worlds keep the previous episode's kinematics, sensors and contacts until the next step."""

  def __post_init__(self) -> None:
    if self.timestep <= 0:
      raise ValueError(f"sim.timestep must be positive seconds, got {self.timestep}")
    for name, allowed in (
      ("integrator", ("euler", "implicit", "implicitfast")),
      ("solver", ("newton", "cg")),
      ("cone", ("pyramidal", "elliptic")),
      ("reset_forward", ("full", "kinematics", "none")),
    ):
      value = getattr(self, name)
      if value not in allowed:
        raise ValueError(f"sim.{name}={value!r} is not supported; choose one of {allowed}")
