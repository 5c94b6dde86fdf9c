"""Lay evenly spaced frames of a video side by side in one image (for docs).

    python tools/frame_strip.py walk.mp4 docs/images/walk_strip.png [--frames 6] [--width 320]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
from PIL import Image

from coordex.utils.render import save_png


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("video")
  parser.add_argument("out")
  parser.add_argument("--frames", type=int, default=6)
  parser.add_argument("--width", type=int, default=320, help="width of each frame in the strip [px]")
  args = parser.parse_args()
  if not Path(args.video).is_file():
    parser.error(f"{args.video} is no file; give a video (.mp4, .gif, .webm)")
  if args.frames < 1 or args.width < 1:
    parser.error(f"--frames {args.frames} --width {args.width}: both must be at least 1")
  frames = imageio.mimread(args.video, memtest=False)
  if len(frames) < args.frames:
    raise SystemExit(f"error: {args.video} has {len(frames)} frames, fewer than --frames {args.frames}")
  picks = np.linspace(0, len(frames) - 1, args.frames).round().astype(int)
  tiles = []
  for i in picks:
    image = Image.fromarray(frames[i])
    height = round(image.height * args.width / image.width)
    tiles.append(np.asarray(image.resize((args.width, height), Image.LANCZOS)))
  save_png(args.out, np.concatenate(tiles, axis=1))
  print(f"frames {picks.tolist()} of {len(frames)} -> {args.out}")


if __name__ == "__main__":
  main()
