"""Fit primitive collision geometry to the WUJI hand's link meshes and print it as a Python table.

Each finger link 2-4 becomes one capsule: its axis is the principal axis of the link's surface
(area-weighted triangle centroids), its radius the 92nd percentile of the vertices' distance from
that axis (so a few protruding screw heads and ridges do not inflate it), and its end caps reach the
extreme vertices along the axis. Link 4 is fitted together with the fingertip mesh it carries. The
palm becomes one box aligned with the palm frame, spanning the 1st to 99th percentile of the palm
mesh's vertices on each axis. Link 1 bodies have no collision geometry upstream and get none here.

    python tools/fit_hand_collision.py /work/shared/assets-src/wuji_hand

reads `mjcf/right.xml` (for each collision mesh's body and offset) and the unmodified STL files; the
printed table is pasted into `src/coordex_tasks/robots/wuji_hand.py`. The fit is deterministic.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np
import trimesh

RADIUS_PERCENTILE = 92.0
PALM_PERCENTILES = (1.0, 99.0)


def collision_points(hand_dir: Path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
  """Per body with collision meshes: (vertices, triangle centroids, triangle areas) in the body frame."""
  spec = mujoco.MjSpec.from_file(str(hand_dir / "mjcf" / "right.xml"))
  mesh_dir = hand_dir / "meshes" / "right"
  out: dict[str, list[np.ndarray]] = {}
  for geom in spec.geoms:
    if geom.type != mujoco.mjtGeom.mjGEOM_MESH or not (geom.contype or geom.conaffinity):
      continue
    if any(abs(q) > 1e-9 for q in geom.quat[1:]):
      raise ValueError(f"mesh geom {geom.meshname} is rotated in its body; this fit only handles offsets")
    mesh = trimesh.load_mesh(mesh_dir / f"{spec.mesh(geom.meshname).file}", process=True)
    offset = np.asarray(geom.pos)
    parts = out.setdefault(geom.parent.name, [[], [], []])
    parts[0].append(mesh.vertices + offset)
    parts[1].append(mesh.triangles_center + offset)
    parts[2].append(mesh.area_faces)
  return {body: tuple(np.concatenate(p) for p in parts) for body, parts in out.items()}


def fit_capsule(vertices: np.ndarray, centroids: np.ndarray, areas: np.ndarray) -> tuple[np.ndarray, float]:
  """(fromto (6,), radius) of a capsule along the surface's principal axis."""
  weights = areas / areas.sum()
  mean = weights @ centroids
  centered = centroids - mean
  covariance = (centered * weights[:, None]).T @ centered
  _, vectors = np.linalg.eigh(covariance)
  frame = vectors[:, ::-1]  # principal axis first
  local = (vertices - mean) @ frame
  # Centre the cross-section on the middle of its extent: vertex density does not bias it.
  middle = 0.5 * (local.min(axis=0) + local.max(axis=0))
  local -= middle
  radius = float(np.percentile(np.linalg.norm(local[:, 1:], axis=1), RADIUS_PERCENTILE))
  low, high = local[:, 0].min() + radius, local[:, 0].max() - radius
  if high < low:  # shorter than its diameter: a sphere at the middle
    low = high = 0.5 * (low + high)
  centre = mean + frame @ middle
  axis = frame[:, 0]
  if axis[2] < 0:  # point from the proximal to the distal end (links extend along +z)
    axis, low, high = -axis, -high, -low
  return np.concatenate([centre + low * axis, centre + high * axis]), radius


def fit_box(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """(centre, half sizes) of a box aligned with the body frame over the trimmed vertex extent."""
  low, high = np.percentile(vertices, PALM_PERCENTILES, axis=0)
  return 0.5 * (low + high), 0.5 * (high - low)


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  parser.add_argument("hand_dir", type=Path, help="upstream wuji_hand folder (with mjcf/ and meshes/right/)")
  args = parser.parse_args()
  points = collision_points(args.hand_dir)
  fmt = lambda values: ", ".join(f"{v:.4f}" for v in values)  # noqa: E731  0.1 mm is below mesh accuracy
  centre, half = fit_box(points.pop("right_palm_link")[0])
  print(f"PALM_BOX = (({fmt(centre)}), ({fmt(half)}))")
  print("FINGER_CAPSULES = {")
  for body in sorted(points):
    fromto, radius = fit_capsule(*points[body])
    print(f'  "{body}": (({fmt(fromto)}), {radius:.4f}),')
  print("}")


if __name__ == "__main__":
  main()
