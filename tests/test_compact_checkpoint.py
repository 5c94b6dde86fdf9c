"""Compact checkpoints: int8 weight matrices expand back within half a quantization step, vectors and
normalizers exactly, no optimizer is kept; unreadable or foreign files are refused with their path."""

from __future__ import annotations

import pytest
import torch

from coordex.train.compact import COMPACT_KEY, CheckpointError, compact, read_checkpoint, save_compact


def _checkpoint() -> dict:
  gen = torch.Generator().manual_seed(0)
  actor = {"mlp.0.weight": torch.randn(256, 64, generator=gen), "mlp.0.bias": torch.randn(256, generator=gen),
           "obs_normalizer._mean": torch.randn(1, 64, generator=gen), "obs_normalizer.count": torch.tensor(5.0),
           "distribution.std_param": torch.rand(8, generator=gen)}
  critic = {"mlp.0.weight": 0.01 * torch.randn(128, 64, generator=gen), "mlp.0.bias": torch.zeros(128)}
  optimizer = {"state": {0: {"exp_avg": torch.randn(256, 64, generator=gen)}}, "param_groups": [{"lr": 1e-3}]}
  return {"actor_state_dict": actor, "critic_state_dict": critic, "optimizer_state_dict": optimizer,
          "iter": 12, "infos": None}


def test_compact_round_trip_keeps_weights_within_half_a_step_and_drops_the_optimizer(tmp_path):
  saved = _checkpoint()
  torch.save(saved, tmp_path / "model_12.pt")
  out = save_compact(tmp_path / "model_12.pt", tmp_path / "small" / "model_12.pt")
  assert out.stat().st_size < 0.4 * (tmp_path / "model_12.pt").stat().st_size
  loaded = read_checkpoint(out)
  assert "optimizer_state_dict" not in loaded and COMPACT_KEY not in loaded and loaded["iter"] == 12
  for name in ("actor_state_dict", "critic_state_dict"):
    for key, value in saved[name].items():
      got = loaded[name][key]
      assert got.dtype == torch.float32 and got.shape == value.shape, key
      if value.dim() == 2 and value.numel() > 1024:
        step = value.abs().amax(dim=1, keepdim=True) / 127
        assert torch.all((got - value).abs() <= 0.5 * step + 1e-7), key
        assert not torch.equal(got, value)  # really quantized
      else:
        assert torch.equal(got, value), key


def test_a_critic_only_compact_keeps_the_actor_exact(tmp_path):
  saved = _checkpoint()
  torch.save(saved, tmp_path / "model_12.pt")
  loaded = read_checkpoint(save_compact(tmp_path / "model_12.pt", tmp_path / "small.pt", only=("critic_state_dict",)))
  for key, value in saved["actor_state_dict"].items():
    assert torch.equal(loaded["actor_state_dict"][key], value), key
  weights = [k for k, v in saved["critic_state_dict"].items() if v.dim() == 2 and v.numel() > 1024]
  assert weights and all(not torch.equal(loaded["critic_state_dict"][k], saved["critic_state_dict"][k]) for k in weights)


def test_compact_of_a_compact_checkpoint_is_stable():
  once = read_checkpoint_from(compact(_checkpoint()))
  twice = read_checkpoint_from(compact(once))
  for key, value in once["actor_state_dict"].items():
    torch.testing.assert_close(twice["actor_state_dict"][key], value, atol=1e-6, rtol=0)


def read_checkpoint_from(saved: dict) -> dict:
  from coordex.train.compact import expand

  return expand({k: (dict(v) if isinstance(v, dict) else v) for k, v in saved.items()})


def test_unreadable_and_foreign_checkpoints_are_refused_with_their_path(tmp_path):
  good = tmp_path / "model_1.pt"
  torch.save(_checkpoint(), good)
  truncated = tmp_path / "model_2.pt"
  truncated.write_bytes(good.read_bytes()[:200])
  with pytest.raises(CheckpointError, match="model_2.pt: not a readable checkpoint"):
    read_checkpoint(truncated)
  foreign = tmp_path / "model_3.pt"
  torch.save({"weights": torch.zeros(3)}, foreign)
  with pytest.raises(CheckpointError, match=r"model_3.pt: not a coordex-train checkpoint .*\['weights'\]"):
    read_checkpoint(foreign)
  with pytest.raises(CheckpointError, match="no such checkpoint"):
    read_checkpoint(tmp_path / "model_4.pt")
