"""coordex.train.train_log: the learning curve of a run that was resumed."""

from __future__ import annotations

from pathlib import Path

from coordex.cli import train as train_cli
from coordex.train.train_log import INVOCATION_MARK, parse

STEPS = 100


def _report(iteration: int, steps: int, reward: float) -> str:
  return "\n".join([
    f"                          Learning iteration {iteration}/20000                           ",
    f"                            Total steps: {steps} ",
    f"                            Mean reward: {reward}",
    "                     Metrics/success: 0.5000",
    "    Curriculum/clip_window_from_s: 7.5000",
    "                         Iteration time: 1.90s",
  ])


def _log(*segments: tuple[range, float], marked: bool = True, steps: tuple[int, ...] | None = None) -> str:
  """One invocation per segment, each counting its steps from zero as rsl-rl does (`steps`: per
  iteration, per segment)."""
  out = []
  for s, (iterations, reward) in enumerate(segments):
    if marked:
      out.append(f"{INVOCATION_MARK} {iterations[0]}")
    per = steps[s] if steps else STEPS
    out += [_report(it, (k + 1) * per, reward) for k, it in enumerate(iterations)]
  return "\n".join(out)


def _cumulative(per_iteration: list[int]) -> list[float]:
  total, out = 0, []
  for n in per_iteration:
    total += n
    out.append(float(total))
  return out


def test_one_run_reads_each_iteration_once():
  rows = parse(_log((range(0, 5), 1.0)))
  assert [r["iteration"] for r in rows] == [0, 1, 2, 3, 4]
  assert [r["total_steps"] for r in rows] == [100, 200, 300, 400, 500]
  assert rows[-1]["success"] == 0.5 and rows[-1]["iteration_s"] == 1.9 and rows[-1]["clip_window_from_s"] == 7.5


def test_a_resume_from_an_earlier_checkpoint_replaces_the_iterations_after_it():
  # killed after iteration 7, resumed from the checkpoint of iteration 4
  for marked in (True, False):
    rows = parse(_log((range(0, 8), 1.0), (range(5, 9), 2.0), marked=marked))
    assert [r["iteration"] for r in rows] == list(range(9))
    assert [r["mean_reward"] for r in rows] == [1.0] * 5 + [2.0] * 4
    assert [r["total_steps"] for r in rows] == _cumulative([STEPS] * 9)


def test_a_resume_right_after_the_last_iteration_continues_the_step_count():
  for marked in (True, False):
    rows = parse(_log((range(0, 3), 1.0), (range(3, 5), 2.0), (range(5, 6), 3.0), marked=marked))
    assert [r["iteration"] for r in rows] == list(range(6))
    assert [r["total_steps"] for r in rows] == _cumulative([STEPS] * 6)


def test_marked_invocations_of_one_iteration_or_of_more_worlds_continue_the_step_count():
  rows = parse(_log((range(0, 1), 1.0), (range(1, 2), 1.0), (range(2, 4), 1.0)))  # one-iteration slices
  assert [r["total_steps"] for r in rows] == _cumulative([STEPS] * 4)
  rows = parse(_log((range(0, 3), 1.0), (range(3, 5), 2.0), steps=(100, 1000)))  # resumed on more worlds
  assert [r["total_steps"] for r in rows] == _cumulative([100] * 3 + [1000] * 2)


def test_coordex_train_marks_each_invocation_in_its_log(tmp_path):
  args = [f"log_root={tmp_path}", "scene.num_envs=4", "agent.num_steps_per_env=4", "device=cpu", "onnx=false"]
  train_cli.main(["task=Cartpole", "agent.max_iterations=2", *args])
  (run,) = tmp_path.glob("*/*")
  train_cli.main([f"resume={run}", "agent.max_iterations=4", *args[1:]])
  log = (Path(run) / "train.log").read_text()
  assert [line for line in log.splitlines() if line.startswith(INVOCATION_MARK)] == [
    f"{INVOCATION_MARK} 0", f"{INVOCATION_MARK} 2"]
  rows = parse(log)
  assert [r["iteration"] for r in rows] == [0, 1, 2, 3]
  assert all(1e-5 <= r["learning_rate"] <= 1e-2 for r in rows), rows  # rsl-rl's adaptive range
  assert [r["total_steps"] for r in rows] == _cumulative([16] * 4)
