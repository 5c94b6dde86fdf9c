"""tools/stl_to_msh.py: an STL mesh converted to MSH compiles to the same model, and a damaged STL is refused."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_TOOL = Path(__file__).resolve().parents[1] / "tools" / "stl_to_msh.py"


@pytest.fixture(scope="module")
def tool():
  spec = importlib.util.spec_from_file_location("stl_to_msh", _TOOL)
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  return module


def _write_stl(path: Path, triangles: np.ndarray) -> None:
  faces = np.zeros(len(triangles), np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")]))
  faces["vertices"] = triangles
  edges = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
  faces["normal"] = edges / np.linalg.norm(edges, axis=1, keepdims=True)
  path.write_bytes(b"\0" * 80 + np.uint32(len(faces)).tobytes() + faces.tobytes())


def _octahedron(scale: np.ndarray) -> np.ndarray:
  """An irregular octahedron: 8 faces whose 24 corners are 6 shared vertices, outward winding."""
  v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float32) * scale
  faces = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]
  return v[np.array(faces)]


def test_converted_mesh_compiles_to_the_same_model_and_the_xml_only_renames(tool, tmp_path):
  (tmp_path / "meshes").mkdir()
  _write_stl(tmp_path / "meshes" / "gem.STL", _octahedron(np.array([0.031, 0.017, 0.023], np.float32)))
  xml = tmp_path / "gem.xml"
  text = ('<mujoco><compiler meshdir="meshes"/><asset><mesh name="gem" content_type="model/stl" file="gem.STL"/>'
          '</asset><worldbody><body><freejoint/><geom type="mesh" mesh="gem" density="800"/></body></worldbody></mujoco>')
  xml.write_text(text)
  before = tool._compile(xml, tmp_path / "meshes")
  size_in, size_out = tool.convert(xml)
  assert not (tmp_path / "meshes" / "gem.STL").exists() and (tmp_path / "meshes" / "gem.msh").is_file()
  assert size_out < size_in
  assert xml.read_text() == text.replace('content_type="model/stl" file="gem.STL"',
                                         'content_type="model/vnd.mujoco.msh" file="gem.msh"')
  after = tool._compile(xml, tmp_path / "meshes")
  assert tool._differences(before, after) == []
  assert int(after["mesh_vertnum"][0]) == 6 and int(after["mesh_facenum"][0]) == 8
  assert after["body_mass"][1] > 0  # the mesh's volume, hence its inertia, reached the model


def test_truncated_stl_is_refused_with_its_size(tool, tmp_path):
  stl = tmp_path / "cut.STL"
  _write_stl(stl, _octahedron(np.ones(3, np.float32)))
  stl.write_bytes(stl.read_bytes()[:-10])
  with pytest.raises(SystemExit, match=r"cut.STL: 474 bytes, but its header announces 8 faces \(484 bytes\)"):
    tool.stl_to_msh(stl, tmp_path / "cut.msh")
