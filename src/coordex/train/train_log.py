"""Read rsl-rl's per-iteration report (a run's train.log): one row per learning iteration with total
steps, steps/s, mean reward, mean episode length, iteration time, every `Metrics/...` entry and every
loss a distillation reports (`Mean action loss` -> action_loss).

A resumed run appends to the same train.log, starting again after the checkpoint it loaded: its report
of iteration N replaces the earlier reports of N and later, and since rsl-rl counts the steps of each
invocation from zero, its total steps continue from those of iteration N - 1."""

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
  step_offset = raw_steps = 0.0
  for line in text.splitlines():
    header = _HEADER.search(line)
    if header:
      iteration = int(header.group(1))
      if rows and iteration <= rows[-1]["iteration"]:
        rows = [r for r in rows if r["iteration"] < iteration]
      rows.append({"iteration": iteration})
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
        number = float(value.rstrip("s"))
      except ValueError:
        continue
      if name == "total_steps":
        if number < raw_steps:  # a new invocation: rsl-rl counted from zero again
          step_offset = rows[-2].get("total_steps", 0.0) if len(rows) > 1 else 0.0
        raw_steps, number = number, number + step_offset
      rows[-1][name] = number
  return rows
