"""coordex-eval checkpoint=PATH [episodes=1000] [json=out.json] [plots=DIR] [max_minutes=M] [key=value ...]
coordex-eval task=NAME [episodes=1000] [key=value ...]      (no policy: zero actions)
coordex-eval plots_from=out.json plots=DIR                   (draw a saved evaluation's profiles)

Runs the policy (mean action) until the first that many episodes to start have all ended (so that short
ones weigh no more than they should), and prints the failure and success rates, mean return, the share
of episodes each termination ended, and every per-episode metric the task logs (e.g.
base_velocity/error_vel_xy), then what each reward term gave per episode (they add up to the mean
return; the json's reward_terms). A task's binned profiles (e.g. WalkGrab's velocity against the
distance to the bottle) go into the json and, with plots=DIR, into DIR/<profile>.png (plots_from= draws
them later from the json, e.g. of a run on a machine without matplotlib). Given a task and no checkpoint,
every action is zero: through a frozen-prior latent action that is the prior mean, e.g.
`coordex-eval task=BodyPriorRollout actions.body.prior=<prior folder>`.
max_minutes bounds the wall clock of the rollout (e.g. a GPU slice): when it runs out first, the results
count the episodes that started before the earliest one still running (all of them ended, so short ones
weigh no more than they should), and the printout and json ("time_limited") say so.
key=value sets any config key of the task (`coordex-train task=NAME --show-config` lists them all).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from coordex.cli.args import (
  UsageError, build_task_cfg, entry_point, load_run, minutes_arg, output_file, output_folder, positive_int, split_args,
  user_errors,
)

USAGE = __doc__


@entry_point
def main(argv: list[str] | None = None) -> None:
  argv = sys.argv[1:] if argv is None else argv
  if not argv or argv[0] in ("-h", "--help"):
    print(USAGE)
    return
  opts, overrides = split_args(argv, {"checkpoint": None, "task": None, "episodes": None, "json": None,
                                     "plots": None, "max_minutes": None, "plots_from": None}, usage=USAGE)
  if opts["plots_from"] is not None:
    _plots_from(opts, overrides)
    return
  episodes = positive_int("episodes", opts["episodes"] or "1000")
  max_minutes = minutes_arg(opts["max_minutes"])
  json_out = output_file("json", opts["json"], (".json",)) if opts["json"] else None
  plots = output_folder("plots", opts["plots"]) if opts["plots"] else None
  if plots is not None:
    _need_matplotlib()
  if opts["checkpoint"] is None and opts["task"]:
    checkpoint, info = None, None
    cfg = build_task_cfg(opts["task"], overrides)
  else:
    if opts["task"]:
      raise UsageError("give checkpoint= (its run names the task) or task= (zero actions), not both")
    checkpoint, info = load_run("checkpoint", opts["checkpoint"])
    cfg = build_task_cfg(info["task"], info["overrides"] + overrides)

  from coordex.train.evaluate import NoEpisodeEnded, evaluate

  with user_errors():
    try:
      result = evaluate(cfg, checkpoint, info, episodes=episodes, progress_every_s=60.0,
                        max_seconds=None if max_minutes is None else 60.0 * max_minutes)
    except NoEpisodeEnded as err:
      raise SystemExit(f"error: {err}") from None
  success = "n/a" if result.success_rate is None else f"{result.success_rate:.3f}"
  print(f"{result.episodes} episodes  failure rate {result.failure_rate:.3f}  success rate {success}  "
        f"mean return {result.mean_return:.3f}  mean length {result.mean_length_s:.2f} s")
  if result.time_limited:
    print(f"  the time budget of {max_minutes} min ran out at step {result.steps}, after {result.ended} of the "
          f"{episodes} episodes asked for had ended; counted: the {result.episodes} that started before the "
          "earliest one still running")
  for key, value in result.terminations.items():
    print(f"  ended by {key:<31} {value:.4f}")
  for key, value in result.metrics.items():
    print(f"  {key:<40} {value:.4f}")
  if result.reward_terms:
    print("  return by reward term (per episode):")
    for key, value in sorted(result.reward_terms.items(), key=lambda kv: -abs(kv[1])):
      print(f"    {key:<38} {value:10.3f}")
  if result.clips:
    rated = {name: c for name, c in result.clips.items() if c["completion"] is not None}
    print(f"  clips tracked {len(rated)} of {len(result.clips)}", end="")
    if rated:
      worst = min(rated, key=lambda name: rated[name]["completion"])
      print(f"; lowest completion {rated[worst]['completion']:.3f} ({worst}, {rated[worst]['episodes']} episodes)")
    else:
      print()
  if plots is not None:
    _draw(result.profiles, plots)
  if json_out is not None:
    json_out.write_text(json.dumps({"checkpoint": str(checkpoint), **result.to_dict()}, indent=2))


def _draw(profiles: dict[str, dict], plots: Path) -> None:
  from coordex.managers.profile import plot_profile

  plots.mkdir(parents=True, exist_ok=True)
  for name, profile in profiles.items():
    plot_profile(profile, str(plots / f"{name}.png"))
    print(f"  profile {name} -> {plots / f'{name}.png'}")


def _plots_from(opts: dict, overrides: list[str]) -> None:
  """plots_from=FILE plots=DIR: the profiles of a saved evaluation's json, drawn without running anything."""
  rest = [f"{k}=" for k in ("checkpoint", "task", "episodes", "json", "max_minutes") if opts[k] is not None] + overrides
  if rest:
    raise UsageError(f"plots_from= draws a saved evaluation and takes only plots=DIR; drop {', '.join(rest)}")
  if opts["plots"] is None:
    raise UsageError("plots_from= needs plots=DIR, the folder to draw the profiles into")
  _need_matplotlib()
  source = Path(opts["plots_from"])
  if not source.is_file():
    raise UsageError(f"plots_from={opts['plots_from']!r}: no such file; give the json= file of a coordex-eval run")
  try:
    profiles = json.loads(source.read_text())["profiles"]
    if not (isinstance(profiles, dict) and all(isinstance(p, dict) for p in profiles.values())):
      raise TypeError
  except (ValueError, KeyError, TypeError):
    raise UsageError(f"plots_from={opts['plots_from']!r}: not a coordex-eval json (no \"profiles\" of binned "
                     "profiles)") from None
  if not profiles:
    raise UsageError(f"plots_from={opts['plots_from']!r}: the evaluation recorded no profiles; its task defines none")
  try:
    _draw(profiles, output_folder("plots", opts["plots"]))
  except (KeyError, TypeError, ValueError) as err:
    raise UsageError(f"plots_from={opts['plots_from']!r}: a profile cannot be drawn ({err})") from None


def _need_matplotlib() -> None:
  try:
    import matplotlib  # noqa: F401
  except ImportError:
    raise UsageError("plots= needs matplotlib (pip install matplotlib); the json= file holds the same "
                     "profiles") from None


if __name__ == "__main__":
  main()
