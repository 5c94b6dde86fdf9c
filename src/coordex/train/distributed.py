"""Multi-GPU runs under torchrun: one process per GPU, rank-0 writes, per-rank seeds.

rsl-rl 5.5 reads WORLD_SIZE / RANK / LOCAL_RANK itself, all-reduces the gradients and keeps its
logger silent on ranks other than 0; this module makes the rest of a coordex run agree with it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class RankInfo:
  world_size: int = 1
  rank: int = 0
  local_rank: int = 0

  @property
  def distributed(self) -> bool:
    return self.world_size > 1

  @property
  def is_main(self) -> bool:
    """The process that writes logs, run files and checkpoints."""
    return self.rank == 0


def rank_info(environ: Mapping[str, str] = os.environ) -> RankInfo:
  """Read torchrun's variables; a plain launch is rank 0 of 1."""
  try:
    info = RankInfo(
      world_size=int(environ.get("WORLD_SIZE", "1")),
      rank=int(environ.get("RANK", "0")),
      local_rank=int(environ.get("LOCAL_RANK", "0")),
    )
  except ValueError:
    raise ValueError("WORLD_SIZE, RANK and LOCAL_RANK must be integers (as torchrun sets them)") from None
  if not 0 <= info.rank < info.world_size or info.local_rank < 0:
    raise ValueError(f"inconsistent torchrun ranks: rank {info.rank}, local rank {info.local_rank} of {info.world_size}")
  return info


def rank_device(info: RankInfo, requested: str | None) -> str | None:
  """Each rank simulates on its own GPU, cuda:LOCAL_RANK; a distributed run cannot use the cpu."""
  if not info.distributed:
    return requested
  expected = f"cuda:{info.local_rank}"
  if requested not in (None, "cuda", expected):
    raise ValueError(
      f"device={requested!r} under torchrun: rank {info.rank} runs on its own GPU {expected}; "
      "leave device unset (or device=cuda)"
    )
  return expected


def rank_seed(seed: int, info: RankInfo) -> int:
  """Different seeds per rank, so the ranks' worlds do not replay the same randomization."""
  return seed + info.rank
