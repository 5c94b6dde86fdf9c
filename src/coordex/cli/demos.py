"""coordex-demos task=NAME [num=50] [seed=0] [out=demos/NAME] [num_worlds=10] [device=cpu]
coordex-demos play=FILE.npz [video=clip.mp4] [frames=strip.png]
coordex-demos hand_library=OUT [hand=wuji|dex3] [source=demos/walkgrab] [seed=0] [synthetic=40]
coordex-demos list

Records demonstrations with the task's scripted operator: the leg controller walks on the operator's
velocity command while the right arm follows IK and the fingers the operator's targets. num attempts
run in batches of num_worlds side by side; the successful ones (the task's success condition met,
no fall) are written as reference-motion files with a report.json of every attempt. The same
command regenerates the same set. play renders a clip headless into an mp4 and/or a frame strip.
hand_library writes a floating hand's motion library (palm and fingers of every demonstration at three
speeds, plus synthetic grasp, release, pre-shape and pinch motions) into OUT: the WUJI hand's, or with
hand=dex3 the Dex3-1's (the same palm motion on the G1 carrying it, the fingers retargeted by closure).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from coordex.cli.args import positive_int, split_args

USAGE = __doc__


def main(argv: list[str] | None = None) -> None:
  argv = sys.argv[1:] if argv is None else argv
  if not argv or argv[0] in ("-h", "--help"):
    print(USAGE)
    return
  from coordex.motion.demo_cfg import list_demos, make_demo_cfg

  if argv[0] in ("list", "--list"):
    print("\n".join(list_demos()))
    return
  opts, rest = split_args(argv, {
    "task": None, "num": "50", "seed": "0", "out": None, "num_worlds": None, "device": "cpu",
    "play": None, "video": None, "frames": None, "hand_library": None, "hand": "wuji", "source": "demos/walkgrab",
    "synthetic": "40",
  })
  if rest:
    raise SystemExit(f"error: unknown arguments {rest}; coordex-demos takes task=, num=, seed=, out=, num_worlds=, "
                     "device=, or play=, video=, frames=, or hand_library=, hand=, source=, seed=, synthetic=")
  if opts["play"]:
    _play(Path(opts["play"]), opts["video"], opts["frames"])
    return
  if opts["hand_library"]:
    _hand_library(Path(opts["hand_library"]), opts["hand"], opts["source"], opts["seed"], opts["synthetic"])
    return
  if not opts["task"]:
    raise SystemExit(f"error: give task=NAME; tasks with demonstrations: {', '.join(list_demos())}")
  try:
    cfg = make_demo_cfg(opts["task"])
  except KeyError as err:
    raise SystemExit(f"error: {err.args[0]}") from None
  num = positive_int("num", opts["num"])
  try:
    seed = int(opts["seed"])
  except ValueError:
    raise SystemExit(f"error: seed={opts['seed']!r}: expected a whole number") from None
  if opts["num_worlds"] is not None:
    cfg.num_worlds = positive_int("num_worlds", opts["num_worlds"])
  device = opts["device"]
  if device != "cpu" and not device.startswith("cuda"):
    raise SystemExit(f"error: device={device!r}: expected cpu, cuda or cuda:N")
  out = Path(opts["out"] or f"demos/{cfg.demo_name}")
  if out.exists() and not out.is_dir():
    raise SystemExit(f"error: out={out} is a file; give a folder for the clips")
  if out.is_dir() and any(out.glob("*.npz")):
    raise SystemExit(f"error: out={out} already holds clips; give an empty or new folder")

  from coordex.motion.collect import collect

  report = collect(cfg, num, seed, out, device=device)
  summary = report.summary()
  print(json.dumps(summary, indent=2))
  print(f"{summary['clips']} of {summary['attempts']} attempts succeeded; clips and report.json in {out}")
  if summary["clips"] == 0:
    raise SystemExit(1)


def _hand_library(out: Path, hand_name: str, source: str, seed_text: str, synthetic_text: str) -> None:
  from coordex_tasks.robots import HANDS

  if hand_name not in HANDS:
    raise SystemExit(f"error: hand={hand_name!r}: give one of {', '.join(sorted(HANDS))}")
  try:
    seed = int(seed_text)
    synthetic = int(synthetic_text)
  except ValueError:
    raise SystemExit(f"error: seed={seed_text!r} and synthetic={synthetic_text!r} must be whole numbers") from None
  if synthetic < 0:
    raise SystemExit(f"error: synthetic={synthetic}: must be 0 or more")
  if out.is_dir() and any(out.glob("*.npz")):
    raise SystemExit(f"error: hand_library={out} already holds clips; give an empty or new folder")
  from coordex.motion.clip import MotionFormatError
  from coordex.motion.library import motion_files

  try:
    motion_files(source)
  except MotionFormatError as err:
    raise SystemExit(f"error: source={source}: {err}") from None
  from coordex_tasks.tracking_hand.hand_library import build_hand_library

  summary = build_hand_library(source, out, seed=seed, synthetic=synthetic, hand=HANDS[hand_name])
  print(f"{summary['clips']} {hand_name} hand clips ({summary['from_demonstrations']} from demonstrations, "
        f"{summary['synthetic']} synthetic), {summary['seconds']:.0f} s, in {out}")


def _play(path: Path, video: str | None, frames: str | None) -> None:
  from coordex.motion.clip import MotionFormatError, clip_summary, load_clip

  if not video and not frames:
    raise SystemExit("error: play= needs video=OUT.mp4 and/or frames=OUT.png to write")
  try:
    clip = load_clip(path)
  except MotionFormatError as err:
    raise SystemExit(f"error: {err}") from None
  task = clip.meta.get("task")
  from coordex.motion.demo_cfg import list_demos, make_demo_cfg

  if task not in list_demos():
    raise SystemExit(f"error: {path} was recorded for task {task!r}, which has no scene here; known: {list_demos()}")
  print(f"{path}: {clip_summary(clip)}")
  import numpy as np
  import torch

  from coordex.motion.render import clip_frames
  from coordex.utils.render import save_png, save_video
  from coordex.scene import Scene

  demo = make_demo_cfg(task)
  scene = Scene(demo.env_cfg(1).scene, torch.device("cpu"))
  images = list(clip_frames(clip, scene, every=2, azimuth=demo.view_azimuth))
  if video:
    save_video(video, images, fps=clip.fps // 2)
    print(f"wrote {video} ({len(images)} frames at {clip.fps // 2} fps)")
  if frames:
    picks = np.linspace(0, len(images) - 1, 6).round().astype(int)
    strip = np.concatenate([images[i][:, 80:-80] for i in picks], axis=1)
    save_png(frames, strip)
    print(f"wrote {frames}")


if __name__ == "__main__":
  main()
