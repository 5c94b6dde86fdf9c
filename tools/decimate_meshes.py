"""Write decimated copies of STL meshes under the same file names (for visual-only meshes).

The simplified meshes replace the originals file for file (tools/stl_to_msh.py may then convert them to
MSH). Simplification is quadric-error edge collapse (Garland and Heckbert 1997) run in
batches so it stays fast in numpy: each round scores every edge by the summed squared distance of its
best merge point to the planes of the faces around it, then collapses a set of cheap edges whose
neighbourhoods do not overlap, skipping collapses that would flip a face or break the surface
topology. Open borders carry extra quadrics, so holes do not grow. Each mesh keeps about `--ratio`
of its faces (never fewer than `--min-faces`). There is no randomness: a rerun reproduces the files.

    python tools/decimate_meshes.py <upstream>/unitree_g1/assets assets/unitree_g1/assets

takes about a minute for the G1 (19.7 MB of STL -> 2.6 MB).

Only use it for visual meshes: the result does not preserve volume or watertightness exactly.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import scipy.sparse
import trimesh

_SINGULAR_CUTOFF = 1e-6  # relative: weaker quadric directions fall back to the edge midpoint
_BORDER_WEIGHT = 100.0  # border planes weigh more than surface planes, so open edges stay put
_MIN_NORMAL_COS = 0.2  # a face whose normal turns by more than ~78 degrees counts as flipped
_CANDIDATE_FRACTION = 0.25  # per round, only the cheapest quarter of the valid edges may collapse
_NO_RANK = np.iinfo(np.int64).max
_KEY_BASE = 1 << 21  # vertex indices below this pack three to an int64 key


def plane_quadrics(normal: np.ndarray, point: np.ndarray, weight: np.ndarray) -> np.ndarray:
  """weight * p p^T with p = (n, -n . point), shape (k, 4, 4)."""
  plane = np.concatenate([normal, -np.sum(normal * point, axis=1, keepdims=True)], axis=1)
  return weight[:, None, None] * plane[:, :, None] * plane[:, None, :]


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """Unit normals and areas of the faces."""
  tri = vertices[faces]
  cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
  double_area = np.linalg.norm(cross, axis=1)
  return cross / np.maximum(double_area, 1e-30)[:, None], 0.5 * double_area


def unique_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """Sorted edges, how many faces share each, and per half-edge (3 per face) its edge index."""
  half = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1).reshape(-1, 2)
  half = np.sort(half, axis=1)
  # One int64 key per edge: 1-D unique is far faster than unique over rows.
  keys, edge_of_half, counts = np.unique(
    half[:, 0] * _KEY_BASE + half[:, 1], return_inverse=True, return_counts=True
  )
  edges = np.stack([keys // _KEY_BASE, keys % _KEY_BASE], axis=1)
  return edges, counts, edge_of_half.reshape(-1)


def drop_degenerate(faces: np.ndarray) -> np.ndarray:
  """Faces with three distinct corners, each vertex triple once, in their original order."""
  faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
  s = np.sort(faces, axis=1)
  _, first = np.unique((s[:, 0] * _KEY_BASE + s[:, 1]) * _KEY_BASE + s[:, 2], return_index=True)
  return faces[np.sort(first)]


def vertex_quadrics(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
  """Per vertex, the summed quadrics of its faces' planes plus planes that pin open borders."""
  normal, area = face_normals(vertices, faces)
  face_q = plane_quadrics(normal, vertices[faces[:, 0]], area)
  q = np.zeros((len(vertices), 4, 4))
  for corner in range(3):
    np.add.at(q, faces[:, corner], face_q)
  _, counts, edge_of_half = unique_edges(faces)
  border = np.flatnonzero(counts[edge_of_half] == 1)
  if border.size:
    face_index = border // 3
    a = faces[face_index, border % 3]
    b = faces[face_index, (border % 3 + 1) % 3]
    along = vertices[b] - vertices[a]
    length_sq = np.sum(along**2, axis=1)
    side = np.cross(along, normal[face_index])
    side /= np.maximum(np.linalg.norm(side, axis=1), 1e-30)[:, None]
    border_q = plane_quadrics(side, vertices[a], _BORDER_WEIGHT * length_sq)
    np.add.at(q, a, border_q)
    np.add.at(q, b, border_q)
  return q


def merge_points(q: np.ndarray, pa: np.ndarray, pb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """Where each edge should collapse to and the quadric error there."""
  a, b = q[:, :3, :3], q[:, :3, 3]
  middle = 0.5 * (pa + pb)
  # Truncated pseudo-inverse around the midpoint: on flat or straight patches (rank-deficient
  # quadric) the point only moves along the directions the planes constrain.
  u, s, vt = np.linalg.svd(a)
  keep = s > _SINGULAR_CUTOFF * np.maximum(s[:, :1], 1e-30)
  inv_s = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
  residual = -b - np.einsum("nij,nj->ni", a, middle)
  point = middle + np.einsum("nji,nj,nkj,nk->ni", vt, inv_s, u, residual)

  def error(x: np.ndarray) -> np.ndarray:
    h = np.concatenate([x, np.ones((len(x), 1))], axis=1)
    return np.einsum("ni,nij,nj->n", h, q, h)

  # An optimum far off the edge comes from a nearly singular quadric; use the best simple point.
  far = np.linalg.norm(point - middle, axis=1) > np.linalg.norm(pb - pa, axis=1)
  options = np.stack([pa, pb, middle])
  errors = np.stack([error(x) for x in options])
  simple = options[np.argmin(errors, axis=0), np.arange(len(pa))]
  point = np.where(far[:, None], simple, point)
  return point, np.maximum(error(point), 0.0)


def flips_face(vertices: np.ndarray, faces: np.ndarray, a: np.ndarray, b: np.ndarray, point: np.ndarray):
  """Per edge (a, b): would moving both ends to `point` turn or squash a face that survives the collapse?"""
  n = len(vertices)
  degree = np.bincount(faces.reshape(-1), minlength=n)
  first = np.r_[0, np.cumsum(degree)[:-1]]
  face_of_slot = np.argsort(faces.reshape(-1), kind="stable") // 3  # faces around each vertex, grouped
  ends = np.r_[a, b]
  edge = np.r_[np.arange(len(a)), np.arange(len(a))]
  repeats = degree[ends]
  pair_edge = np.repeat(edge, repeats)
  offset = np.arange(repeats.sum()) - np.repeat(np.cumsum(repeats) - repeats, repeats)
  pair_face = face_of_slot[np.repeat(first[ends], repeats) + offset]
  corners = faces[pair_face]
  is_a = corners == a[pair_edge][:, None]
  is_b = corners == b[pair_edge][:, None]
  survives = ~(is_a.any(axis=1) & is_b.any(axis=1))  # faces on the edge itself disappear
  old_tri = vertices[corners]
  new_tri = np.where((is_a | is_b)[:, :, None], point[pair_edge][:, None, :], old_tri)
  old_cross = np.cross(old_tri[:, 1] - old_tri[:, 0], old_tri[:, 2] - old_tri[:, 0])
  new_cross = np.cross(new_tri[:, 1] - new_tri[:, 0], new_tri[:, 2] - new_tri[:, 0])
  old_len, new_len = np.linalg.norm(old_cross, axis=1), np.linalg.norm(new_cross, axis=1)
  bad = np.sum(old_cross * new_cross, axis=1) < _MIN_NORMAL_COS * old_len * new_len
  bad |= new_len <= 0.0
  return np.bincount(pair_edge[bad & survives], minlength=len(a)) > 0


def collapse_round(vertices: np.ndarray, faces: np.ndarray, q: np.ndarray, wanted: int):
  """One batch of independent edge collapses; returns (faces, number collapsed). Edits vertices and q."""
  n = len(vertices)
  edges, counts, _ = unique_edges(faces)
  a, b = edges[:, 0], edges[:, 1]
  point, cost = merge_points(q[a] + q[b], vertices[a], vertices[b])

  # Vertices on non-manifold edges are left alone; so are interior edges joining two border vertices
  # (collapsing one would pinch the surface into a bow tie).
  locked = np.zeros(n, dtype=bool)
  locked[edges[counts > 2].reshape(-1)] = True
  on_border = np.zeros(n, dtype=bool)
  on_border[edges[counts == 1].reshape(-1)] = True
  valid = ~locked[a] & ~locked[b] & ~((counts == 2) & on_border[a] & on_border[b])
  # Link condition: the endpoints may share only the neighbours of the faces on the edge.
  adjacency = scipy.sparse.csr_matrix((np.ones(2 * len(edges)), (np.r_[a, b], np.r_[b, a])), shape=(n, n))
  common = np.asarray(adjacency[a].multiply(adjacency[b]).sum(axis=1)).reshape(-1)
  valid &= common == counts
  # Flip tests are the costly part, so only the cheapest valid edges are tested (and may collapse).
  by_cost = np.flatnonzero(valid)[np.lexsort((np.flatnonzero(valid), cost[valid]))]
  tested = by_cost[: max(int(_CANDIDATE_FRACTION * by_cost.size), 1)]
  tested = tested[~flips_face(vertices, faces, a[tested], b[tested], point[tested])]
  if tested.size == 0:
    return faces, 0
  rank = np.full(len(edges), _NO_RANK)
  rank[tested] = np.arange(tested.size)  # still in cost order
  candidate = rank < _NO_RANK

  # Independent set: an edge is taken if it is the cheapest candidate touching any face around it, so
  # no face is moved by two collapses and each edge's checks above still hold.
  vertex_min = np.full(n, _NO_RANK)
  np.minimum.at(vertex_min, a[candidate], rank[candidate])
  np.minimum.at(vertex_min, b[candidate], rank[candidate])
  face_min = vertex_min[faces].min(axis=1)
  around_min = np.full(n, _NO_RANK)
  for corner in range(3):
    np.minimum.at(around_min, faces[:, corner], face_min)
  chosen = np.flatnonzero(candidate & (np.minimum(around_min[a], around_min[b]) == rank))
  chosen = chosen[np.argsort(rank[chosen])][:wanted]

  ka, kb = a[chosen], b[chosen]
  vertices[ka] = point[chosen]
  q[ka] += q[kb]
  remap = np.arange(n)
  remap[kb] = ka
  return drop_degenerate(remap[faces]), chosen.size


def decimate(mesh: trimesh.Trimesh, target_faces: int) -> trimesh.Trimesh:
  """Collapse edges until at most `target_faces` remain (or nothing more can collapse)."""
  vertices = np.array(mesh.vertices, dtype=np.float64)
  faces = np.array(mesh.faces, dtype=np.int64)
  if len(vertices) >= _KEY_BASE:
    raise ValueError(f"mesh has {len(vertices)} vertices; this script packs indices below {_KEY_BASE}")
  q = vertex_quadrics(vertices, faces)
  while len(faces) > target_faces:
    # An interior collapse removes two faces, a border one a single face: half the excess never overshoots.
    wanted = max((len(faces) - target_faces) // 2, 1)
    faces, collapsed = collapse_round(vertices, faces, q, wanted)
    if collapsed == 0:
      break
  used, compact = np.unique(faces, return_inverse=True)
  return trimesh.Trimesh(vertices=vertices[used], faces=compact.reshape(-1, 3), process=False)


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  parser.add_argument("src", type=Path, help="folder with the original .STL/.stl files")
  parser.add_argument("dst", type=Path, help="folder the decimated copies are written to (same file names)")
  parser.add_argument("--ratio", type=float, default=0.12, help="fraction of faces kept per mesh")
  parser.add_argument("--min-faces", type=int, default=600, help="meshes are never reduced below this")
  args = parser.parse_args()
  if not 0.0 < args.ratio <= 1.0:
    parser.error("--ratio must be in (0, 1]")
  sources = sorted(p for p in args.src.iterdir() if p.suffix.lower() == ".stl")
  if not sources:
    parser.error(f"no STL files in {args.src}")
  args.dst.mkdir(parents=True, exist_ok=True)
  total_in = total_out = 0
  for path in sources:
    mesh = trimesh.load_mesh(path, process=True)  # process merges STL's per-face duplicate vertices
    target = max(args.min_faces, int(round(args.ratio * len(mesh.faces))))
    out = decimate(mesh, target)
    out_path = args.dst / path.name
    out.export(out_path, file_type="stl")  # binary STL
    total_in += path.stat().st_size
    total_out += out_path.stat().st_size
    print(f"{path.name:<34} {len(mesh.faces):>6} -> {len(out.faces):>6} faces")
  print(f"total {total_in / 1e6:.2f} MB -> {total_out / 1e6:.2f} MB")


if __name__ == "__main__":
  main()
