"""Per-world randomization events change only the worlds they are applied to."""

from __future__ import annotations

import torch

from coordex import mdp
from coordex.envs import ManagerBasedRlEnv, make_task_cfg


def make_env(per_world_fields: tuple[str, ...]) -> ManagerBasedRlEnv:
  cfg = make_task_cfg("Cartpole")
  cfg.scene.num_envs = 4
  cfg.device = "cpu"
  cfg.sim.per_world_fields = per_world_fields
  return ManagerBasedRlEnv(cfg)


def test_body_mass_scaling_updates_derived_quantities_per_world():
  env = make_env(("body_mass",))
  cart = env.scene["cartpole"].body_ids[env.scene["cartpole"].find_bodies("cart")[0]]
  subtree_before = env.sim.model_field("body_subtreemass").clone()
  mdp.randomize_body_mass(env, torch.tensor([1]), scale_range=(3.0, 3.0), entity="cartpole", body_names=("cart",))
  mass = env.sim.model_field("body_mass")
  assert mass[1, cart].item() == torch.tensor(3.0).item()
  assert mass[0, cart].item() == 1.0 and mass[2, cart].item() == 1.0
  subtree = env.sim.model_field("body_subtreemass")
  assert subtree[1, cart].item() > subtree_before[1, cart].item() + 1.9  # set_const propagated the change
  assert torch.equal(subtree[[0, 2, 3]], subtree_before[[0, 2, 3]])


def test_heavier_cart_moves_less_under_the_same_push():
  env = make_env(("body_mass",))
  mdp.randomize_body_mass(env, torch.tensor([2]), scale_range=(5.0, 5.0), entity="cartpole", body_names=("cart",))
  env.sim.qpos.zero_()  # same start everywhere (reset events made the worlds differ)
  env.sim.qvel.zero_()
  env.sim.ctrl.zero_()
  env.sim.forward()
  env.sim.qfrc_applied[:, env.scene["cartpole"].joint_dof_adr[0]] = 20.0
  for _ in range(3):
    env.sim.step()
  slider = env.sim.qvel[:, env.scene["cartpole"].joint_dof_adr[0]]
  assert slider[2] < 0.5 * slider[0]
  assert torch.equal(slider[0], slider[1]) and torch.equal(slider[0], slider[3])


def test_actuator_gain_randomization_scales_kp_and_kd_per_world():
  env = make_env(("actuator_gainprm", "actuator_biasprm"))
  gain = env.sim.model_field("actuator_gainprm")
  bias = env.sim.model_field("actuator_biasprm")
  kp0, kd0 = gain[0, 0, 0].item(), -bias[0, 0, 2].item()
  mdp.randomize_actuator_gains(env, torch.tensor([3]), (2.0, 2.0), (0.5, 0.5), entity="cartpole")
  assert gain[3, 0, 0].item() == 2 * kp0 and bias[3, 0, 1].item() == -2 * kp0
  assert abs(-bias[3, 0, 2].item() - 0.5 * kd0) < 1e-6
  assert gain[0, 0, 0].item() == kp0 and gain[2, 0, 0].item() == kp0


def test_joint_default_offset_moves_the_action_zero_of_one_world():
  env = make_env(())
  mdp.randomize_joint_default_offset(env, torch.tensor([1]), (0.2, 0.2), entity="cartpole", joint_names=("slider",))
  env.step(torch.zeros(4, 1))
  ctrl = env.sim.ctrl[:, env.scene["cartpole"].actuator_ids[0]]
  assert torch.allclose(ctrl, torch.tensor([0.0, 0.2, 0.0, 0.0]))
  obs = env.observation_manager.compute_group("critic")
  # joint_pos_rel is relative to the moved zero: world 1 reads its slider 0.2 lower than its neighbours.
  assert obs[1, 0] < obs[0, 0] - 0.15
