"""coordex-play checkpoint=PATH [steps=600] [video=out.mp4] [viewer=auto|true|false] [key=value ...]
coordex-play checkpoint=PATH onnx=policy.onnx
coordex-play checkpoint=PATH [steps=600] export=traj.npz|traj.csv

Runs a trained policy headless (prints the episode returns); video= writes an mp4 of world 0;
viewer=true opens MuJoCo's interactive viewer (needs a display; auto opens it when one exists).
onnx= writes the checkpoint's policy as a deployable ONNX file (docs/training.md) instead of playing.
export= records world 0's joint-position targets and measured joint positions at the control rate,
with joint names, gains and default pose, for replay on hardware (coordex.train.trajectory).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from coordex.cli.args import build_task_cfg, flag, load_run, positive_int, split_args, user_errors

USAGE = __doc__


def main(argv: list[str] | None = None) -> None:
  argv = sys.argv[1:] if argv is None else argv
  if not argv or argv[0] in ("-h", "--help"):
    print(USAGE)
    return
  opts, overrides = split_args(argv, {"checkpoint": None, "steps": "600", "video": None, "viewer": "false",
                                     "onnx": None, "export": None})
  checkpoint, info = load_run("checkpoint", opts["checkpoint"])
  keys = {o.split("=", 1)[0] for o in overrides}
  defaults = [] if "scene.num_envs" in keys else ["scene.num_envs=1"]
  cfg = build_task_cfg(info["task"], info["overrides"] + defaults + overrides)
  viewer = bool(os.environ.get("DISPLAY")) if opts["viewer"] == "auto" else flag(opts, "viewer")
  if viewer and not os.environ.get("DISPLAY"):
    raise SystemExit("error: viewer=true needs a display (DISPLAY is unset); use video=out.mp4 instead")

  if opts["onnx"]:
    out = Path(opts["onnx"])
    if out.suffix != ".onnx" or not out.parent.is_dir():
      raise SystemExit(f"error: onnx={out}: give a .onnx file in an existing folder")
    from coordex.train.play import export_checkpoint

    with user_errors():
      export_checkpoint(cfg, checkpoint, info, out)
    print(f"wrote {out}")
    return

  if opts["export"]:
    out = Path(opts["export"])
    if out.suffix not in (".npz", ".csv") or not out.parent.is_dir():
      raise SystemExit(f"error: export={out}: give a .npz or .csv file in an existing folder")
    from coordex.train.play import export_trajectory

    with user_errors():
      traj = export_trajectory(cfg, checkpoint, info, positive_int("steps", opts["steps"]), out)
    print(f"wrote {out}: {len(traj.time)} steps of {len(traj.joint_names)} joints at {1 / traj.control_dt:.0f} Hz")
    return

  from coordex.train.play import play

  with user_errors():
    returns = play(cfg, checkpoint, info, positive_int("steps", opts["steps"]), video=opts["video"], viewer=viewer)
  print(f"{len(returns)} episodes finished; mean return {sum(returns) / max(len(returns), 1):.3f}")


if __name__ == "__main__":
  main()
