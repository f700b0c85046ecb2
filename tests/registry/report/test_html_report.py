from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from registry.core.intrinsics import solve_intrinsics
from registry.gates import GateThresholds
from registry.report.html import HtmlReport
from registry.report.intrinsics import add_intrinsics_section
from tests.registry.core.test_intrinsics import synthetic_views


def test_intrinsics_report_is_self_contained(tmp_path: Path) -> None:
    sol = solve_intrinsics(synthetic_views(np.random.default_rng(1)), (640, 480))
    report = HtmlReport("calibration of cam 1234")
    add_intrinsics_section(report, sol, GateThresholds())
    out = report.write(tmp_path / "report.html")
    text = out.read_text()
    assert text.count("data:image/png;base64,") == 2
    assert not re.search(r"(src|href)=\"https?:", text)
    assert f"{sol.K[0, 0]:.3f}" in text
    assert "Verdict: good — RMS reprojection" in text
    assert list(tmp_path.iterdir()) == [out]  # no temp file left behind
