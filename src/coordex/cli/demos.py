"""coordex-demos task=NAME [num=50] [seed=0] [out=demos/NAME] [num_worlds=10] [device=cpu]
coordex-demos play=FILE.npz [video=clip.mp4] [frames=strip.png]
coordex-demos hand_library=OUT [hand=wuji|dex3] [source=demos/walkgrab] [seed=0] [synthetic=40]
              [fingers=recorded|commanded] [objects=false|true]
coordex-demos list

Records demonstrations with the task's scripted operator: the leg controller walks on the operator's
velocity command while the right arm follows IK and the fingers the operator's targets. num attempts
run in batches of num_worlds side by side; the successful ones (the task's success condition met,
no fall) are written as reference-motion files with a report.json of every attempt. The same
command regenerates the same set. play renders a clip headless into an mp4 and/or a frame strip.
hand_library writes a floating hand's motion library (palm and fingers of every demonstration at three
speeds, plus synthetic grasp, release, pre-shape and pinch motions) into OUT: the WUJI hand's, or with
hand=dex3 the Dex3-1's (the same palm motion on the G1 carrying it, the fingers retargeted by closure).
fingers=commanded takes the demonstrations' fingers from the targets their operator commanded, not
the recorded joints (a hand closed on the bottle stalls short of its target; that gap is the grip).
objects=true keeps the demonstrations' objects in their clips (synthetic clips park them out of
reach): the library of HandGraspTracking, whose hand closes on the bottle.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from coordex.cli.args import (
  VIDEO_SUFFIXES, UsageError, check_device, entry_point, flag, output_file, output_folder, positive_int, split_args,
  whole_number,
)

USAGE = __doc__


@entry_point
def main(argv: list[str] | None = None) -> None:
  argv = sys.argv[1:] if argv is None else argv
  if not argv or argv[0] in ("-h", "--help"):
    print(USAGE)
    return
  from coordex.motion.demo_cfg import list_demos, make_demo_cfg

  if argv[0] in ("list", "--list"):
    print("\n".join(list_demos()))
    return
  opts, _ = split_args(argv, {
    "task": None, "num": "50", "seed": "0", "out": None, "num_worlds": None, "device": "cpu",
    "play": None, "video": None, "frames": None, "hand_library": None, "hand": "wuji", "source": "demos/walkgrab",
    "synthetic": "40", "fingers": "recorded", "objects": "false",
  }, usage=USAGE, config_keys=False)
  given = {a.split("=", 1)[0] for a in argv}
  modes = [m for m in ("task", "play", "hand_library") if opts[m]]
  if len(modes) > 1:
    raise UsageError(f"give one of task=, play= and hand_library=, not {' and '.join(m + '=' for m in modes)}")
  mode = modes[0] if modes else "task"
  belongs = {"task": {"task", "num", "seed", "out", "num_worlds", "device"}, "play": {"play", "video", "frames"},
             "hand_library": {"hand_library", "hand", "source", "seed", "synthetic", "fingers", "objects"}}
  stray = sorted(given - belongs[mode])
  if stray:
    homes = {k: " or ".join(f"{m}=" for m in belongs if k in belongs[m]) for k in stray}
    takes = ", ".join(sorted(k + "=" for k in belongs[mode]))
    said = f"{mode}= (it takes {takes})" if modes else "no play= or hand_library="
    raise UsageError(f"{', '.join(f'{k}= goes with {homes[k]}' for k in stray)}; the line has {said}")
  if opts["play"]:
    _play(Path(opts["play"]), opts["video"], opts["frames"])
    return
  if opts["hand_library"]:
    _hand_library(Path(opts["hand_library"]), opts["hand"], opts["source"], opts["seed"], opts["synthetic"],
                  opts["fingers"], flag(opts, "objects"))
    return
  if not opts["task"]:
    raise UsageError(f"give task=NAME; tasks with demonstrations: {', '.join(list_demos())}")
  try:
    cfg = make_demo_cfg(opts["task"])
  except KeyError as err:
    raise UsageError(err.args[0]) from None
  num = positive_int("num", opts["num"])
  seed = whole_number("seed", opts["seed"])
  if opts["num_worlds"] is not None:
    cfg.num_worlds = positive_int("num_worlds", opts["num_worlds"])
  device = opts["device"]
  check_device(device)
  out = _new_clip_folder("out", opts["out"] or f"demos/{cfg.demo_name}")

  from coordex.motion.collect import collect

  report = collect(cfg, num, seed, out, device=device)
  summary = report.summary()
  print(json.dumps(summary, indent=2))
  print(f"{summary['clips']} of {summary['attempts']} attempts succeeded; clips and report.json in {out}")
  if summary["clips"] == 0:
    raise SystemExit(1)


def _new_clip_folder(option: str, text: str) -> Path:
  """A folder clips are recorded into: writable, and holding no clips yet (a set is never mixed with another)."""
  out = output_folder(option, text)
  if out.is_dir() and any(out.glob("*.npz")):
    raise UsageError(f"{option}={out} already holds clips; give an empty or new folder")
  return out


def _hand_library(out: Path, hand_name: str, source: str, seed_text: str, synthetic_text: str, fingers: str,
                  objects: bool = False) -> None:
  from coordex_tasks.robots import HANDS
  from coordex_tasks.tracking_hand.hand_library import FINGERS

  if hand_name not in HANDS:
    raise UsageError(f"hand={hand_name!r}: give one of {', '.join(sorted(HANDS))}")
  if fingers not in FINGERS:
    raise UsageError(f"fingers={fingers!r}: give one of {', '.join(FINGERS)}")
  seed, synthetic = whole_number("seed", seed_text), whole_number("synthetic", synthetic_text)
  if synthetic < 0:
    raise UsageError(f"synthetic={synthetic}: must be 0 or more")
  _new_clip_folder("hand_library", str(out))
  from coordex.motion.clip import MotionFormatError
  from coordex.motion.library import motion_files

  try:
    motion_files(source)
  except MotionFormatError as err:
    raise UsageError(f"source={source}: {err}") from None
  from coordex_tasks.tracking_hand.hand_library import build_hand_library

  try:
    summary = build_hand_library(source, out, seed=seed, synthetic=synthetic, hand=HANDS[hand_name], fingers=fingers,
                                 objects=objects)
  except ValueError as err:  # e.g. commanded fingers of demonstrations that are not WalkGrab's
    raise UsageError(f"source={source}: {err}") from None
  print(f"{summary['clips']} {hand_name} hand clips ({summary['from_demonstrations']} from demonstrations, "
        f"{summary['synthetic']} synthetic), {summary['seconds']:.0f} s, in {out}")


def _play(path: Path, video: str | None, frames: str | None) -> None:
  from coordex.motion.clip import MotionFormatError, clip_summary, load_clip

  if not video and not frames:
    raise UsageError("play= needs video=OUT.mp4 and/or frames=OUT.png to write")
  if video:
    output_file("video", video, VIDEO_SUFFIXES)
  if frames:
    output_file("frames", frames, (".png",))
  if not path.is_file():
    raise UsageError(f"play={path}: no such reference-motion file; give a .npz clip, e.g. "
                     "assets/demos/walkgrab/walkgrab_s0_000.npz")
  try:
    clip = load_clip(path)
  except MotionFormatError as err:
    raise SystemExit(f"error: play= {err}") from None
  task = clip.meta.get("task")
  from coordex.motion.demo_cfg import list_demos, make_demo_cfg

  if task not in list_demos():
    raise SystemExit(f"error: play={path} was recorded for task {task!r}, which has no scene here; "
                     f"known: {list_demos()}")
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
