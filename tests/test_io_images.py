"""The one image lister and stem lookup (io/images.py) that detection, evaluation, SfM and the pose readers share."""

import pytest

from satsplat_addon.errors import SatSplatError
from satsplat_addon.io.images import IMAGE_EXTENSIONS, image_with_stem, list_images


def test_list_images_filters_sorts_and_refuses_clashes(tmp_path):
    for name in ("b.PNG", "a.jpg", "c.tiff", "notes.txt", "d.exr"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "sub.png").mkdir()
    assert [p.name for p in list_images(tmp_path)] == ["a.jpg", "b.PNG", "c.tiff"]
    with pytest.raises(SatSplatError, match="structure from motion needs at least 4 images, found 3"):
        list_images(tmp_path, minimum=4, what="structure from motion")
    (tmp_path / "a.png").write_bytes(b"x")
    with pytest.raises(SatSplatError, match="a.jpg and a.png share a name"):
        list_images(tmp_path)
    with pytest.raises(SatSplatError, match="no images"):
        list_images(tmp_path / "sub.png")
    with pytest.raises(SatSplatError, match="image folder not found"):
        list_images(tmp_path / "none")


def test_image_with_stem_tries_every_extension_in_both_cases(tmp_path):
    assert ".webp" in IMAGE_EXTENSIONS and ".bmp" in IMAGE_EXTENSIONS
    (tmp_path / "r_0.JPG").write_bytes(b"x")
    (tmp_path / "r_1.webp").write_bytes(b"x")
    assert image_with_stem(tmp_path / "r_0") == tmp_path / "r_0.JPG"
    assert image_with_stem(tmp_path / "r_1") == tmp_path / "r_1.webp"
    assert image_with_stem(tmp_path / "r_2") is None
