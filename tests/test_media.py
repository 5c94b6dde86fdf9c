"""Images and videos the CLIs write: palette PNGs that keep the picture, mp4s that read back frame for frame."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from coordex.utils.render import save_png, save_video


def _picture() -> np.ndarray:
  """A sky gradient over a checker floor, as the renders look."""
  y, x = np.mgrid[0:120, 0:160]
  sky = np.stack([120 + y // 2, 160 + y // 3, 220 - y // 4], axis=-1)
  floor = np.where(((x // 16 + y // 16) % 2)[..., None] == 0, [60, 70, 90], [110, 120, 140])
  return np.where((y < 50)[..., None], sky, floor).astype(np.uint8)


def test_png_is_a_palette_image_close_to_the_original(tmp_path):
  pixels = _picture()
  save_png(tmp_path / "a.png", np.concatenate([pixels, np.full((*pixels.shape[:2], 1), 255, np.uint8)], -1))
  image = Image.open(tmp_path / "a.png")
  assert image.mode == "P" and image.size == (160, 120)
  back = np.asarray(image.convert("RGB")).astype(int)
  assert np.abs(back - pixels).max() <= 8
  save_png(tmp_path / "b.png", pixels, colors=4)  # fewer colours than the picture has: the nearest of 4
  assert len(Image.open(tmp_path / "b.png").getcolors()) <= 4
  with pytest.raises(ValueError, match="colors=300; a palette PNG holds 2 to 256 colours"):
    save_png(tmp_path / "c.png", pixels, colors=300)


def test_mp4_reads_back_with_its_frame_count_and_size(tmp_path):
  imageio = pytest.importorskip("imageio.v2")
  frames = [np.roll(_picture(), 4 * i, axis=1) for i in range(10)]
  save_video(tmp_path / "a.mp4", frames, fps=10)
  back = imageio.mimread(tmp_path / "a.mp4", memtest=False)
  assert len(back) == 10 and back[0].shape == (120, 160, 3)
  assert np.abs(back[5].astype(int) - frames[5]).mean() < 6
