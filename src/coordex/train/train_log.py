"""Read rsl-rl's per-iteration report (a run's train.log): one row per learning iteration with total
steps, steps/s, mean reward, mean episode length, iteration time, every `Metrics/...` entry and every
loss a distillation reports (`Mean action loss` -> action_loss)."""

from __future__ import annotations

import re

_HEADER = re.compile(r"Learning iteration (\d+)/\d+")
_LOSS = re.compile(r"Mean (\w+) loss")
_FIELDS = {
  "Total steps": "total_steps",
  "Steps per second": "steps_per_s",
  "Mean reward": "mean_reward",
  "Mean episode length": "mean_episode_length",
  "Iteration time": "iteration_s",
}


def parse(text: str) -> list[dict[str, float]]:
  rows: list[dict[str, float]] = []
  for line in text.splitlines():
    header = _HEADER.search(line)
    if header:
      rows.append({"iteration": int(header.group(1))})
      continue
    if not rows or ":" not in line:
      continue
    key, value = (part.strip() for part in line.split(":", 1))
    loss = _LOSS.fullmatch(key)
    name = _FIELDS.get(key) or (key.removeprefix("Metrics/") if key.startswith("Metrics/") else None)
    if loss:
      name = f"{loss.group(1)}_loss"
    if name:
      try:
        rows[-1][name] = float(value.rstrip("s"))
      except ValueError:
        pass
  return rows
