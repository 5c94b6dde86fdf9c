"""Distillation of a frozen teacher into the latent student (LatentVae), on rsl-rl's Distillation.

What rsl-rl's Distillation already does and is kept: the student acts in the rollouts (DAgger), the
frozen teacher labels every step (`privileged_actions`), the student's normalizer is updated once
per update from the rollout, checkpoints and loading (a PPO checkpoint gives the teacher).

What this subclass changes, in `update`:

- **Loss** per timestep batch (all worlds of one rollout step):
  lambda_a * mean ||a - a_teacher||^2 + lambda_s * mean ||mu_t - mu_{t-1}||^2 + lambda_kl * mean KL(q || p),
  squared norms summed over action or latent dimensions, means over worlds. The smoothness pairs
  are consecutive steps of the same world, masked where the earlier step ended an episode (and not
  formed across the start of an epoch).
- **Batch accounting**: rollout steps x epochs batches are taken `gradient_length` at a time, each
  group's mean loss one optimizer step; a last, shorter group is stepped too, so every batch is
  backpropagated (rsl-rl sums a group and drops the remainder, warning about it). Optimizer steps and
  batches per update are logged.
- **KL annealing**: lambda_kl moves linearly from `kl_weight[0]` to `kl_weight[1]` between updates
  `kl_anneal_updates[0]` and `kl_anneal_updates[1]` (body: 1e-3 -> 1e-4 over 15k-20k; hand:
  1e-2 -> 1e-3 over 15k-25k). The update count is saved in the checkpoint, so resumed runs continue
  the schedule.
"""

from __future__ import annotations

import warnings

import torch
from torch import nn

from rsl_rl.algorithms import Distillation

from coordex.priors.latent_vae import LatentVae


def kl_weight_at(update: int, weights: tuple[float, float], updates: tuple[int, int]) -> float:
  """The annealed KL weight after `update` updates: weights[0] before updates[0], weights[1] after
  updates[1], linear in between."""
  (w0, w1), (u0, u1) = weights, updates
  if update <= u0:
    return float(w0)
  if update >= u1:
    return float(w1)
  return float(w0 + (w1 - w0) * (update - u0) / (u1 - u0))


def gradient_groups(num_batches: int, gradient_length: int) -> list[int]:
  """Sizes of the consecutive batch groups that each make one optimizer step (all batches used)."""
  full, rest = divmod(num_batches, gradient_length)
  return [gradient_length] * full + ([rest] if rest else [])


def smoothness(mu: torch.Tensor, mu_prev: torch.Tensor | None, prev_dones: torch.Tensor | None) -> torch.Tensor:
  """Mean ||mu_t - mu_{t-1}||^2 over worlds whose previous step did not end an episode (0 without a pair)."""
  if mu_prev is None:
    return mu.new_zeros(())
  valid = (prev_dones.view(-1) == 0).float()
  per_world = torch.sum((mu - mu_prev) ** 2, dim=-1)
  return torch.sum(per_world * valid) / valid.sum().clamp(min=1.0)


class VaeDistillation(Distillation):
  student: LatentVae

  def __init__(
    self,
    student: LatentVae,
    teacher: nn.Module,
    storage,
    action_weight: float = 1.0,
    smoothness_weight: float = 0.005,
    kl_weight: tuple[float, float] | list[float] = (1.0e-3, 1.0e-4),
    kl_anneal_updates: tuple[int, int] | list[int] = (15000, 20000),
    **kwargs,
  ) -> None:
    if not isinstance(student, LatentVae):
      raise TypeError(f"VaeDistillation trains a LatentVae student, got {type(student).__name__}")
    if kl_anneal_updates[1] < kl_anneal_updates[0]:
      raise ValueError(f"kl_anneal_updates {tuple(kl_anneal_updates)} must be (start, end) with start <= end")
    with warnings.catch_warnings():
      # rsl-rl warns that a remainder of batches is never backpropagated; update() here steps it.
      warnings.filterwarnings("ignore", message=".*never backpropagated.*")
      super().__init__(student, teacher, storage, **kwargs)
    self.action_weight = float(action_weight)
    self.smoothness_weight = float(smoothness_weight)
    self.kl_weights = (float(kl_weight[0]), float(kl_weight[1]))
    self.kl_anneal_updates = (int(kl_anneal_updates[0]), int(kl_anneal_updates[1]))

  @property
  def kl_weight(self) -> float:
    return kl_weight_at(self.num_updates, self.kl_weights, self.kl_anneal_updates)

  def update(self) -> dict[str, float]:
    lam_kl = self.kl_weight
    self.num_updates += 1
    batches = self.num_learning_epochs * self.storage.num_transitions_per_env
    groups = gradient_groups(batches, self.gradient_length)
    sums = {"action": 0.0, "smoothness": 0.0, "kl": 0.0}
    group_iter = iter(groups)
    group_size, in_group, loss = next(group_iter), 0, 0.0
    steps = 0
    for _ in range(self.num_learning_epochs):
      mu_prev, prev_dones = None, None
      for batch in self.storage.generator():
        out = self.student.distill(batch.observations)
        action = torch.sum((out.action - batch.privileged_actions) ** 2, dim=-1).mean()
        smooth = smoothness(out.mu_q, mu_prev, prev_dones)
        kl = out.kl().mean()
        loss = loss + self.action_weight * action + self.smoothness_weight * smooth + lam_kl * kl
        sums["action"] += action.item()
        sums["smoothness"] += smooth.item()
        sums["kl"] += kl.item()
        mu_prev, prev_dones = out.mu_q, batch.dones
        in_group += 1
        if in_group == group_size:
          self.optimizer.zero_grad()
          (loss / group_size).backward()
          if self.is_multi_gpu:
            self.reduce_parameters()
          if self.max_grad_norm:
            nn.utils.clip_grad_norm_(self.student.parameters(), self.max_grad_norm)
          self.optimizer.step()
          steps += 1
          mu_prev = mu_prev.detach()
          loss, in_group = 0.0, 0
          group_size = next(group_iter, 0)
    assert steps == len(groups), f"{steps} optimizer steps for {len(groups)} batch groups"
    self.student.update_normalization(self.storage.observations.flatten(0, 1))
    self.storage.clear()
    out = {k: v / batches for k, v in sums.items()}
    out.update(kl_weight=lam_kl, optimizer_steps=float(steps), batches=float(batches))
    return out

  def save(self) -> dict:
    saved = super().save()
    saved["num_updates"] = self.num_updates
    return saved

  def load(self, loaded_dict: dict, load_cfg: dict | None, strict: bool) -> bool:
    resumed = super().load(loaded_dict, load_cfg, strict)
    if "student_state_dict" in loaded_dict and (load_cfg is None or load_cfg.get("iteration")):
      self.num_updates = int(loaded_dict.get("num_updates", 0))
    return resumed

