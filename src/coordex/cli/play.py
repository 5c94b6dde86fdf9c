"""coordex-play checkpoint=PATH [steps=600] [video=out.mp4] [viewer=auto|true|false] [key=value ...]
coordex-play checkpoint=PATH onnx=policy.onnx
coordex-play checkpoint=PATH [steps=600] export=traj.npz|traj.csv

Runs a trained policy headless (prints the episode returns); video= writes an mp4 of world 0;
viewer=true opens MuJoCo's interactive viewer (needs a display; auto opens it when one exists).
onnx= writes the checkpoint's policy as a deployable ONNX file (docs/training.md) instead of playing.
export= records world 0's joint-position targets and measured joint positions at the control rate,
with joint names, gains and default pose, for replay on hardware (coordex.train.trajectory).
key=value sets any config key of the task (`coordex-train task=NAME --show-config` lists them all).
"""

from __future__ import annotations

import os
import sys

from coordex.cli.args import (
  VIDEO_SUFFIXES, UsageError, build_task_cfg, entry_point, flag, load_run, output_file, positive_int, split_args,
  user_errors,
)

USAGE = __doc__


@entry_point
def main(argv: list[str] | None = None) -> None:
  argv = sys.argv[1:] if argv is None else argv
  if not argv or argv[0] in ("-h", "--help"):
    print(USAGE)
    return
  opts, overrides = split_args(argv, {"checkpoint": None, "steps": "600", "video": None, "viewer": "false",
                                     "onnx": None, "export": None}, usage=USAGE)
  modes = [m for m in ("onnx", "export", "video") if opts[m]]
  if len(modes) > 1:
    raise UsageError(f"give one of onnx=, export= and video=, not {' and '.join(m + '=' for m in modes)}")
  steps = positive_int("steps", opts["steps"])
  onnx = output_file("onnx", opts["onnx"], (".onnx",)) if opts["onnx"] else None
  export = output_file("export", opts["export"], (".npz", ".csv")) if opts["export"] else None
  video = output_file("video", opts["video"], VIDEO_SUFFIXES) if opts["video"] else None
  viewer = bool(os.environ.get("DISPLAY")) if opts["viewer"] == "auto" else flag(opts, "viewer")
  if viewer and not os.environ.get("DISPLAY"):
    raise UsageError("viewer=true needs a display (DISPLAY is unset); use video=out.mp4 instead")
  checkpoint, info = load_run("checkpoint", opts["checkpoint"])
  keys = {o.split("=", 1)[0] for o in overrides}
  defaults = [] if "scene.num_envs" in keys else ["scene.num_envs=1"]
  cfg = build_task_cfg(info["task"], info["overrides"] + defaults + overrides)

  if onnx is not None:
    from coordex.train.play import export_checkpoint

    with user_errors():
      export_checkpoint(cfg, checkpoint, info, onnx)
    print(f"wrote {onnx}")
    return

  if export is not None:
    from coordex.train.play import export_trajectory

    with user_errors():
      traj = export_trajectory(cfg, checkpoint, info, steps, export)
    print(f"wrote {export}: {len(traj.time)} steps of {len(traj.joint_names)} joints at {1 / traj.control_dt:.0f} Hz")
    return

  from coordex.train.play import play

  with user_errors():
    returns = play(cfg, checkpoint, info, steps, video=None if video is None else str(video), viewer=viewer)
  print(f"{len(returns)} episodes finished; mean return {sum(returns) / max(len(returns), 1):.3f}")


if __name__ == "__main__":
  main()
