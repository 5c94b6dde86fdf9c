"""The simulation layer: graph replay, masked resets, per-world parameters, health checks."""

from __future__ import annotations

import os

import mujoco
import pytest
import torch

from coordex.scene import EntityCfg, InitialStateCfg, Scene, SceneCfg
from coordex.sim import SimCfg, Simulation

BOX_XML = """
<mujoco>
  <worldbody>
    <body name="box"><freejoint/><geom name="box" type="box" size="0.1 0.1 0.1" mass="1"/></body>
  </worldbody>
</mujoco>
"""
NUM_WORLDS = 4
# CI runs these on the cpu; COORDEX_TEST_DEVICE=cuda:0 runs the same checks on a GPU.
DEVICE = os.environ.get("COORDEX_TEST_DEVICE", "cpu")


def make_sim(use_graph: bool = True, per_world_fields: tuple[str, ...] = ()) -> tuple[Scene, Simulation]:
  box = EntityCfg(spec_fn=lambda: mujoco.MjSpec.from_string(BOX_XML), init_state=InitialStateCfg(pos=(0, 0, 0.1)))
  scene = Scene(SceneCfg(num_envs=NUM_WORLDS, entities={"box": box}), torch.device(DEVICE))
  cfg = SimCfg(timestep=0.005, use_graph=use_graph, per_world_fields=per_world_fields, nconmax=16, njmax=64)
  sim = Simulation(scene.mj_model, cfg, NUM_WORLDS, DEVICE, substeps=4)
  ids = torch.arange(NUM_WORLDS, device=DEVICE)
  sim.reset(ids, scene.default_qpos.expand(NUM_WORLDS, -1), torch.zeros(NUM_WORLDS, sim.qvel.shape[1], device=DEVICE))
  sim.forward()
  return scene, sim


def slide(sim: Simulation, speeds: list[float]) -> None:
  """Give each world's box a different horizontal speed, so the worlds differ."""
  sim.qvel[:, 0] = torch.tensor(speeds, device=sim.qvel.device)


def test_graph_replay_equals_eager_stepping():
  _, graph_sim = make_sim(use_graph=True)
  _, eager_sim = make_sim(use_graph=False)
  for sim in (graph_sim, eager_sim):
    slide(sim, [0.5, 1.0, 1.5, 2.0])
    sim.qvel[:, 5] = 3.0  # spin, so contacts and rotation both matter
  for _ in range(25):
    graph_sim.step()
    eager_sim.step()
  assert "step" in graph_sim._graphs, "the graph path must actually replay a captured graph"
  assert torch.equal(graph_sim.qpos, eager_sim.qpos)
  assert torch.equal(graph_sim.qvel, eager_sim.qvel)
  assert graph_sim.time[0].item() == pytest.approx(25 * 4 * 0.005, rel=1e-5)


def test_reset_of_a_subset_leaves_other_worlds_bit_identical():
  scene, reset_sim = make_sim()
  _, twin_sim = make_sim()
  for sim in (reset_sim, twin_sim):
    slide(sim, [0.5, 1.0, 1.5, 2.0])
  for _ in range(10):
    reset_sim.step()
    twin_sim.step()
  ids = torch.tensor([1, 2], device=DEVICE)
  reset_sim.reset(ids, scene.default_qpos.expand(2, -1), torch.zeros(2, reset_sim.qvel.shape[1], device=DEVICE))
  reset_sim.forward()
  assert torch.equal(reset_sim.qpos[ids], scene.default_qpos.expand(2, -1))
  assert torch.all(reset_sim.time[ids] == 0)
  for _ in range(10):
    reset_sim.step()
    twin_sim.step()
  others = torch.tensor([0, 3], device=DEVICE)
  assert torch.equal(reset_sim.qpos[others], twin_sim.qpos[others])
  assert torch.equal(reset_sim.qvel[others], twin_sim.qvel[others])
  assert not torch.equal(reset_sim.qpos[ids], twin_sim.qpos[ids])


def test_reset_takes_ids_of_any_integer_type_and_states_of_any_float_type():
  scene, sim = make_sim()
  slide(sim, [0.5, 1.0, 1.5, 2.0])
  for _ in range(5):
    sim.step()
  before = sim.qpos.clone()
  ids = torch.tensor([3], dtype=torch.int32)  # on the cpu, whatever the sim's device
  qpos = scene.default_qpos[None].double().cpu()
  sim.reset(ids, qpos, torch.zeros(1, sim.qvel.shape[1], dtype=torch.float64))
  assert torch.equal(sim.qpos[3], scene.default_qpos.to(sim.qpos))
  assert torch.equal(sim.qpos[:3], before[:3])


def test_per_world_friction_changes_only_that_world():
  scene, sim = make_sim(per_world_fields=("geom_friction",))
  _, baseline = make_sim(per_world_fields=("geom_friction",))
  # A contact uses the larger friction of its two geoms: make both slippery, in world 2 only.
  for geom in (scene["box"].geom_ids[0], scene.ground_geom_id):
    sim.model_field("geom_friction")[2, geom, 0] = 0.05
  for s in (sim, baseline):
    slide(s, [2.0, 2.0, 2.0, 2.0])
  for _ in range(40):
    sim.step()
    baseline.step()
  travelled = sim.qpos[:, 0]
  assert travelled[2] > travelled[0] + 0.2, "low friction world must slide further"
  same = torch.tensor([0, 1, 3], device=DEVICE)
  assert torch.equal(sim.qpos[same], baseline.qpos[same])


def test_shared_model_field_is_refused_for_randomization():
  _, sim = make_sim()
  with pytest.raises(KeyError, match="per_world_fields"):
    sim.model_field("geom_friction")


def test_faulty_worlds_flags_nonfinite_state_per_world():
  _, sim = make_sim()
  sim.qvel[3, 0] = float("nan")
  sim.step()
  nonfinite, overflow = sim.faulty_worlds()
  assert nonfinite.tolist() == [False, False, False, True]
  assert not overflow.any()


def _boxes_sim(nconmax: int, njmax: int) -> Simulation:
  """Two worlds of six boxes: resting on the ground in world 0, high in the air in world 1."""
  xml = "<mujoco><worldbody>" + "".join(
    f'<body name="b{i}" pos="{0.25 * i} 0 0.09"><freejoint/><geom type="box" size="0.1 0.1 0.1"/></body>'
    for i in range(6)
  ) + "</worldbody></mujoco>"
  boxes = EntityCfg(spec_fn=lambda: mujoco.MjSpec.from_string(xml))
  scene = Scene(SceneCfg(num_envs=2, entities={"boxes": boxes}), torch.device(DEVICE))
  sim = Simulation(scene.mj_model, SimCfg(timestep=0.005, nconmax=nconmax, njmax=njmax), 2, DEVICE, substeps=1)
  sim.qpos[1, 2::7] = 5.0
  sim.forward()
  return sim


def test_constraint_overflow_is_flagged_in_the_world_that_overflowed():
  sim = _boxes_sim(nconmax=64, njmax=8)  # 6 boxes x 4 corners x 4 pyramid rows >> 8 rows
  sim.step()
  _, overflow = sim.faulty_worlds()
  assert overflow.tolist() == [True, False]


def test_contact_pool_overflow_flags_every_world():
  # MuJoCo-Warp shares one contact pool (nconmax x nworld) between worlds: when it overflows, any
  # world may have lost contacts, so all are flagged (and the env resets them all).
  sim = _boxes_sim(nconmax=1, njmax=256)
  sim.step()
  _, overflow = sim.faulty_worlds()
  assert overflow.tolist() == [True, True]


def test_reset_checks_state_shapes():
  scene, sim = make_sim()
  with pytest.raises(ValueError, match="qpos"):
    sim.reset(torch.tensor([0], device=DEVICE), scene.default_qpos[None, :3], torch.zeros(1, sim.qvel.shape[1], device=DEVICE))


def test_contacts_view_reports_the_pairs_of_each_world():
  scene, sim = make_sim()
  sim.qpos[1, 2] = 3.0  # world 1: box in the air
  sim.forward()
  contacts = sim.contacts()
  worlds = set(contacts.world.tolist())
  assert worlds == {0, 2, 3}
  pair = {scene.ground_geom_id, int(scene["box"].geom_ids[0])}
  assert all(set(g) == pair for g in contacts.geom.tolist())
  assert torch.all(contacts.normal[:, 2] > 0.99)  # ground normal points up


def test_warp_starts_without_a_cuda_driver_warning_on_stderr():
  import subprocess
  import sys

  done = subprocess.run([sys.executable, "-c", "import coordex.sim.simulation as s; import warp; print(warp.is_cpu_available())"],
                        capture_output=True, text=True, check=True)
  assert done.stdout.strip() == "True"
  assert "CUDA warning" not in done.stderr and "Could not find or load" not in done.stderr
