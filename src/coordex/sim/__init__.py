"""MuJoCo-Warp simulation layer: the only place that touches Warp."""

from coordex.sim.devices import default_device, resolve_device
from coordex.sim.sim_cfg import SimCfg
from coordex.sim.simulation import Simulation

__all__ = ["SimCfg", "Simulation", "default_device", "resolve_device"]
