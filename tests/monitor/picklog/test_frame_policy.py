"""The frame policy: which picks keep their frame (metadata always), fiducial-check frames always,
kept successes downscaled/JPEG and still valid Foxglove images; skipped frames are counted as
skipped, never as dropped; the configuration refuses what it cannot mean."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from prometheus_client import CollectorRegistry
from pydantic import ValidationError

from monitor.config import PickLogSettings
from monitor.picklog import (
    FrameFormat,
    FramePolicy,
    FramePreset,
    FrameRule,
    PickLogger,
    PickOutcome,
    Topics,
    read_picks,
    verify_file,
)
from monitor.picklog.frame_policy import CHECK_KIND, FrameSampler
from registry.errors import InvalidInput
from tests.monitor.picklog import synth
from tests.monitor.picklog.test_js_reader import check_against_statistics


def metric(reg: CollectorRegistry, name: str, **labels: str) -> float:
    return reg.get_sample_value(name, labels) or 0.0


def log_picks(d: Path, policy: FramePolicy, outcomes: list[PickOutcome], **kw: Any) -> Any:
    reg = CollectorRegistry()
    rng = np.random.default_rng(4)
    with PickLogger(
        d,
        [synth.calibration()],
        registry=reg,
        frame_policy=policy,
        max_queued_frames=100,
        max_frame_wait_s=None,
    ) as lg:
        for i, outcome in enumerate(outcomes):
            p = synth.pick(i, rng)
            app = dict(p.application) | kw.get("application", {})
            lg.log(type(p)(**{**p.__dict__, "outcome": outcome, "application": app}))
    (f,) = sorted(d.glob("*.mcap"))
    return reg, f, {s.record.pick_id: s for s in read_picks(f)}


def test_failed_plus_every_n_keeps_failures_and_every_nth_success(tmp_path: Path) -> None:
    outcomes = [PickOutcome.SUCCESS] * 9 + [PickOutcome.MISS, PickOutcome.COLLISION]
    policy = FramePolicy(FramePreset.FAILED_EVERY_N, every_n=4)
    reg, f, stored = log_picks(tmp_path, policy, outcomes)
    assert len(stored) == 11  # every pick's metadata is written
    kept = sorted(pid for pid, s in stored.items() if s.record.frame.encoding is not None)
    assert kept == ["p000000", "p000004", "p000008", "p000009", "p000010"]
    skipped = [s for s in stored.values() if s.record.frame.skipped]
    assert len(skipped) == 6 and not any(s.record.frame.dropped for s in skipped)
    assert metric(reg, "calwatch_pick_frames_kept_total", camera="cam0") == 5
    assert metric(reg, "calwatch_pick_frames_skipped_total", camera="cam0") == 6
    for reason in ("overload", "late", "encode_error", "write_error"):  # a skip is no drop
        assert metric(reg, "calwatch_pick_frames_dropped_total", camera="cam0", reason=reason) == 0
    assert verify_file(f).ok


def test_fiducial_check_frames_are_kept_under_policy_none(tmp_path: Path) -> None:
    policy = FramePolicy(FramePreset.NONE)
    outcomes = [PickOutcome.UNKNOWN] * 3
    _, _, stored = log_picks(tmp_path, policy, outcomes, application={"kind": CHECK_KIND})
    assert all(s.record.frame.encoding == "png" for s in stored.values())
    _, _, others = log_picks(tmp_path / "b", policy, outcomes)
    assert all(s.record.frame.encoding is None for s in others.values())


def test_kinds_override_outcomes_and_unknown_counts_as_failed() -> None:
    policy = FramePolicy(
        FramePreset.FAILED, outcomes={PickOutcome.MISS: FrameRule.SKIP}, kinds={"x": FrameRule.KEEP}
    )
    s = FrameSampler(policy)
    assert not s.choose("c", PickOutcome.SUCCESS, {}).keep
    assert not s.choose("c", PickOutcome.MISS, {}).keep
    assert s.choose("c", PickOutcome.UNKNOWN, {}).keep
    assert s.choose("c", PickOutcome.SUCCESS, {"kind": "x"}).keep


def test_kept_successes_are_scaled_jpeg_that_foxglove_readers_decode(
    tmp_path: Path, node_reader: Any
) -> None:
    policy = FramePolicy(FramePreset.ALL, success_format=FrameFormat.JPEG, success_scale=0.5)
    _, f, stored = log_picks(tmp_path, policy, [PickOutcome.SUCCESS, PickOutcome.MISS])
    ok, miss = stored["p000000"].record.frame, stored["p000001"].record.frame
    assert (ok.encoding, ok.width_px, ok.height_px) == ("jpeg", synth.W // 2, synth.H // 2)
    assert (miss.encoding, miss.width_px, miss.height_px) == ("png", synth.W, synth.H)
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

    with open(f, "rb") as fh:
        images = [
            CompressedImage.FromString(m.data)
            for _, c, m in make_reader(fh).iter_messages()
            if c.topic == Topics.image("cam0")
        ]
    assert [i.format for i in images] == ["jpeg", "png"]
    small = cv2.imdecode(np.frombuffer(images[0].data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert small.shape == (synth.H // 2, synth.W // 2)
    for mode in ("indexed", "stream"):
        check_against_statistics(node_reader(mode, f))


def test_config_refuses_dropping_check_frames_and_bad_values() -> None:
    with pytest.raises(ValidationError, match=r"fiducial checks' frames .* always kept"):
        PickLogSettings(frame_kinds={CHECK_KIND: "every-n"})
    with pytest.raises(ValidationError, match="frame_outcomes"):
        PickLogSettings(frame_outcomes={"missed": "skip"})
    with pytest.raises(ValidationError, match="success_frame_scale"):
        PickLogSettings(success_frame_scale=0)
    with pytest.raises(InvalidInput, match="every_n"):
        FramePolicy(every_n=0)
    s = PickLogSettings(frame_policy="failed", frame_outcomes={"unknown": "skip"})
    assert s.frames().rule(PickOutcome.UNKNOWN, None) is FrameRule.SKIP
