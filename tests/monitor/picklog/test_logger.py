"""PickLogger end to end on real files: records, poses through the calibration, drops, metrics,
rotation, calibration change, index entries."""

from __future__ import annotations

import dataclasses
import json
import threading
import time
from concurrent.futures import Future
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from prometheus_client import CollectorRegistry

from monitor.picklog import (
    EncoderKind,
    FrameFormat,
    InvalidPick,
    LogOutcome,
    PickIndexEntry,
    PickLogClosed,
    PickLogger,
    Rotation,
    Topics,
    read_picks,
    verify_file,
)
from monitor.picklog.calibration import GraspOffset
from monitor.picklog.encoder import EncodedFrame, FrameEncoder
from monitor.picklog.pickfile import FileHeader
from monitor.review.lookup import file_calibration
from registry.core.frames import FramedTransform
from tests.monitor.picklog import synth


def metric(reg: CollectorRegistry, name: str, **labels: str) -> float:
    value = reg.get_sample_value(name, labels)
    return 0.0 if value is None else value


def files(d: Path, pattern: str = "*.mcap") -> list[Path]:
    return sorted(d.glob(pattern))


def test_round_trip_records_poses_and_frames(tmp_path: Path) -> None:
    reg = CollectorRegistry()
    rng = np.random.default_rng(1)
    cal = synth.calibration()
    picks = [synth.pick(i, rng) for i in range(12)]
    with PickLogger(
        tmp_path, [cal], registry=reg, max_queued_frames=100, max_frame_wait_s=None
    ) as lg:
        for p in picks:
            lg.log(p)
    (f,) = files(tmp_path)
    assert not files(tmp_path, "*.active")
    report = verify_file(f)
    assert report.ok, report.problems
    assert report.picks == 12
    stored = list(read_picks(f))
    assert [s.record.pick_id for s in stored] == [p.pick_id for p in picks]
    for s, p in zip(stored, picks, strict=True):
        assert s.complete
        r = s.record
        # base-frame pose computed independently: p_base = R_bc (R_co p + t_co) + t_bc
        X = cal.hand_eye.matrix
        expected = X @ p.T_cam_obj.matrix
        np.testing.assert_allclose(r.T_base_obj.matrix, expected, atol=1e-12)
        assert r.T_base_grasp is not None
        np.testing.assert_allclose(
            r.T_base_grasp.t, expected[:3, :3] @ [0, 0, 0.02] + expected[:3, 3]
        )
        assert r.calibration_versions == {"intrinsics": 3, "hand-eye": 2, "grasp": 1}
        assert r.outcome == p.outcome
        np.testing.assert_allclose(np.array(r.uv_px), p.uv_px)
        # the frame decodes back to the exact pixels (PNG is lossless)
        from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

        img = CompressedImage.FromString(s.raw[Topics.image("cam0")][0])
        assert img.format == "png"
        assert p.frame is not None
        decoded = cv2.imdecode(np.frombuffer(img.data, np.uint8), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(decoded, p.frame)
    assert metric(reg, "calwatch_picks_logged_total", camera="cam0") == 12
    assert metric(reg, "calwatch_pick_log_queue_depth") == 0


def test_header_metadata_attachment_and_camera_calibration(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    with PickLogger(tmp_path, [synth.calibration()], registry=CollectorRegistry(), cell="c7") as lg:
        lg.log(synth.pick(0, rng))
    (f,) = files(tmp_path)
    with open(f, "rb") as fh:
        reader = make_reader(fh)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        atts = list(reader.iter_attachments())
        cal_msgs = [m for _, c, m in reader.iter_messages(topics=[Topics.calibration("cam0")])]
    assert meta["calwatch"]["cell"] == "c7"
    assert meta["calwatch"]["cameras"] == "cam0"
    assert meta["calwatch"]["version.opencv"] == cv2.__version__
    assert meta["calibration/cam0"]["hand-eye.version"] == "2"
    (att,) = atts
    assert att.name == "calibration/cam0.json"
    body = json.loads(att.data)
    assert body["setup"] == "eye-to-hand"
    np.testing.assert_allclose(body["K"], synth.calibration().camera.K)
    from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration

    (m,) = cal_msgs
    cc = CameraCalibration.FromString(m.data)
    assert (cc.width, cc.height, cc.distortion_model) == (synth.W, synth.H, "plumb_bob")
    np.testing.assert_allclose(np.array(cc.K).reshape(3, 3), synth.calibration().camera.K)
    assert cc.frame_id == "cam-cam0"


def test_eye_in_hand_needs_the_robot_pose(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    cal = synth.calibration(eye_in_hand=True)
    with PickLogger(tmp_path, [cal], registry=CollectorRegistry()) as lg:
        with pytest.raises(InvalidPick, match="eye-in-hand: the pick needs T_base_flange"):
            lg.log(synth.pick(0, rng, eye_in_hand=False))
        p = synth.pick(1, rng, eye_in_hand=True)
        lg.log(p)
    (s,) = list(read_picks(files(tmp_path)[0]))
    assert p.T_base_flange is not None
    expected = p.T_base_flange.matrix @ cal.hand_eye.matrix @ p.T_cam_obj.matrix
    np.testing.assert_allclose(s.record.T_base_obj.matrix, expected, atol=1e-12)
    assert s.record.topics.count(Topics.TF) == 4  # base->flange, flange->cam, cam->obj, obj->grasp


def test_unknown_camera_and_closed_logger(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    lg = PickLogger(tmp_path, [synth.calibration()], registry=CollectorRegistry())
    with pytest.raises(InvalidPick, match=r"no calibration set for camera 'cam9' \(known: cam0\)"):
        lg.log(synth.pick(0, rng, serial="cam9"))
    lg.close()
    lg.close()  # idempotent
    with pytest.raises(PickLogClosed):
        lg.log(synth.pick(1, rng))


def test_invalid_pick_arrays_are_refused() -> None:
    rng = np.random.default_rng(5)
    p = synth.pick(0, rng)
    import dataclasses

    with pytest.raises(InvalidPick, match=r"uv_px has shape \(4, 3\), expected \(N, 2\)"):
        dataclasses.replace(p, uv_px=np.zeros((4, 3)))
    with pytest.raises(InvalidPick, match=r"P_obj has shape \(3, 3\), expected \(4, 3\)"):
        dataclasses.replace(p, P_obj=np.zeros((3, 3)))
    with pytest.raises(InvalidPick, match="frame must be a uint8 or uint16"):
        dataclasses.replace(p, frame=np.zeros((4, 4), np.float32))
    with pytest.raises(InvalidPick, match="expected T_cam_obj, got T_obj_cam"):
        dataclasses.replace(p, T_cam_obj=p.T_cam_obj.inverse())


class _GatedEncoder(FrameEncoder):
    """A thread encoder that holds every frame until the test opens the gate."""

    def __init__(self, gate: threading.Event) -> None:
        super().__init__(FrameFormat.PNG, EncoderKind.THREAD, 1)
        self.gate = gate

    def submit(
        self, frame: np.ndarray, fmt: FrameFormat | None = None, scale: float = 1.0
    ) -> Future[EncodedFrame]:
        gate = self.gate

        def run() -> EncodedFrame:
            gate.wait(10)
            from monitor.picklog.encoder import encode_frame

            return encode_frame(frame, FrameFormat.PNG)

        return self._pool.submit(run)


def test_overload_drops_frames_first_keeps_metadata_and_counts(tmp_path: Path) -> None:
    reg = CollectorRegistry()
    rng = np.random.default_rng(6)
    gate = threading.Event()
    lg = PickLogger(
        tmp_path,
        [synth.calibration()],
        registry=reg,
        max_queued_frames=3,
        max_queued_picks=20,
        max_frame_wait_s=None,
    )
    lg._writer_thread.encoder.close()
    lg._writer_thread.encoder = _GatedEncoder(gate)  # the encoder is stuck: frames pile up
    latencies, outcomes = [], []
    for i in range(30):
        t = time.perf_counter()
        outcomes.append(lg.log(synth.pick(i, rng)))
        latencies.append(time.perf_counter() - t)
    assert max(latencies) < 0.05  # never blocks, even with the encoder stuck
    assert metric(reg, "calwatch_pick_frames_dropped_total", camera="cam0", reason="overload") >= 27
    dropped_picks = metric(reg, "calwatch_picks_dropped_total", camera="cam0", reason="overload")
    assert dropped_picks >= 30 - 20 - 3  # queue of 20 records plus what the writer holds
    # log() says what it did, as the metrics count it
    assert outcomes.count(LogOutcome.DROPPED) == dropped_picks
    frames = metric(reg, "calwatch_pick_frames_dropped_total", camera="cam0", reason="overload")
    assert outcomes.count(LogOutcome.FRAME_DROPPED) == frames - dropped_picks
    assert outcomes[:3] == [LogOutcome.QUEUED] * 3
    with lg._queue.cond:  # queued picks whose frame was dropped hold no reference to it (memory)
        queued = [it for it in lg._queue.items if not isinstance(it, FileHeader)]
        assert queued and all(it.pick.frame is None for it in queued if it.frame_dropped)
    gate.set()
    lg.close()
    logged = metric(reg, "calwatch_picks_logged_total", camera="cam0")
    assert logged + dropped_picks == 30
    stored = list(read_picks(files(tmp_path)[0]))
    assert len(stored) == logged
    with_frame = [s for s in stored if s.record.frame.encoding == "png"]
    assert len(with_frame) == 3
    dropped = [s for s in stored if s.record.frame.dropped]
    assert dropped and all(Topics.image("cam0") not in s.topics for s in dropped)
    assert all(s.complete for s in stored)


def test_each_part_is_logged_through_its_own_grasp_offset(tmp_path: Path) -> None:
    def offset(z: float) -> FramedTransform:
        return FramedTransform.from_R_t("obj", "grasp", np.eye(3), [0.0, 0.0, z])

    grasps = (
        GraspOffset("bracket-a", offset(0.03), 4),
        GraspOffset("bracket-a", offset(0.05), 7, gripper="vacuum"),
        GraspOffset("housing", offset(0.08), 2),
    )
    cal = dataclasses.replace(synth.calibration(), grasps=grasps)
    rng = np.random.default_rng(9)
    asked = [  # (part, gripper) -> expected z of T_obj_grasp and grasp version
        ((None, None), (0.02, None)),  # no part: the set's default offset, no grasp version
        (("bracket-a", None), (0.03, 4)),
        (("bracket-a", "vacuum"), (0.05, 7)),
        (("bracket-a", "fingers"), (0.03, 4)),  # no gripper-specific one: the part's
        (("housing", None), (0.08, 2)),
        (("unknown-part", None), (None, None)),  # never another part's offset
    ]
    with PickLogger(tmp_path, [cal], registry=CollectorRegistry()) as lg:
        for i, ((part, gripper), _) in enumerate(asked):
            p = dataclasses.replace(synth.pick(i, rng), part=part, gripper=gripper)
            assert lg.log(p) is LogOutcome.QUEUED
    (f,) = files(tmp_path)
    stored = list(read_picks(f))
    for s, ((part, gripper), (z, version)) in zip(stored, asked, strict=True):
        r = s.record
        assert (r.part, r.gripper) == (part, gripper)
        versions = {k: v for k, v in r.calibration_versions.items() if k != "grasp"}
        assert versions == {"intrinsics": 3, "hand-eye": 2}
        assert r.calibration_versions.get("grasp") == (1 if part is None else version)
        if z is None:
            assert r.T_base_grasp is None and Topics.T_BASE_GRASP not in s.topics
        else:
            assert r.T_base_grasp is not None
            expected = r.T_base_obj.matrix @ offset(z).matrix
            np.testing.assert_allclose(r.T_base_grasp.matrix, expected, atol=1e-12)
    # The file records every offset it may use, as review reads it back.
    back = file_calibration(f, "cam0")
    assert back.grasps == grasps
    with open(f, "rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert meta["calibration/cam0"]["grasp.bracket-a@vacuum.version"] == "7"


def test_a_retried_pick_is_written_once(tmp_path: Path) -> None:
    reg = CollectorRegistry()
    rng = np.random.default_rng(8)
    with PickLogger(tmp_path, [synth.calibration()], registry=reg, recent_ids=3) as lg:
        first = synth.pick(0, rng)
        assert lg.log(first) is LogOutcome.QUEUED
        assert lg.log(first) is LogOutcome.DUPLICATE  # a client retrying a pick that arrived
        for i in (1, 2, 3):
            assert lg.log(synth.pick(i, rng)) is LogOutcome.QUEUED
        # Only the last ``recent_ids`` ids are remembered: p0 has left them.
        assert lg.log(first) is LogOutcome.QUEUED
    ids = [s.record.pick_id for s in read_picks(files(tmp_path)[0])]
    assert ids == ["p000000", "p000001", "p000002", "p000003", "p000000"]
    assert metric(reg, "calwatch_picks_duplicate_total", camera="cam0") == 1


class _Clock:
    def __init__(self, t: int) -> None:
        self.t = t

    def __call__(self) -> int:
        return self.t


def test_rotation_by_duration_and_size_at_pick_boundaries(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    clock = _Clock(synth.T0_NS)
    rot = Rotation(max_bytes=10**9, max_duration_s=10.0)
    written = threading.Semaphore(0)
    with PickLogger(
        tmp_path / "d",
        [synth.calibration()],
        registry=CollectorRegistry(),
        rotation=rot,
        clock=clock,
        index_sink=lambda _: written.release(),
    ) as lg:
        for i in range(6):
            lg.log(synth.pick(i, rng, with_frame=False))
            assert written.acquire(timeout=10)  # the writer has read the clock for this pick
            clock.t += 4_000_000_000  # 4 s per pick: a new file every 3 picks
    fs = files(tmp_path / "d")
    assert [len(list(read_picks(f))) for f in fs] == [3, 3]
    rot = Rotation(max_bytes=60_000, max_duration_s=1e9)
    with PickLogger(
        tmp_path / "s",
        [synth.calibration()],
        registry=CollectorRegistry(),
        rotation=rot,
        max_queued_frames=100,
    ) as lg:
        for i in range(10):
            lg.log(synth.pick(i, rng))
    fs = files(tmp_path / "s")
    assert len(fs) > 2
    assert sum(len(list(read_picks(f))) for f in fs) == 10
    assert all(verify_file(f).ok for f in fs)


def test_calibration_change_starts_a_new_file_that_records_it(tmp_path: Path) -> None:
    rng = np.random.default_rng(8)
    entries: list[PickIndexEntry] = []
    cal = synth.calibration()
    with PickLogger(tmp_path, [cal], registry=CollectorRegistry(), index_sink=entries.append) as lg:
        lg.log(synth.pick(0, rng))
        new = type(cal)(
            **{
                **cal.__dict__,
                "versions": {"intrinsics": 4, "hand-eye": 3},
                "hand_eye": FramedTransform.identity("base", "cam"),
            }
        )
        lg.set_calibrations([new])
        lg.log(synth.pick(1, rng))
    f1, f2 = files(tmp_path)
    (r1,) = [s.record for s in read_picks(f1)]
    (r2,) = [s.record for s in read_picks(f2)]
    assert r1.calibration_versions["hand-eye"] == 2
    assert r2.calibration_versions == {"intrinsics": 4, "hand-eye": 3}
    np.testing.assert_allclose(r2.T_base_obj.matrix, r2.T_cam_obj.matrix, atol=1e-12)
    assert [(e.pick_id, e.file, e.sequence) for e in entries] == [
        ("p000000", f1, 1),
        ("p000001", f2, 1),
    ]


def test_jpeg_and_process_pool_encoder(tmp_path: Path) -> None:
    rng = np.random.default_rng(9)
    with PickLogger(
        tmp_path,
        [synth.calibration()],
        registry=CollectorRegistry(),
        frame_format=FrameFormat.JPEG,
        encoder_kind=EncoderKind.PROCESS,
        encoder_workers=1,
        max_frame_wait_s=2.0,
        max_queued_frames=10,
    ) as lg:
        picks = [synth.pick(i, rng) for i in range(3)]
        for p in picks:
            lg.log(p)
    stored = list(read_picks(files(tmp_path)[0]))
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

    for s, p in zip(stored, picks, strict=True):
        img = CompressedImage.FromString(s.raw[Topics.image("cam0")][0])
        assert img.format == "jpeg"
        decoded = cv2.imdecode(np.frombuffer(img.data, np.uint8), cv2.IMREAD_UNCHANGED)
        assert p.frame is not None
        assert np.abs(decoded.astype(int) - p.frame).mean() < 3.0  # lossy but close


def test_time_window_reads_use_half_open_bounds(tmp_path: Path) -> None:
    rng = np.random.default_rng(10)
    with PickLogger(tmp_path, [synth.calibration()], registry=CollectorRegistry()) as lg:
        for i in range(10):
            lg.log(synth.pick(i, rng, with_frame=False))
    (f,) = files(tmp_path)
    t = [synth.T0_NS + i * 10_000_000 for i in range(10)]
    got = [s.record.pick_id for s in read_picks(f, t[3], t[6])]
    assert got == ["p000003", "p000004", "p000005"]


def test_late_frames_are_dropped_so_metadata_meets_its_deadline(tmp_path: Path) -> None:
    reg = CollectorRegistry()
    rng = np.random.default_rng(14)
    gate = threading.Event()
    lg = PickLogger(tmp_path, [synth.calibration()], registry=reg, max_frame_wait_s=0.05)
    lg._writer_thread.encoder.close()
    lg._writer_thread.encoder = _GatedEncoder(gate)
    written: list[float] = []
    lg._writer_thread.index_sink = lambda e: written.append(time.monotonic())
    t0 = time.monotonic()
    lg.log(synth.pick(0, rng))
    deadline = time.monotonic() + 5
    while not written and time.monotonic() < deadline:
        time.sleep(0.005)
    assert written and written[0] - t0 < 0.5  # did not wait for the stuck encoder
    gate.set()
    lg.close()
    assert metric(reg, "calwatch_pick_frames_dropped_total", camera="cam0", reason="late") == 1
    (s,) = list(read_picks(files(tmp_path)[0]))
    assert s.record.frame.dropped and s.complete


def test_retention_runs_after_each_rotation(tmp_path: Path) -> None:
    from monitor.picklog import Retention

    rng = np.random.default_rng(15)
    with PickLogger(
        tmp_path,
        [synth.calibration()],
        registry=CollectorRegistry(),
        rotation=Rotation(max_bytes=30_000, max_duration_s=1e9),
        retention=Retention(max_age_s=None, max_total_bytes=150_000),
        max_queued_frames=100,
        max_frame_wait_s=None,
    ) as lg:
        for i in range(40):
            lg.log(synth.pick(i, rng))
    fs = files(tmp_path)
    ids = [s.record.pick_id for f in fs for s in read_picks(f)]
    assert sum(f.stat().st_size for f in fs[:-1]) <= 150_000  # the last file came after it ran
    assert ids == [f"p{i:06d}" for i in range(40 - len(ids), 40)]  # the newest picks are kept
    assert len(ids) < 40


def test_a_failing_index_sink_does_not_stop_the_log(tmp_path: Path) -> None:
    rng = np.random.default_rng(16)

    def sink(entry: PickIndexEntry) -> None:
        raise RuntimeError("index database unreachable")

    with PickLogger(
        tmp_path, [synth.calibration()], registry=CollectorRegistry(), index_sink=sink
    ) as lg:
        for i in range(3):
            lg.log(synth.pick(i, rng, with_frame=False))
    assert len(list(read_picks(files(tmp_path)[0]))) == 3


def test_metrics_exposition_passes_promtool(tmp_path: Path) -> None:
    import shutil
    import subprocess

    from prometheus_client import generate_latest

    from tests.conftest import require_service

    require_service(shutil.which("promtool") is not None, "promtool (Debian prometheus) missing")
    reg = CollectorRegistry()
    rng = np.random.default_rng(17)
    with PickLogger(tmp_path, [synth.calibration()], registry=reg) as lg:
        lg.log(synth.pick(0, rng))
    text = generate_latest(reg)
    assert b'calwatch_picks_logged_total{camera="cam0"} 1.0' in text
    out = subprocess.run(
        ["promtool", "check", "metrics"], input=text, capture_output=True, check=False
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_a_dead_encoder_process_costs_frames_not_the_log(tmp_path: Path) -> None:
    import os
    import signal

    reg = CollectorRegistry()
    rng = np.random.default_rng(18)
    lg = PickLogger(
        tmp_path,
        [synth.calibration()],
        registry=reg,
        encoder_kind=EncoderKind.PROCESS,
        encoder_workers=1,
        max_frame_wait_s=5.0,
    )
    pool = lg._writer_thread.encoder._pool
    for pid in list(pool._processes):  # type: ignore[attr-defined]
        os.kill(pid, signal.SIGKILL)  # the pool's own worker, started by this test
    time.sleep(0.5)
    for i in range(4):
        lg.log(synth.pick(i, rng))
        time.sleep(0.3)
    lg.close()
    stored = list(read_picks(files(tmp_path)[0]))
    assert [s.record.pick_id for s in stored] == [f"p{i:06d}" for i in range(4)]
    assert all(s.complete for s in stored)
    assert lg._writer_thread.encoder._pool is not pool  # a new pool took over
    lost = metric(reg, "calwatch_pick_frames_dropped_total", camera="cam0", reason="encode_error")
    encoded = [s for s in stored if s.record.frame.encoding == "png"]
    assert len(encoded) + lost == 4 and len(encoded) >= 3


def test_one_logger_per_directory(tmp_path: Path) -> None:
    from monitor.picklog import PickLogWriteError, directory_in_use

    rng = np.random.default_rng(19)
    written = threading.Event()
    with PickLogger(
        tmp_path,
        [synth.calibration()],
        registry=CollectorRegistry(),
        index_sink=lambda _: written.set(),
    ) as lg:
        lg.log(synth.pick(0, rng, with_frame=False))
        assert written.wait(10)
        assert directory_in_use(tmp_path)
        with pytest.raises(PickLogWriteError, match=r"another pick logger writes here \(pid \d+\)"):
            PickLogger(tmp_path, [synth.calibration()], registry=CollectorRegistry())
        assert files(tmp_path, "*.mcap.active")  # the first logger's open file is untouched
    assert not directory_in_use(tmp_path)
    with PickLogger(tmp_path, [synth.calibration()], registry=CollectorRegistry()):
        pass


def test_find_picks_across_files_by_time_window(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from monitor.picklog import find_picks, reader

    rng = np.random.default_rng(20)
    clock = _Clock(synth.T0_NS)
    written = threading.Semaphore(0)
    with PickLogger(
        tmp_path,
        [synth.calibration()],
        registry=CollectorRegistry(),
        clock=clock,
        rotation=Rotation(max_duration_s=0.05),
        index_sink=lambda _: written.release(),
    ) as lg:
        for i in range(30):
            lg.log(synth.pick(i, rng, with_frame=False))  # capture times 10 ms apart
            assert written.acquire(timeout=10)
            clock.t += 10_000_000  # the writer's clock keeps pace: a new file every 5 picks
    fs = files(tmp_path)
    assert len(fs) == 6
    assert reader.file_time_range(fs[1]) == (synth.T0_NS + 50_000_000, synth.T0_NS + 90_000_000)
    opened: list[Path] = []
    real = reader.read_picks

    def spy(path: Path, *args: int | None) -> object:
        opened.append(Path(path))
        return real(path, *args)

    monkeypatch.setattr(reader, "read_picks", spy)
    t = [synth.T0_NS + i * 10_000_000 for i in range(30)]
    got = [s.record.pick_id for s in find_picks(tmp_path, t[4], t[14])]
    assert got == [f"p{i:06d}" for i in range(4, 14)]
    assert opened == fs[:3]  # files 3..5 were skipped by their statistics
    assert list(find_picks(tmp_path, t[29] + 1)) == []
