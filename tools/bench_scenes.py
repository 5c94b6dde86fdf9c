"""Physics steps/s of the task scenes with the G1+WUJI robot holding its home pose.

    python tools/bench_scenes.py [--device cpu|cuda:0] [--nworld 8,4096] [--steps 120]

Every 30 control steps the worlds are reset, so the robot is measured standing (28-32 contacts per
world), not lying on the ground. Counts are control steps (decimation 4 physics steps + forward)
x worlds per second, the same unit as coordex-bench's physics column.
"""

from __future__ import annotations

import argparse
import json
import time

import torch
import warp as wp

from coordex.scene import Scene
from coordex.sim import Simulation
from coordex_tasks.robots import g1_wuji_entity, grasp_sim_cfg
from coordex_tasks.scenes import SCENES

DECIMATION = 4
RESET_EVERY = 30


def hold_home_pose(scene: Scene, sim: Simulation) -> None:
  """Targets at the home pose, so the PD servos hold it instead of driving every joint to zero."""
  for entity in scene.entities.values():
    if len(entity.actuator_ids):
      sim.ctrl[:, entity.actuator_ids] = entity.nominal_joint_pos[entity.actuator_joint_index]


def measure(name: str, nworld: int, device: str, steps: int) -> dict:
  scene = Scene(SCENES[name](g1_wuji_entity(), nworld), torch.device(device))
  sim = Simulation(scene.mj_model, grasp_sim_cfg(), nworld, device, substeps=DECIMATION)
  ids = torch.arange(nworld, device=device)

  def reset() -> None:
    sim.reset(ids, scene.default_qpos.expand(nworld, -1), torch.zeros(nworld, sim.qvel.shape[1], device=device))
    sim.forward()
    hold_home_pose(scene, sim)

  reset()
  for _ in range(10):
    sim.step()
  elapsed, done = 0.0, 0
  while done < steps:
    reset()
    wp.synchronize()
    start = time.perf_counter()
    for _ in range(RESET_EVERY):
      sim.step()
    wp.synchronize()
    elapsed += time.perf_counter() - start
    done += RESET_EVERY
  nonfinite, overflow = sim.faulty_worlds()
  return {
    "scene": name, "nworld": nworld, "device": device, "steps_per_s": nworld * done / elapsed,
    "ms_per_step": 1e3 * elapsed / done, "faulty_worlds": int((nonfinite | overflow).sum()),
  }


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("--device", default="cpu")
  parser.add_argument("--nworld", default="8")
  parser.add_argument("--steps", type=int, default=120)
  parser.add_argument("--scenes", default=",".join(SCENES))
  parser.add_argument("--json", default=None)
  args = parser.parse_args()
  scenes = args.scenes.split(",")
  unknown = [name for name in scenes if name not in SCENES]
  if unknown:
    parser.error(f"--scenes: no scene {', '.join(unknown)}; choose from {', '.join(SCENES)}")
  try:
    nworlds = [int(n) for n in args.nworld.split(",")]
  except ValueError:
    nworlds = []
  if not nworlds or min(nworlds) < 1 or args.steps < 1:
    parser.error(f"--nworld {args.nworld} --steps {args.steps}: give world counts and steps of at least 1, e.g. --nworld 8,1024")
  rows = [measure(name, n, args.device, args.steps) for name in scenes for n in nworlds]
  s = grasp_sim_cfg()
  print(f"G1+WUJI, dt {s.timestep:.5f} s x {DECIMATION}, {s.solver} it {s.iterations} ls {s.ls_iterations}, "
        f"{s.cone} impratio {s.impratio}, nconmax {s.nconmax}, njmax {s.njmax}")
  print(f"{'scene':<14} {'nworld':>7} {'steps/s':>10} {'ms/step':>9} {'faulty':>7}")
  for r in rows:
    print(f"{r['scene']:<14} {r['nworld']:>7} {r['steps_per_s']:>10.0f} {r['ms_per_step']:>9.2f} {r['faulty_worlds']:>7}")
  if args.json:
    with open(args.json, "w") as f:
      json.dump(rows, f, indent=2)


if __name__ == "__main__":
  main()
