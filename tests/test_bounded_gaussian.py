"""The residual policies' action distribution: a learned std that a smooth bound keeps below max_std."""

from __future__ import annotations

import math

import pytest
import torch
from rsl_rl.modules import GaussianDistribution

from coordex.envs import make_task_cfg
from coordex.policies.bounded_gaussian import BoundedGaussianDistribution
from coordex.train.agent_cfg import BOUNDED_GAUSSIAN, PpoRunnerCfg


def test_it_starts_at_init_std_and_no_gradient_step_carries_it_past_the_bound():
  dist = BoundedGaussianDistribution(3, init_std=0.22, max_std=0.37)
  dist.update(torch.zeros(5, 3))
  torch.testing.assert_close(dist.std, torch.full((5, 3), 0.22))
  optim = torch.optim.Adam(dist.parameters(), lr=0.02)
  for _ in range(200):  # the entropy bonus alone: it pushes the std up without end
    dist.update(torch.zeros(5, 3))
    optim.zero_grad()
    (-dist.entropy.mean()).backward()
    optim.step()
  dist.update(torch.zeros(5, 3))
  assert (dist.std < 0.37).all() and (dist.std > 0.34).all()
  for _ in range(600):  # and it comes back when the loss asks for less noise, which a clamp would not allow
    dist.update(torch.zeros(5, 3))
    optim.zero_grad()
    dist.entropy.mean().backward()
    optim.step()
  dist.update(torch.zeros(5, 3))
  assert (dist.std < 0.1).all()


def test_a_plain_gaussian_checkpoint_loads_with_its_std_kept_inside_the_bound():
  plain = GaussianDistribution(4, init_std=1.0)
  with torch.no_grad():
    plain.std_param.copy_(torch.tensor([0.1, 0.3, 0.37, 1.2]))
  dist = BoundedGaussianDistribution(4, init_std=0.22, max_std=0.37)
  dist.load_state_dict(plain.state_dict(), strict=True)
  dist.update(torch.zeros(1, 4))
  torch.testing.assert_close(dist.std[0], torch.tensor([0.1, 0.3, 0.99 * 0.37, 0.99 * 0.37]))
  assert "std_param" not in dict(dist.named_parameters())
  # and its own checkpoint round-trips exactly
  again = BoundedGaussianDistribution(4, init_std=0.1, max_std=0.37)
  again.load_state_dict(dist.state_dict(), strict=True)
  again.update(torch.zeros(1, 4))
  assert torch.equal(again.std, dist.std)


def test_bad_bounds_are_refused_with_what_would_do():
  with pytest.raises(ValueError, match=r"init_std=0.5 must lie in \(0, max_std=0.37\)"):
    BoundedGaussianDistribution(2, init_std=0.5, max_std=0.37)
  with pytest.raises(ValueError, match="agent.max_noise_std=0.2: must exceed agent.init_noise_std=0.22"):
    PpoRunnerCfg(init_noise_std=0.22, max_noise_std=0.2)


def test_the_residual_tasks_bound_their_actor_std_and_the_critic_has_no_distribution():
  for task in ("WalkGrab", "OpenFridge", "WalkPickTurn"):
    cfg = make_task_cfg(task).agent.to_rsl_rl()
    assert cfg["actor"]["distribution_cfg"] == {"class_name": BOUNDED_GAUSSIAN, "init_std": 0.22, "max_std": math.exp(-1.0)}
    assert "distribution_cfg" not in cfg["critic"]
  # the stages that train without priors keep rsl-rl's distribution
  assert make_task_cfg("G1Velocity").agent.to_rsl_rl()["actor"]["distribution_cfg"]["class_name"] == "GaussianDistribution"
