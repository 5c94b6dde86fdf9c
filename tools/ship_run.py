"""Put a training run's latest checkpoint into assets/ in the compact form (coordex.train.compact).

    python tools/ship_run.py logs/body_tracking/<run> assets/policies/body_tracking [--every 10]

Writes model_<it>.pt (int8 weight matrices, no optimizer), its policy as policy.onnx (exported from
that compact checkpoint, so the two act alike; --no-onnx leaves it out), the run's task.json and
config.json, and learning_curve.csv (every Nth iteration of train.log). Any older model_*.pt in the destination is
removed, so the folder holds one checkpoint. Continue training from it with
`coordex-train task=<task> init=<destination>`; play and evaluate it like any run. A distillation
run's prior folder is copied as <destination>/prior, its weight matrices int8 too; --prior-only
leaves the distillation checkpoint out (the prior is what later tasks load). --actor-only leaves the critic
out of a finished stage, whose users read only its policy. A tracking teacher ships with --actor-only
--no-onnx: it is distilled, not deployed.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from learning_curve import write_curve  # noqa: E402

from coordex.train.checkpoint import CONFIG_FILE, RUN_FILE, latest_checkpoint  # noqa: E402
from coordex.priors.artifact import compact_prior  # noqa: E402
from coordex.train.compact import CheckpointError, save_compact  # noqa: E402
from coordex.train.train_log import parse  # noqa: E402


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("run", type=Path)
  parser.add_argument("out", type=Path)
  parser.add_argument("--every", type=int, default=10, help="keep every Nth iteration of the learning curve")
  parser.add_argument("--prior-only", action="store_true", help="a distillation run: ship its prior, no checkpoint")
  parser.add_argument("--no-onnx", action="store_true", help="do not export policy.onnx beside the checkpoint")
  parser.add_argument("--actor-only", action="store_true",
                      help="leave the critic out (a finished stage; init= from it starts a fresh critic)")
  args = parser.parse_args()
  if not (args.run / RUN_FILE).is_file():
    raise SystemExit(f"error: {args.run} has no {RUN_FILE}: give a coordex-train run folder")
  has_prior = (args.run / "prior").is_dir()
  if args.prior_only and not has_prior:
    raise SystemExit(f"error: --prior-only: {args.run} has no prior folder; only a distillation run writes one")
  try:
    checkpoint = latest_checkpoint(args.run)
  except FileNotFoundError as err:
    raise SystemExit(f"error: {err}: ship a run that has saved a checkpoint") from None
  if args.out.exists() and not args.out.is_dir():
    raise SystemExit(f"error: {args.out} is a file; give the folder to ship into")
  args.out.mkdir(parents=True, exist_ok=True)
  try:  # written (atomically) before any older checkpoint goes, so a bad one leaves the folder as it was
    out = None if args.prior_only else save_compact(checkpoint, args.out / checkpoint.name, actor_only=args.actor_only)
  except CheckpointError as err:
    raise SystemExit(f"error: {err}") from None
  for old in args.out.glob("model_*.pt"):
    if args.prior_only or old.name != checkpoint.name:
      old.unlink()
  shutil.copyfile(args.run / CONFIG_FILE, args.out / CONFIG_FILE)
  write_run_file(args.run / RUN_FILE, args.out / RUN_FILE)
  if has_prior:  # a distillation run's frozen prior and decoder
    compact_prior(args.run / "prior", args.out / "prior")
  onnx = None
  if out is not None and not args.no_onnx and not has_prior:
    onnx = export_shipped_onnx(args.out)
  elif (args.out / "policy.onnx").is_file():  # an older checkpoint's export would no longer match
    (args.out / "policy.onnx").unlink()
  log = args.run / "train.log"
  rows = parse(log.read_text()) if log.is_file() else []
  if rows:
    write_curve(rows, str(args.out / "learning_curve.csv"), args.every)
  shipped = f"{out} ({out.stat().st_size / 1e6:.1f} MB)" if out else f"{args.out / 'prior'} (prior only)"
  print(f"{checkpoint} -> {shipped}, {len(rows)} iterations in the learning curve"
        + (f", {onnx} ({onnx.stat().st_size / 1e6:.1f} MB)" if onnx else ""))


def write_run_file(src: Path, dst: Path) -> None:
  """The run's task.json without its world count: that was the training machine's (4096 on a GPU), and
  kept, it would make `coordex-eval checkpoint=` of the shipped run (and a pipeline's evaluation of it)
  step as many worlds on a CPU; without it they use the task's default or the count given. A run folder
  keeps its count, so that `resume=` trains on as many worlds; config.json keeps the full record."""
  info = json.loads(src.read_text())
  info["overrides"] = [o for o in info["overrides"] if o.split("=", 1)[0].strip() != "scene.num_envs"]
  dst.write_text(json.dumps(info, indent=2) + "\n")


def export_shipped_onnx(folder: Path) -> Path:
  """folder/policy.onnx from the folder's own checkpoint and run files, on the cpu with one world."""
  from coordex.cli.args import build_task_cfg, load_run
  from coordex.train.play import export_checkpoint

  checkpoint, info = load_run("checkpoint", str(folder))
  cfg = build_task_cfg(info["task"], info["overrides"] + ["device=cpu", "scene.num_envs=1"])
  return export_checkpoint(cfg, checkpoint, info, folder / "policy.onnx")


if __name__ == "__main__":
  main()
