"""The detection cache: a hit is the same detection; anything that changes the corners misses;
a damaged entry is never trusted, and is rewritten."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from registry import detection_cache as dc
from registry.calibrate.batch_detect import ImageDetection, detect_images
from registry.core.camera import CameraModel
from registry.core.detect import CornerRefinement, detect_target
from registry.core.targets import parse_target_spec
from registry.detection_cache import DetectionCache

SPEC = parse_target_spec("chessboard:9x6:0.025")


@pytest.fixture
def images(shared_data: Path, tmp_path: Path) -> list[Path]:
    """Two of OpenCV's 9x6 views, copied so a test may change them."""
    out = []
    for name in ("left01.jpg", "left02.jpg"):
        dst = tmp_path / "imgs" / name
        dst.parent.mkdir(exist_ok=True)
        shutil.copy(shared_data / "opencv_samples_chessboard_9x6" / name, dst)
        out.append(dst)
    return out


def _entries(cache: DetectionCache) -> list[Path]:
    return sorted(cache.directory.rglob("*.json"))


def _same(a: list[ImageDetection], b: list[ImageDetection]) -> None:
    for x, y in zip(a, b, strict=True):
        assert x.image_size == y.image_size and x.detection and y.detection
        np.testing.assert_array_equal(x.detection.image_points, y.detection.image_points)
        np.testing.assert_array_equal(x.detection.object_points, y.detection.object_points)
        np.testing.assert_array_equal(x.detection.ids, y.detection.ids)
        assert x.detection.min_corners == y.detection.min_corners


def test_a_hit_returns_the_identical_detection(images: list[Path], tmp_path: Path) -> None:
    plain = detect_images(images, SPEC, workers=1)
    cold = DetectionCache(tmp_path / "cache")
    first = detect_images(images, SPEC, workers=2, cache=cold)
    assert (cold.hits, cold.misses) == (0, 2) and len(_entries(cold)) == 2
    warm = DetectionCache(tmp_path / "cache")
    second = detect_images(images, SPEC, workers=2, cache=warm)
    assert (warm.hits, warm.misses, warm.rejected) == (2, 0, 0)
    _same(plain, first)
    _same(plain, second)  # bit for bit, not merely close
    assert not list((tmp_path / "cache").rglob(".tmp-*"))  # no temporary file left behind


def test_a_changed_image_spec_refinement_or_detector_misses(
    images: list[Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    root = tmp_path / "cache"
    detect_images(images, SPEC, workers=1, cache=DetectionCache(root))

    def misses(spec_text: str = SPEC.to_string(), **kw: CornerRefinement) -> int:
        c = DetectionCache(root)
        detect_images(images[:1], parse_target_spec(spec_text), workers=1, cache=c, **kw)
        return c.misses

    assert misses() == 0
    assert misses("chessboard:9x6:0.024") == 1  # another square size: other object points
    assert misses(refinement=CornerRefinement.CALWATCH) == 1
    monkeypatch.setattr(dc, "detector_version", lambda: "sha256:another-detector")
    assert misses() == 1
    monkeypatch.undo()
    data = bytearray(images[0].read_bytes())
    data[-3] ^= 0x01  # one bit of the JPEG's last scan
    images[0].write_bytes(bytes(data))
    assert misses() == 1


@pytest.mark.parametrize(
    "damage",
    ["truncated", "number changed", "shape changed", "not json", "another image's entry"],
)
def test_a_damaged_entry_is_recomputed_and_rewritten(
    images: list[Path], tmp_path: Path, damage: str
) -> None:
    root = tmp_path / "cache"
    reference = detect_images(images[:1], SPEC, workers=1, cache=DetectionCache(root))
    (entry,) = _entries(DetectionCache(root))
    text = entry.read_text()
    body = json.loads(text)
    if damage == "truncated":
        entry.write_text(text[: len(text) // 2])
    elif damage == "number changed":  # a plausible corner moved 1 px: only the checksum tells
        body["image_points"][0] += 1.0
        entry.write_text(json.dumps(body))
    elif damage == "shape changed":  # consistent checksum, arrays that cannot be a detection
        body.pop("checksum")
        body["image_points"] = body["image_points"][:-2]
        entry.write_text(json.dumps({**body, "checksum": dc._checksum(body)}))
    elif damage == "not json":
        entry.write_bytes(b"\x00\xff" * 10)
    else:  # a whole entry of another image copied over this one
        detect_images(images[1:], SPEC, workers=1, cache=DetectionCache(root))
        other = next(p for p in _entries(DetectionCache(root)) if p != entry)
        shutil.copy(other, entry)
    cache = DetectionCache(root)
    again = detect_images(images[:1], SPEC, workers=1, cache=cache)
    assert (cache.hits, cache.rejected) == (0, 1)
    _same(reference, again)
    healed = DetectionCache(root)
    detect_images(images[:1], SPEC, workers=1, cache=healed)
    assert healed.hits == 1  # the entry was rewritten whole


def test_a_cache_that_cannot_be_written_costs_speed_not_the_result(
    images: list[Path], tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    blocker = tmp_path / "cache"
    blocker.write_text("a file where the cache folder should be")
    cache = DetectionCache(blocker)
    out = detect_images(images, SPEC, workers=1, cache=cache)
    assert all(d.detection is not None and d.detection.n == 54 for d in out)
    assert cache.misses == 2
    warned = [r for r in caplog.records if "cannot write detection cache" in r.getMessage()]
    assert len(warned) == 1  # said once, not once per image


def test_unreadable_images_are_reported_and_not_cached(tmp_path: Path) -> None:
    bad = tmp_path / "truncated.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    cache = DetectionCache(tmp_path / "cache")
    (out,) = detect_images([bad, tmp_path / "missing.png"], SPEC, workers=1, cache=cache)[:1]
    assert out.detection is None and "not a readable image" in (out.error or "")
    assert _entries(cache) == []


def _camera(fx: float = 530.0, k1: float = -0.25) -> CameraModel:
    K = np.array([[fx, 0.0, 320.0], [0.0, fx, 240.0], [0.0, 0.0, 1.0]])
    return CameraModel(K, np.array([k1, 0.1, 0.0, 0.0, 0.0]), (640, 480))


def test_the_corner_space_and_the_intrinsics_are_part_of_the_key(
    images: list[Path], tmp_path: Path
) -> None:
    root = tmp_path / "cache"
    cam = _camera()
    undist = detect_images(images, SPEC, workers=1, cache=DetectionCache(root), camera=cam)
    img = cv2.imread(str(images[0]), cv2.IMREAD_GRAYSCALE)
    direct = detect_target(img, SPEC, camera=cam)
    assert undist[0].detection is not None
    np.testing.assert_array_equal(undist[0].detection.image_points, direct.image_points)

    def misses(camera: CameraModel | None) -> int:
        c = DetectionCache(root)
        got = detect_images(images[:1], SPEC, workers=1, cache=c, camera=camera)
        if camera is not None and c.hits:
            assert got[0].detection is not None
            np.testing.assert_array_equal(got[0].detection.image_points, direct.image_points)
        return c.misses

    assert misses(cam) == 0
    assert misses(_camera()) == 0  # equal intrinsics, another object: a hit
    assert misses(None) == 1  # refined in the image: other corners
    assert misses(_camera(fx=531.0)) == 1  # another K
    assert misses(_camera(k1=-0.26)) == 1  # other distortion
    plain = detect_images(images[:1], SPEC, workers=1)[0].detection
    assert plain is not None and not np.array_equal(plain.image_points, direct.image_points)


def test_an_image_of_another_size_than_the_camera_is_returned_undetected(
    images: list[Path],
) -> None:
    cam = CameraModel(_camera().K, _camera().dist, (800, 600))
    got = detect_images(images[:1], SPEC, workers=1, camera=cam)
    assert got[0].detection is None and got[0].image_size == (640, 480)
