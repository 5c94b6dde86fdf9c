"""coordex.train.train_log: the learning curve of a run that was resumed."""

from __future__ import annotations

from coordex.train.train_log import parse

STEPS = 100


def _report(iteration: int, steps: int, reward: float) -> str:
  return "\n".join([
    f"                          Learning iteration {iteration}/20000                           ",
    f"                            Total steps: {steps} ",
    f"                            Mean reward: {reward}",
    "                     Metrics/success: 0.5000",
    "                         Iteration time: 1.90s",
  ])


def _log(*segments: tuple[range, float]) -> str:
  """One invocation per segment, each counting its steps from zero as rsl-rl does."""
  out = []
  for iterations, reward in segments:
    out += [_report(it, (k + 1) * STEPS, reward) for k, it in enumerate(iterations)]
  return "\n".join(out)


def test_one_run_reads_each_iteration_once():
  rows = parse(_log((range(0, 5), 1.0)))
  assert [r["iteration"] for r in rows] == [0, 1, 2, 3, 4]
  assert [r["total_steps"] for r in rows] == [100, 200, 300, 400, 500]
  assert rows[-1]["success"] == 0.5 and rows[-1]["iteration_s"] == 1.9


def test_a_resume_from_an_earlier_checkpoint_replaces_the_iterations_after_it():
  # killed after iteration 7, resumed from the checkpoint of iteration 4
  rows = parse(_log((range(0, 8), 1.0), (range(5, 9), 2.0)))
  assert [r["iteration"] for r in rows] == list(range(9))
  assert [r["mean_reward"] for r in rows] == [1.0] * 5 + [2.0] * 4
  assert [r["total_steps"] for r in rows] == [STEPS * (i + 1) for i in range(9)]


def test_a_resume_right_after_the_last_iteration_continues_the_step_count():
  rows = parse(_log((range(0, 3), 1.0), (range(3, 5), 2.0), (range(5, 6), 3.0)))
  assert [r["iteration"] for r in rows] == list(range(6))
  assert [r["total_steps"] for r in rows] == [STEPS * (i + 1) for i in range(6)]
