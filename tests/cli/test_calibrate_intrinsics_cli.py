from __future__ import annotations

import json
from pathlib import Path

import pytest

from registry.artefacts import ArtefactKind, StreamKey
from registry.store import Registry
from tests.cli.helpers import calwatch
from tests.registry.dbs import snapshot

CHESS = "opencv_samples_chessboard_9x6"


@pytest.fixture(autouse=True)
def _own_data_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The detection cache lives in the data directory: never the user's, never shared."""
    monkeypatch.setenv("CALWATCH_DATA_DIR", str(tmp_path / "data"))


def test_calibrate_register_and_report_on_real_images(
    shared_data: Path, migrated_url: str, tmp_path: Path
) -> None:
    images = str(shared_data / CHESS / "left*.jpg")
    report = tmp_path / "report.html"
    r = calwatch(
        "--db",
        migrated_url,
        "calibrate",
        "intrinsics",
        "--camera",
        "C1",
        "--lens",
        "L1",
        "--target",
        "chessboard:9x6:0.025",
        "--images",
        images,
        "--fix-aspect-ratio",
        "--register",
        "--report",
        str(report),
        "--json",
        "--workers",
        "2",
    )
    assert r.code == 0, r.err
    out = json.loads(r.out)
    assert out["registered"]["version"] == 1 and out["registered"]["activated"]
    # 0.392 px RMS, as the reference left_intrinsics.yml: "acceptable" (0.3 <= RMS < 0.5).
    assert out["residuals"]["quality"] == "acceptable"
    assert abs(out["residuals"]["rms_px"] - 0.3926) < 0.03
    assert len(out["residuals"]["views_used"]) == 13
    assert report.is_file() and "data:image/png;base64," in report.read_text()
    with Registry.open(migrated_url) as reg:
        v = reg.active(StreamKey(kind=ArtefactKind.INTRINSICS, camera="C1", lens="L1"))
        assert v is not None
        assert v.provenance.dataset_hash == out["dataset_hash"]
        assert v.artefact.residuals is not None
        assert abs(v.artefact.residuals.rms_px - out["residuals"]["rms_px"]) < 1e-12  # type: ignore[union-attr]
        assert v.artefact.payload.target_spec == "chessboard:9x6:0.025"  # type: ignore[union-attr]


def test_a_wrong_target_is_refused_and_registers_nothing(
    shared_data: Path, migrated_url: str
) -> None:
    before = snapshot(migrated_url)
    code, err = _wrong_target(migrated_url, shared_data)
    # A 7x5 sub-pattern is found inside the 9x6 board in a few views, at random offsets: the fit
    # is nonsense and must be refused, not registered (exit 11: a verdict against).
    assert code == 11
    assert "error diagnostics (reprojection-high): nothing registered" in err
    assert snapshot(migrated_url) == before


def test_bad_spec_and_missing_images_name_the_problem(tmp_path: Path) -> None:
    r = calwatch(
        "calibrate",
        "intrinsics",
        "--camera",
        "C",
        "--lens",
        "L",
        "--target",
        "chessboard:9x6",
        "--images",
        str(tmp_path),
    )
    assert r.code == 1 and "invalid target spec 'chessboard:9x6'" in r.err
    r = calwatch(
        "calibrate",
        "intrinsics",
        "--camera",
        "C",
        "--lens",
        "L",
        "--target",
        "chessboard:9x6:0.025",
        "--images",
        str(tmp_path),
    )
    assert r.code == 1 and "no images found" in r.err


def _wrong_target(db_url: str, shared_data: Path, *extra: str) -> tuple[int, str]:
    """``calibrate intrinsics --register`` of a fit with error diagnostics (a 7x5 sub-pattern
    of the 9x6 board: reprojection-high)."""
    r = calwatch(
        "--db",
        db_url,
        "calibrate",
        "intrinsics",
        "--camera",
        "C1",
        "--lens",
        "L1",
        "--target",
        "chessboard:7x5:0.025",
        "--images",
        str(shared_data / CHESS / "left0*.jpg"),
        "--register",
        "--workers",
        "1",
        *extra,
    )
    return r.code, r.err


def test_force_without_a_reason_is_refused_and_with_one_it_is_recorded(
    shared_data: Path, migrated_url: str
) -> None:
    """Issue 13: --force without --reason exited 0, activated the failed fit and recorded
    "calibrated from 8 images" as the reason."""
    before = snapshot(migrated_url)
    for reason in ([], ["--reason", " "]):
        code, err = _wrong_target(migrated_url, shared_data, "--force", *reason)
        assert code == 1 and "--force needs a --reason" in err, err
        assert snapshot(migrated_url) == before
    why = "bench test of the refusal path"
    code, err = _wrong_target(migrated_url, shared_data, "--force", "--reason", why)
    assert code == 0, err
    key = StreamKey(kind=ArtefactKind.INTRINSICS, camera="C1", lens="L1")
    with Registry.open(migrated_url) as reg:
        (event,) = reg.history(key)
        assert event.reason == why and event.forced  # past the failed gate, with its reason
        v = reg.active(key)
        assert v is not None and v.provenance.reason == why
