"""The reports' verdict is the registry's gate outcome, their figures' titles do not overlap,
and both carry their provenance (rendered from a virtual-cell dataset, solved for real)."""

from __future__ import annotations

import re
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from monitor.sim.dataset import INTRINSICS_FILE, POSES_FILE, HandEyeOptions
from monitor.sim.dataset import generate_hand_eye_dataset as make_dataset
from monitor.sim.presets import camera_preset
from registry.calibrate.hand_eye import HandEyeRun, inputs_from_files, run_hand_eye
from registry.core.handeye import RobotNoise, Setup
from registry.core.intrinsics import solve_intrinsics
from registry.core.poses import PoseFormat, Units
from registry.core.targets import parse_target_spec
from registry.gates import GateThresholds
from registry.io.intrinsics_file import load_intrinsics_file
from registry.report import hand_eye as he_report
from registry.report import intrinsics as intr_report
from registry.report.html import HtmlReport
from registry.report.provenance import (
    ReportProvenance,
    add_provenance,
    iso_utc,
    provenance_of_version,
)
from registry.report.verdict import hand_eye_verdict, intrinsics_verdict
from registry.store import Registry
from tests.registry import factories
from tests.registry.core.test_intrinsics import synthetic_views

LIMITS = GateThresholds()
BOARD = "chessboard:9x6:0.025"


@pytest.mark.parametrize(
    ("mean_mm", "word", "css"),
    [(0.09, "good", "verdict-good"), (2.0, "usable", "verdict-acceptable"),
     (5.0, "suspect", "verdict-poor")],
)  # fmt: skip
def test_hand_eye_verdict_is_the_gate_outcome(mean_mm: float, word: str, css: str) -> None:
    v = hand_eye_verdict(mean_mm, 0.02, LIMITS)
    assert (v.word, v.css) == (word, css)
    assert v.text.startswith(f"Verdict: {word} — fixed-target consistency {mean_mm:.3f} mm")
    assert ("rejected by the acceptance gate" in v.text) == (word == "suspect")


def test_hand_eye_verdict_follows_configured_gates_and_error_diagnostics() -> None:
    strict = GateThresholds(hand_eye_consistency_good_mm=0.05, hand_eye_consistency_max_mm=0.08)
    assert hand_eye_verdict(0.06, 0.01, strict).word == "usable"
    assert hand_eye_verdict(0.09, 0.01, strict).word == "suspect"
    assert hand_eye_verdict(0.09, 2.0, LIMITS).word == "suspect"  # 2 deg > 1.5 deg
    v = hand_eye_verdict(0.09, 0.01, LIMITS, error_codes=("units-mismatch",))
    assert v.word == "not trustworthy" and "units-mismatch" in v.text


@pytest.mark.parametrize(("rms", "word"), [(0.1, "good"), (0.4, "acceptable"), (0.7, "poor")])
def test_intrinsics_verdict_is_the_gate_outcome(rms: float, word: str) -> None:
    assert intrinsics_verdict(rms, LIMITS).word == word


@pytest.fixture(scope="module")
def hand_eye_run(tmp_path_factory: pytest.TempPathFactory) -> HandEyeRun:
    out = tmp_path_factory.mktemp("he") / "he"
    fmt = PoseFormat.from_name("kuka")
    info = camera_preset("webcam-640", mount=Setup.EYE_IN_HAND)
    opts = HandEyeOptions(Setup.EYE_IN_HAND, 8, fmt, Units.MM, 0.05, 0.01)
    make_dataset(out, info, parse_target_spec(BOARD), opts, seed=4)
    inputs = inputs_from_files(
        Setup.EYE_IN_HAND,
        out,
        out / POSES_FILE,
        fmt,
        Units.MM,
        parse_target_spec(BOARD),
        load_intrinsics_file(out / INTRINSICS_FILE),
    )
    return run_hand_eye(inputs, robot_noise=RobotNoise(0.05, 0.01), workers=1)


def overlapping_texts(fig: Figure) -> list[tuple[str, str]]:
    """Pairs of titles, suptitle and axis labels whose rendered boxes intersect."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    texts = [fig._suptitle] if fig._suptitle is not None else []
    for ax in fig.axes:
        texts += [ax.title, ax.xaxis.label, ax.yaxis.label]
    boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in texts if t.get_text()]
    return [(a, b) for (a, ba), (b, bb) in combinations(boxes, 2) if ba.overlaps(bb)]


def test_no_figure_has_overlapping_titles(hand_eye_run: HandEyeRun) -> None:
    sol = solve_intrinsics(synthetic_views(np.random.default_rng(1)), (640, 480))
    figures = {
        "methods": he_report._methods_figure(hand_eye_run),
        "per-view": he_report._per_view_figure(hand_eye_run),
        "positions": he_report._positions_figure(hand_eye_run),
        "diversity": he_report._diversity_figure(hand_eye_run),
        "intrinsics per-view": intr_report._per_view_figure(sol),
        "residual field": intr_report._residual_field_figure(sol),
    }
    for name, fig in figures.items():
        assert not overlapping_texts(fig), (name, overlapping_texts(fig))


def provenance(**over: object) -> ReportProvenance:
    fields: dict[str, object] = {
        "created_ns": 1_765_000_000_123_456_789,
        "software": "calwatch 0.1.0",
        "opencv": "opencv 5.1.0",
        "camera": "C1",
        "lens": "L1",
        "target": BOARD,
        "dataset_hash": "sha256:" + "ab" * 32,
        "versions": (("intrinsics solved with", "intrinsics version 3 of C1/L1 (registry)"),),
    }
    fields.update(over)
    return ReportProvenance(**fields)  # type: ignore[arg-type]


def test_hand_eye_report_has_gate_verdict_and_provenance(
    hand_eye_run: HandEyeRun, tmp_path: Path
) -> None:
    report = HtmlReport("hand-eye")
    add_provenance(report, provenance())
    he_report.add_hand_eye_section(report, hand_eye_run, LIMITS)
    text = report.write(tmp_path / "he.html").read_text()
    mean = hand_eye_run.result.residuals.consistency_mean_mm
    assert mean < 1.0
    assert (
        "Verdict: good — fixed-target consistency" in text
        and "usable" not in text.split("Verdict:")[1].split("(good")[0]
    )
    for needle in (
        "2025-12-06T05:46:40Z",
        "calwatch 0.1.0",
        "opencv 5.1.0",
        BOARD,
        "sha256:" + "ab" * 32,
        "intrinsics version 3 of C1/L1 (registry)",
    ):
        assert needle in text, needle
    assert text.count("data:image/png;base64,") == 4


def test_iso_utc() -> None:
    assert iso_utc(0) == "1970-01-01T00:00:00Z"
    assert iso_utc(1_765_000_000_999_999_999) == "2025-12-06T05:46:40Z"
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", iso_utc(1_800_000_000 * 10**9))


def test_provenance_of_a_registered_version(migrated_url: str) -> None:
    """A report on a stored version (the demo's): its recorded software, OpenCV and dataset,
    the intrinsics version it was solved with, and itself."""
    with Registry.open(migrated_url) as reg:
        reg.register(factories.intrinsics(), reason="t", dataset_hash="sha256:" + "cd" * 32)
        he = reg.register(factories.hand_eye(1), reason="t", dataset_hash="sha256:" + "ef" * 32)
    p = provenance_of_version(he.version, BOARD, 1_765_000_000 * 10**9)
    rows = dict((a, b) for a, b in p.rows())
    assert rows["dataset hash"] == "sha256:" + "ef" * 32
    assert rows["software"] == he.version.provenance.software_version
    assert rows["OpenCV"] == he.version.provenance.opencv_version
    assert rows["intrinsics solved with"] == "intrinsics version 1"
    short = he.version.content_hash.removeprefix("sha256:")[:12]
    assert rows["registered as"] == f"hand-eye version 1 {short} (active)"
    assert rows["report date (UTC)"] == "2025-12-06T05:46:40Z"
