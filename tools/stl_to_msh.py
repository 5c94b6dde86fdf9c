"""Convert the binary STL meshes an MJCF file references to MuJoCo's MSH format, in place.

Binary STL stores every triangle with its own three vertices and a normal (50 bytes a face); MSH
stores each vertex once and the faces as indices (about 18 bytes a face), so the vendored robots'
meshes take 2.8 times less room. The vertex coordinates are the same float32 numbers, each vertex is
written in the order of its first appearance in the STL, and MuJoCo drops the STL normals anyway, so
the compiled model is unchanged: the tool compiles the MJCF before and after and refuses to keep the
conversion unless every array of the two `MjModel`s is equal (mesh vertices, faces, normals, convex
hulls, inertias, all of it).

    python tools/stl_to_msh.py assets/unitree_g1/g1.xml assets/wuji_hand/mjcf/right.xml ...

Each MJCF's `<mesh file="name.STL">` whose file is there becomes `file="name.msh"` (and
`content_type="model/stl"`, where given, `model/vnd.mujoco.msh`); nothing else in the file changes.
The STL files are then deleted. If the converted model does not compile or differs, the MJCF and the
STL files are left as they were.

To rebuild a vendored robot's meshes from upstream: start from the upstream MJCF and meshes
(SOURCE.txt), decimate (tools/decimate_meshes.py, which writes STL), then run this tool.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import mujoco
import numpy as np

_STL_FACE = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])


def stl_to_msh(stl: Path, msh: Path) -> None:
  """Write the binary STL `stl` as MSH: int32 (nvertex, nnormal=0, ntexcoord=0, nface), the float32
  vertices, the int32 faces."""
  data = stl.read_bytes()
  if data[:5].lower() == b"solid" and b"facet" in data[:512]:
    raise SystemExit(f"error: {stl}: an ASCII STL; this tool converts binary STL only")
  count = int(np.frombuffer(data, np.uint32, 1, 80)[0])
  if len(data) != 84 + count * _STL_FACE.itemsize:
    raise SystemExit(f"error: {stl}: {len(data)} bytes, but its header announces {count} faces "
                     f"({84 + count * _STL_FACE.itemsize} bytes)")
  corners = np.frombuffer(data, _STL_FACE, count, 84)["vertices"].reshape(-1, 3)
  unique, first, inverse = np.unique(corners, axis=0, return_index=True, return_inverse=True)
  order = np.argsort(first)  # vertices in the order the STL first mentions them
  rank = np.empty_like(order)
  rank[order] = np.arange(len(order))
  faces = rank[inverse.reshape(-1)].reshape(-1, 3).astype(np.int32)
  header = np.array([len(unique), 0, 0, len(faces)], np.int32)
  msh.write_bytes(header.tobytes() + unique[order].astype(np.float32).tobytes() + faces.tobytes())


def _model_arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
  out = {}
  for name in dir(model):
    if name.startswith("_"):
      continue
    value = getattr(model, name)
    if isinstance(value, np.ndarray):
      out[name] = value.copy()
  return out


def _differences(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> list[str]:
  return [k for k in a if k not in ("names", "paths") and not (a[k].shape == b[k].shape and np.array_equal(a[k], b[k]))]


def _compile(xml: Path, folder: Path) -> dict[str, np.ndarray]:
  """The arrays of `xml`'s compiled model; meshes whose files are not there (a vendored file that
  references meshes of another package) are left out with the geoms that use them."""
  spec = mujoco.MjSpec.from_file(str(xml))
  missing = {m.name for m in spec.meshes if not (folder / m.file).is_file()}
  for geom in list(spec.geoms):
    if geom.meshname in missing:
      spec.delete(geom)
  for mesh in list(spec.meshes):
    if mesh.name in missing:
      spec.delete(mesh)
  return _model_arrays(spec.compile())


def convert(xml: Path) -> tuple[int, int]:
  """Convert every STL mesh of `xml` that is there; returns the bytes before and after."""
  text = xml.read_text()
  meshdir = re.search(r'meshdir="([^"]*)"', text)
  folder = xml.parent / (meshdir.group(1) if meshdir else "")
  before = _compile(xml, folder)
  stls = sorted(n for n in set(re.findall(r'file="([^"]+\.(?:STL|stl))"', text)) if (folder / n).is_file())
  size_in = size_out = 0
  for name in stls:
    stl = folder / name
    msh = stl.with_suffix(".msh")
    stl_to_msh(stl, msh)
    size_in, size_out = size_in + stl.stat().st_size, size_out + msh.stat().st_size
  def swap(mesh: re.Match) -> str:
    tag = mesh.group(0)
    name = re.search(r'file="([^"]+)"', tag)
    if name is None or name.group(1) not in stls:
      return tag
    tag = tag.replace(name.group(0), f'file="{Path(name.group(1)).with_suffix(".msh")}"')
    return tag.replace('content_type="model/stl"', 'content_type="model/vnd.mujoco.msh"')

  def undo() -> None:
    xml.write_text(text)
    for name in stls:
      (folder / name).with_suffix(".msh").unlink(missing_ok=True)

  xml.write_text(re.sub(r"<mesh\b[^>]*>", swap, text))
  try:
    differing = _differences(before, _compile(xml, folder))
  except Exception:
    undo()
    raise
  if differing:
    undo()
    raise SystemExit(f"error: {xml}: the converted model differs in {differing[:8]}; left unconverted")
  for name in stls:
    (folder / name).unlink()
  return size_in, size_out


def main() -> None:
  parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  parser.add_argument("xml", nargs="+", type=Path, help="MJCF files whose STL meshes to convert")
  for xml in parser.parse_args().xml:
    size_in, size_out = convert(xml)
    print(f"{xml}: {size_in / 1e6:.2f} MB of STL -> {size_out / 1e6:.2f} MB of MSH; compiled model unchanged")


if __name__ == "__main__":
  main()
