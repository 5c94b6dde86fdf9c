"""The residual policies' action distribution: a learned std that a smooth bound keeps below max_std."""

from __future__ import annotations

import math

import pytest
import torch
from rsl_rl.modules import GaussianDistribution

from coordex.cli import train as train_cli
from coordex.envs import make_task_cfg
from coordex.policies.bounded_gaussian import BoundedGaussianDistribution, reparametrized_std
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
  plain = GaussianDistribution(5, init_std=1.0)
  with torch.no_grad():
    plain.std_param.copy_(torch.tensor([0.0, 0.1, 0.3, 0.37, 1.2]))  # rsl-rl floors a std of 0 at 1e-6
  dist = BoundedGaussianDistribution(5, init_std=0.22, max_std=0.37)
  dist.load_state_dict(plain.state_dict(), strict=True)
  dist.update(torch.zeros(1, 5))
  torch.testing.assert_close(dist.std[0], torch.tensor([1e-6, 0.1, 0.3, 0.99 * 0.37, 0.99 * 0.37]))
  assert "std_param" not in dict(dist.named_parameters()) and reparametrized_std(plain.state_dict(), dist)
  # and its own checkpoint round-trips exactly, with its bound
  again = BoundedGaussianDistribution(5, init_std=0.1, max_std=0.37)
  again.load_state_dict(dist.state_dict(), strict=True)
  again.update(torch.zeros(1, 5))
  assert torch.equal(again.std, dist.std) and not reparametrized_std(dist.state_dict(), again)
  with torch.no_grad():
    plain.std_param[0] = float("nan")
  with pytest.raises(RuntimeError, match="std_param: a plain Gaussian's std must be finite"):
    BoundedGaussianDistribution(5).load_state_dict(plain.state_dict())
  both = {**dist.state_dict(), "std_param": torch.full((5,), 0.2)}  # which std would it be? neither is guessed
  with pytest.raises(RuntimeError, match="std_param and std_logit: .* not both"):
    BoundedGaussianDistribution(5).load_state_dict(both)


def test_a_checkpoint_made_under_another_bound_keeps_its_std():
  dist = BoundedGaussianDistribution(2, init_std=0.3, max_std=0.37)
  wider = BoundedGaussianDistribution(2, init_std=0.1, max_std=0.5)
  wider.load_state_dict(dist.state_dict(), strict=True)
  narrower = BoundedGaussianDistribution(2, init_std=0.1, max_std=0.2)
  narrower.load_state_dict(dist.state_dict(), strict=True)
  for d in (wider, narrower):
    d.update(torch.zeros(1, 2))
  torch.testing.assert_close(wider.std[0], torch.tensor([0.3, 0.3]))
  torch.testing.assert_close(narrower.std[0], torch.tensor([0.99 * 0.2, 0.99 * 0.2]))
  assert wider.max_std == torch.tensor(0.5) and narrower.max_std == torch.tensor(0.2)


def test_a_run_trained_unbounded_continues_bounded_only_with_a_fresh_optimizer(tmp_path):
  fast = ["scene.num_envs=4", "agent.num_steps_per_env=4", "device=cpu", "onnx=false"]
  train_cli.main(["task=Cartpole", f"log_root={tmp_path / 'a'}", "agent.max_iterations=1", *fast])
  (run,) = (tmp_path / "a" / "Cartpole").iterdir()
  with pytest.raises(SystemExit, match=r"trained unbounded .* continue with init=.* or resume with agent.max_noise_std=None"):
    train_cli.main([f"resume={run}", "agent.max_iterations=2", "agent.max_noise_std=1.0", "onnx=false"])
  train_cli.main(["task=Cartpole", f"init={run}", f"log_root={tmp_path / 'b'}", "agent.max_iterations=1",
                  "agent.max_noise_std=1.0", *fast])
  (run_b,) = (tmp_path / "b" / "Cartpole").iterdir()
  actor = torch.load(run_b / "model_0.pt", weights_only=False)["actor_state_dict"]
  assert "distribution.std_logit" in actor and float(actor["distribution.max_std"]) == 1.0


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
