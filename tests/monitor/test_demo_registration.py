"""The demo registers through the registration policy, as ``calibrate --register`` does: a
solution with error diagnostics stops it instead of becoming the calibration it monitors."""

from __future__ import annotations

import pytest

from monitor.demo import register_step
from registry.errors import AcceptanceGateFailed, CalibrationRefused
from registry.store import Registry
from tests.registry import factories as f
from tests.registry.dbs import db_url, migrated_url, snapshot  # noqa: F401


def test_the_demo_registration_step_refuses_error_diagnostics(migrated_url: str) -> None:  # noqa: F811
    reg = Registry.open(migrated_url, author="demo")
    errors = [{"code": "units-mismatch", "severity": "error", "message": "x1000"}]
    with pytest.raises(CalibrationRefused, match="units-mismatch"):
        register_step(reg, f.intrinsics(), errors, reason="demo: calibrated", dataset_hash="d")
    assert snapshot(migrated_url) == (0, 0, 0)
    with pytest.raises(AcceptanceGateFailed):  # a failed gate stops it too (stored rejected)
        register_step(reg, f.intrinsics(rms_px=0.9), [], reason="demo", dataset_hash="d")
    done = register_step(reg, f.intrinsics(1201.0), [], reason="demo: calibrated", dataset_hash="d")
    assert done.activated and done.version.provenance.reason == "demo: calibrated"
    assert done.version.provenance.dataset_hash == "d"
    reg.close()
