"""Where observation groups sit in the vector a model makes by concatenating its groups in order."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict


def group_columns(obs: TensorDict, groups: Sequence[str], selected: Sequence[str]) -> torch.Tensor:
  """Column indices, in the concatenation of `groups` (in that order), of the groups `selected`, in
  `selected`'s order (an empty selection gives an empty index)."""
  start, cols = 0, {}
  for g in groups:
    width = int(obs[g].shape[-1])
    cols[g] = torch.arange(start, start + width)
    start += width
  return torch.cat([cols[g] for g in selected]) if selected else torch.zeros(0, dtype=torch.long)
