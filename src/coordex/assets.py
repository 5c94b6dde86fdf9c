"""Location of the repository's assets/ folder (robot descriptions, meshes, object files)."""

from __future__ import annotations

import os
from pathlib import Path


def resolve_asset_path(path: str | Path) -> Path:
  """A path as given, or, if it is relative and not there, under the assets folder (so
  'demos/walkgrab' or 'policies/body_tracking_walkgrab' name the shipped ones from anywhere)."""
  path = Path(path)
  if path.is_absolute() or path.exists():
    return path
  packaged = assets_dir() / path
  return packaged if packaged.exists() else path


def assets_dir() -> Path:
  """assets/ beside src/ in the checkout, or $COORDEX_ASSETS when set."""
  override = os.environ.get("COORDEX_ASSETS")
  path = Path(override) if override else Path(__file__).resolve().parents[2] / "assets"
  if not path.is_dir():
    raise FileNotFoundError(
      f"assets folder {path} not found; install coordex from a checkout with `pip install -e .` "
      "or point COORDEX_ASSETS at the assets/ folder"
    )
  return path
