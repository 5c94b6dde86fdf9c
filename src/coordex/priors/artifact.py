"""Prior artifacts: the frozen prior and decoder of a distilled student, in a folder later tasks load.

A folder holds `prior.pt` (the prior and decoder weights, the normalizer statistics of the prior's
input) and `prior.json`, which says what the prior consumes and produces. A shipped prior stores its
weight matrices as int8 with row scales (`compact_prior`, coordex.utils.quantize); loading expands them.

    input_layout   [[term, width], ...] of the observation group it reads, in order (e.g. the body
                   prior's 5-frame history: base_ang_vel 15, joint_pos 145, joint_vel 145, actions 145)
    latent_dim     width of z (the residual a task adds to the prior mean)
    joint_names    the decoder's outputs, in order
    action_scale   target = default joint position + action_scale * decoded, per joint
    clip_to_joint_range   whether the teacher kept its targets inside the joint ranges
    default_joint_pos     the teacher robot's default pose of those joints (the offset of the
                   targets, and what its joint-position inputs were relative to)
    networks       hidden widths, activation, log-variance clamp
    source         the distillation run, checkpoint and iteration it came from

`LatentPrior` rebuilds both networks on any device, frozen: no parameter takes gradients.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from rsl_rl.modules import MLP

from coordex.utils.quantize import dequantize_state, quantize_state

WEIGHTS_FILE = "prior.pt"
SPEC_FILE = "prior.json"
_NETWORKS = ("prior", "decoder")
_PACKED = "int8"


class PriorArtifactError(ValueError):
  """A prior folder that is missing, unreadable or does not fit the env; the message says which."""


@dataclass
class PriorSpec:
  input_layout: list[tuple[str, int]]
  latent_dim: int
  joint_names: list[str]
  action_scale: list[float]
  clip_to_joint_range: bool
  default_joint_pos: list[float]
  hidden_dims: list[int]
  activation: str
  logvar_range: tuple[float, float]
  source: dict[str, Any]

  @property
  def input_dim(self) -> int:
    return sum(width for _, width in self.input_layout)

  def to_json(self) -> str:
    return json.dumps({
      "input_layout": [list(t) for t in self.input_layout], "latent_dim": self.latent_dim,
      "joint_names": self.joint_names, "action_scale": self.action_scale,
      "clip_to_joint_range": self.clip_to_joint_range, "default_joint_pos": self.default_joint_pos,
      "networks": {"hidden_dims": self.hidden_dims, "activation": self.activation, "logvar_range": list(self.logvar_range)},
      "source": self.source,
    }, indent=2)

  @classmethod
  def from_json(cls, text: str) -> PriorSpec:
    d = json.loads(text)
    net = d["networks"]
    return cls([(str(n), int(w)) for n, w in d["input_layout"]], int(d["latent_dim"]), list(d["joint_names"]),
               [float(s) for s in d["action_scale"]], bool(d["clip_to_joint_range"]),
               [float(q) for q in d["default_joint_pos"]],
               [int(h) for h in net["hidden_dims"]], str(net["activation"]),
               (float(net["logvar_range"][0]), float(net["logvar_range"][1])), dict(d.get("source", {})))


class LatentPrior(nn.Module):
  """The frozen prior p(z | proprioception) and decoder D(proprioception, z)."""

  def __init__(self, spec: PriorSpec):
    super().__init__()
    self.spec = spec
    n, z, j = spec.input_dim, spec.latent_dim, len(spec.joint_names)
    self.prior = MLP(n, 2 * z, spec.hidden_dims, spec.activation)
    self.decoder = MLP(n + z, j, spec.hidden_dims, spec.activation)
    self.register_buffer("obs_mean", torch.zeros(n))
    self.register_buffer("obs_std", torch.ones(n))
    self.requires_grad_(False)
    self.eval()

  def normalize(self, obs: torch.Tensor) -> torch.Tensor:
    return (obs - self.obs_mean) / self.obs_std

  def prior_mean(self, prop: torch.Tensor) -> torch.Tensor:
    """Mean of p(z | prop) for already normalized prop."""
    return self.prior(prop)[:, : self.spec.latent_dim]

  def forward(self, obs: torch.Tensor, residual: torch.Tensor | None = None) -> torch.Tensor:
    """Decoded actions (N, joints) at z = prior mean + residual, from the raw prior-input observation."""
    prop = self.normalize(obs)
    z = self.prior_mean(prop)
    if residual is not None:
      z = z + residual
    return self.decode(prop, z)

  def decode(self, prop: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """Decoded actions (N, joints) at latent z, for already normalized prop."""
    return self.decoder(torch.cat([prop, z], dim=-1))


def export_prior(student: nn.Module, out: str | Path, spec: PriorSpec) -> Path:
  """Write the prior and decoder of a LatentVae student (and its prior-input normalizer) to `out`."""
  out = Path(out)
  out.mkdir(parents=True, exist_ok=True)
  cols = student.prior_columns.cpu()
  norm = student.obs_normalizer
  if hasattr(norm, "_mean"):
    mean, std = norm._mean.reshape(-1)[cols].cpu(), norm._std.reshape(-1)[cols].cpu() + norm.eps
  else:
    mean, std = torch.zeros(cols.numel()), torch.ones(cols.numel())
  if mean.numel() != spec.input_dim:
    raise PriorArtifactError(f"the student's prior reads {mean.numel()} values but the layout {spec.input_layout} "
                             f"sums to {spec.input_dim}")
  weights = {
    "prior": {k: v.cpu() for k, v in student.prior.state_dict().items()},
    "decoder": {k: v.cpu() for k, v in student.decoder.state_dict().items()},
    "obs_mean": mean, "obs_std": std,
  }
  tmp = out / (WEIGHTS_FILE + ".tmp")
  torch.save(weights, tmp)
  tmp.replace(out / WEIGHTS_FILE)
  (out / SPEC_FILE).write_text(spec.to_json())
  return out


def load_prior(path: str | Path, device: str | torch.device = "cpu") -> LatentPrior:
  """The frozen LatentPrior of a prior folder, on `device`."""
  path = Path(path)
  spec_file, weights_file = path / SPEC_FILE, path / WEIGHTS_FILE
  if not spec_file.is_file() or not weights_file.is_file():
    raise PriorArtifactError(f"{path}: not a prior folder (it needs {SPEC_FILE} and {WEIGHTS_FILE}, "
                             "written when a distillation run ends)")
  try:
    spec = PriorSpec.from_json(spec_file.read_text())
    weights = torch.load(weights_file, map_location="cpu", weights_only=True)
    packed = weights.pop(_PACKED, {})
    for name in _NETWORKS:
      weights[name] = dequantize_state(weights[name], packed.get(name, {}))
  except (KeyError, ValueError, TypeError, RuntimeError) as err:
    raise PriorArtifactError(f"{path}: unreadable prior ({err})") from None
  model = LatentPrior(spec)
  try:
    model.prior.load_state_dict(weights["prior"])
    model.decoder.load_state_dict(weights["decoder"])
    model.obs_mean.copy_(weights["obs_mean"])
    model.obs_std.copy_(weights["obs_std"])
  except (KeyError, RuntimeError) as err:
    raise PriorArtifactError(f"{path}: {WEIGHTS_FILE} does not match {SPEC_FILE} ({err})") from None
  return model.to(device)


def compact_prior(path: str | Path, out: str | Path) -> Path:
  """Copy the prior folder `path` to `out` with int8 weight matrices (a quarter of the size); `out` may
  be `path`. The prior's spec is copied unchanged."""
  path, out = Path(path), Path(out)
  load_prior(path)  # refuses a broken folder before anything is written
  weights = torch.load(path / WEIGHTS_FILE, map_location="cpu", weights_only=True)
  packed = weights.pop(_PACKED, {})
  for name in _NETWORKS:
    weights[name], packed[name] = quantize_state(dequantize_state(weights[name], packed.get(name, {})))
  weights[_PACKED] = packed
  spec = (path / SPEC_FILE).read_text()
  out.mkdir(parents=True, exist_ok=True)
  tmp = out / (WEIGHTS_FILE + ".tmp")
  torch.save(weights, tmp)
  tmp.replace(out / WEIGHTS_FILE)
  (out / SPEC_FILE).write_text(spec)
  return out
