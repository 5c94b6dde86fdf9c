"""Turn rsl-rl's per-iteration report (a run's train.log) into a CSV learning curve.

    python tools/learning_curve.py logs/g1_velocity/<run>/train.log out.csv [--every 10]

Columns: iteration, total steps, steps/s, mean reward, mean episode length, iteration time, and
every `Metrics/...` entry (e.g. base_velocity/error_vel_xy).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from coordex.train.train_log import parse

def write_curve(rows: list[dict[str, float]], out: str, every: int) -> int:
  """Write every `every`th row (and the last) as CSV; returns how many were kept."""
  kept = [r for i, r in enumerate(rows) if i % every == 0 or i == len(rows) - 1]
  columns = list(dict.fromkeys(k for r in kept for k in r))
  with open(out, "w", newline="") as f:
    writer = csv.DictWriter(f, fieldnames=columns)
    writer.writeheader()
    writer.writerows(kept)
  return len(kept)


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("log")
  parser.add_argument("out")
  parser.add_argument("--every", type=int, default=10, help="keep every Nth iteration (and the last)")
  args = parser.parse_args()
  if not Path(args.log).is_file():
    parser.error(f"{args.log} is no file; give a coordex-train train.log")
  if args.every < 1:
    parser.error(f"--every {args.every}: must be at least 1")
  with open(args.log) as f:
    rows = parse(f.read())
  if not rows:
    raise SystemExit(f"error: no 'Learning iteration' reports in {args.log}; give a coordex-train train.log")
  kept = write_curve(rows, args.out, args.every)
  print(f"{kept} of {len(rows)} iterations -> {args.out}")


if __name__ == "__main__":
  main()
