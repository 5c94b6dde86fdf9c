"""Read rsl-rl's per-iteration report (a run's train.log): one row per learning iteration with total
steps, steps/s, mean reward, mean episode length, iteration time, the learning rate (which coordex-train
adds to rsl-rl's report), every `Metrics/...` and `Curriculum/...` entry and every loss a distillation reports
(`Mean action loss` -> action_loss).

A resumed run appends to the same train.log, starting again after the checkpoint it loaded, which may
be older than the last iteration logged (a run killed between saves). Each invocation of coordex-train
marks where its reports begin (INVOCATION_MARK). Its report of iteration N replaces the earlier
reports of N and later, and since rsl-rl counts the steps of each invocation from zero, its total
steps continue from those of the last iteration before N. Logs written before the mark existed are
split where the step count falls."""

from __future__ import annotations

import re

INVOCATION_MARK = "coordex-train: reports from iteration"

_HEADER = re.compile(r"Learning iteration (\d+)/\d+")
_LOSS = re.compile(r"Mean (\w+) loss")
_FIELDS = {
  "Total steps": "total_steps",
  "Steps per second": "steps_per_s",
  "Mean reward": "mean_reward",
  "Mean episode length": "mean_episode_length",
  "Iteration time": "iteration_s",
  "Learning rate": "learning_rate",
}


_PREFIXES = ("Metrics/", "Curriculum/")
"""Reported entries kept under their name without the prefix (e.g. Curriculum/clip_window_from_s)."""


def _steps_before(rows: list[dict[str, float]]) -> float:
  """The total steps of the last row that reported them (0 if none did)."""
  return next((r["total_steps"] for r in reversed(rows) if "total_steps" in r), 0.0)


def parse(text: str) -> list[dict[str, float]]:
  rows: list[dict[str, float]] = []
  marked = INVOCATION_MARK in text
  new_invocation = False
  step_offset = raw_steps = 0.0
  for line in text.splitlines():
    if line.startswith(INVOCATION_MARK):
      new_invocation = True
      continue
    header = _HEADER.search(line)
    if header:
      iteration = int(header.group(1))
      if rows and iteration <= rows[-1]["iteration"]:
        rows = [r for r in rows if r["iteration"] < iteration]
      if new_invocation:
        step_offset, new_invocation = _steps_before(rows), False
      rows.append({"iteration": iteration})
      continue
    if not rows or ":" not in line:
      continue
    key, value = (part.strip() for part in line.split(":", 1))
    loss = _LOSS.fullmatch(key)
    name = _FIELDS.get(key) or next((key.removeprefix(p) for p in _PREFIXES if key.startswith(p)), None)
    if loss:
      name = f"{loss.group(1)}_loss"
    if name:
      try:
        number = float(value.rstrip("s"))
      except ValueError:
        continue
      if name == "total_steps":
        if not marked and number < raw_steps:  # an unmarked log: a new invocation counted from zero again
          step_offset = _steps_before(rows[:-1])
        raw_steps, number = number, number + step_offset
      rows[-1][name] = number
  return rows
