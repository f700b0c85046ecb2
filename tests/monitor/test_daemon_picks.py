"""The daemon's pick log, end to end: picks over HTTP and a check's frames into the daemon's
MCAP file, the refused requests (none reaches the log), SIGTERM finishing the file, and both
readers (Python mcap, @mcap/core) opening it with every pick complete."""

from __future__ import annotations

import json
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from sqlalchemy import select

from monitor.check.capture import open_camera
from monitor.daemon.pick_service import CHECK_KIND
from monitor.picklog.reader import StoredPick, read_picks
from monitor.picklog.schemas import Topics
from monitor.sim.cell import VirtualCell
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.rotations import R_from_rotvec
from registry.db.engine import make_engine
from registry.db.monitor_tables import picks as picks_table
from tests.conftest import require_service
from tests.monitor.daemonkit import Daemon, commissioned_db, free_port, start_daemon, write_config
from tests.monitor.picklog.conftest import JS, node_available

pytestmark = pytest.mark.slow

SERIAL = "SIM-DEMO"
MAX_BYTES = 2 * 1024 * 1024


@dataclass
class Run:
    daemon: Daemon
    cell: VirtualCell
    picks_dir: Path
    sent: dict[str, dict[str, Any]]
    frames: dict[str, np.ndarray]


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Run]:
    tmp = tmp_path_factory.mktemp("daemon-picks")
    url, cfg = commissioned_db(tmp)
    port = free_port()
    path = write_config(tmp, url, cfg, port)
    path.write_text(
        path.read_text().replace("max_request_bytes = 65536", f"max_request_bytes = {MAX_BYTES}")
    )
    d = start_daemon(path, port)
    d.db_url = url
    cam = open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial)
    assert cam.cell is not None
    yield Run(d, cam.cell, tmp / "picks", {}, {})
    d.stop()


def T_cam_obj(i: int) -> FramedTransform:
    R = R_from_rotvec(np.array([0.1 * i, -0.05, 0.2]))
    return FramedTransform("cam", "obj", T_from_R_t(R, np.array([0.01 * i, -0.02, 0.55])))


def record(i: int, **over: Any) -> dict[str, Any]:
    uv = [[100.0 + i, 200.0], [150.5, 210.25], [120.0, 260.0]]
    rec: dict[str, Any] = {
        "pick_id": f"http-{i:03d}",
        "time_ns": 1_760_000_000_000_000_000 + i * 1_000_000,
        "camera": SERIAL,
        "T_cam_obj": T_cam_obj(i).matrix.reshape(-1).tolist(),
        "uv_px": uv,
        "P_obj": [[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0]],
        "inliers": 3,
        "reprojection_rms_px": 0.25,
        "outcome": "success" if i % 2 else "miss",
        "application": {"part": "bracket", "station": i},
    }
    rec.update(over)
    return rec


def post(d: Daemon, rec: Any, frame: bytes | None, token: str | None = "ok") -> Any:
    files: dict[str, Any] = {
        "record": (None, rec if isinstance(rec, str) else json.dumps(rec), "application/json")
    }
    if frame is not None:
        files["frame"] = ("frame.png", frame, "image/png")
    with d.client() if token == "ok" else d.client(token) as c:
        return c.post("/v1/picks", files=files)


def test_healthz_reports_the_pick_log(run: Run) -> None:
    with run.daemon.client() as c:
        h = c.get("/healthz").json()
    pl = h["pick_log"]
    assert pl["enabled"] and pl["ok"] and pl["writing"] and pl["cameras"] == [SERIAL], pl
    assert Path(pl["directory"]) == run.picks_dir and pl["problem"] is None


def test_picks_over_http_are_accepted(run: Run) -> None:
    t = time.time_ns()
    for i in range(4):
        frame = run.cell.render(t + i)
        ok, png = cv2.imencode(".png", frame)
        assert ok and len(png) < MAX_BYTES
        rec = record(i)
        r = post(run.daemon, rec, png.tobytes())
        assert r.status_code == 202, r.text
        assert r.json() == {"pick_id": rec["pick_id"], "queued": True}
        run.sent[rec["pick_id"]] = rec
        run.frames[rec["pick_id"]] = frame
    rec = record(9, pick_id="http-noframe", outcome="no-detection")  # metadata only
    assert post(run.daemon, rec, None).status_code == 202
    run.sent[rec["pick_id"]] = rec
    # A client retrying a pick that arrived: acknowledged, not written again (checked below:
    # the file holds each pick id once).
    again = post(run.daemon, record(0), None)
    assert again.status_code == 200, again.text
    assert again.json() == {"pick_id": "http-000", "queued": False, "duplicate": True}


def test_refused_requests_do_not_reach_the_log(run: Run) -> None:
    png = cv2.imencode(".png", np.full((20, 30), 128, np.uint8))[1].tobytes()
    d = run.daemon
    assert post(d, record(50, pick_id="bad-token"), png, token=None).status_code == 401
    assert post(d, record(51, pick_id="bad-token2"), png, token="wrong").status_code == 401
    huge = np.random.default_rng(0).integers(0, 255, MAX_BYTES + 10, dtype=np.uint8).tobytes()
    assert post(d, record(52, pick_id="too-big"), huge).status_code == 413
    bad: list[tuple[Any, bytes | None]] = [
        ("{not json", png),
        (record(53, pick_id="short-T", T_cam_obj=[1.0] * 15), png),
        (record(54, pick_id="not-rigid", T_cam_obj=[2.0] + [0.0] * 4 + [1.0] * 11), png),
        (record(55, pick_id="unknown-cam", camera="NOPE"), png),
        (record(56, pick_id="extra-key", colour="red"), png),
        (record(57, pick_id="bad-outcome", outcome="great"), png),
        (record(58, pick_id="neg-time", time_ns=-1), png),
        (record(59, pick_id="not-an-image"), b"this is not a png"),
        (record(60, pick_id="uv-p-mismatch", P_obj=[[0.0, 0.0, 0.0]]), png),
        ('{"pick_id": "nan", "T_cam_obj": [NaN]}', png),
    ]
    for rec, frame in bad:
        r = post(d, rec, frame)
        assert r.status_code == 422, (rec, r.text)
        assert r.json()["detail"]
    with d.client() as c:  # no record part at all
        r = c.post("/v1/picks", files={"frame": ("f.png", png, "image/png")})
        assert r.status_code == 422, r.text


def test_a_checks_frames_are_logged(run: Run) -> None:
    with run.daemon.client() as c:
        r = c.post("/v1/checks", json={"camera": SERIAL, "frames": 3})
    assert r.status_code == 200 and r.json()["verdict"] == "ok", r.text
    run.sent["check"] = r.json()


def stored(run: Run) -> list[StoredPick]:
    files = sorted(run.picks_dir.glob("*.mcap"))
    assert files and not list(run.picks_dir.glob("*.active")), list(run.picks_dir.iterdir())
    return [p for f in files for p in read_picks(f)]


def test_sigterm_finishes_the_file_with_every_pick(run: Run) -> None:
    assert run.daemon.stop() == 0
    out = run.daemon.output()
    assert "pick log: drained and finished" in out and "Traceback" not in out, out
    picks = stored(run)
    by_id = {p.record.pick_id: p for p in picks}
    assert len(by_id) == len(picks)  # no pick twice (the retried one included)
    http = {k: v for k, v in by_id.items() if not k.startswith("check-")}
    assert set(http) == {k for k in run.sent if k != "check"}  # the refused ones are absent
    X = run.cell.rig.X  # the registered hand-eye is the cell's truth: T_base_cam
    for pid, p in http.items():
        sent, rec = run.sent[pid], p.record
        assert p.complete, (pid, p.topics, rec.topics)
        assert (rec.time_ns, rec.camera_serial, rec.outcome.value, rec.inliers) == (
            sent["time_ns"],
            SERIAL,
            sent["outcome"],
            3,
        )
        assert np.allclose(rec.T_cam_obj.matrix.reshape(-1), sent["T_cam_obj"], atol=1e-12)
        assert np.allclose(rec.T_base_obj.matrix, (X @ rec.T_cam_obj).matrix, atol=1e-12)
        assert rec.uv_px == [tuple(u) for u in sent["uv_px"]]
        assert rec.application == sent["application"]
        assert rec.calibration_versions == {"intrinsics": 1, "hand-eye": 1}
        if pid in run.frames:
            (img,) = p.raw[Topics.image(SERIAL)]
            msg = CompressedImage.FromString(img)
            decoded = cv2.imdecode(np.frombuffer(msg.data, np.uint8), cv2.IMREAD_UNCHANGED)
            assert msg.format == "png" and np.array_equal(decoded, run.frames[pid])
        else:
            assert rec.frame.encoding is None and Topics.image(SERIAL) not in p.topics
    engine = make_engine(run.daemon.db_url)
    try:
        with engine.connect() as conn:
            rows = conn.execute(
                select(picks_table.c.pick_id, picks_table.c.file, picks_table.c.sequence)
            ).all()
    finally:
        engine.dispose()
    indexed = {r.pick_id: (Path(r.file).name, r.sequence) for r in rows}
    assert indexed == {pid: (p.path.name, p.sequence) for pid, p in by_id.items()}


def test_check_frames_in_the_file(run: Run) -> None:
    if run.daemon.proc.poll() is None:
        pytest.skip("needs the SIGTERM test first")
    check = run.sent["check"]
    checks = [p for p in stored(run) if p.record.application.get("kind") == CHECK_KIND]
    mine = [p for p in checks if p.record.application["check_id"] == check["id"]]
    assert sorted(p.record.application["frame_index"] for p in mine) == [0, 1, 2]
    truth = run.cell.T_base_fid
    for p in mine:
        app = p.record.application
        assert (app["verdict"], app["pose_source"], app["object_frame"]) == (
            "ok",
            "measured",
            "fid",
        )
        assert p.complete and p.record.frame.encoding == "png"
        # The measured fiducial in the base frame against the cell's ground truth.
        dt, dr = p.record.T_base_obj.distance_to(FramedTransform("base", "obj", truth.matrix))
        assert dt < 2e-3 and dr < np.radians(0.5), (dt, dr)


def node_read(path: Path) -> dict[str, Any]:
    """The independent @mcap/core reader's summary of ``path`` (indexed: needs the summary)."""
    out = subprocess.run(
        ["node", str(JS / "read_mcap.js"), "indexed", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    result: dict[str, Any] = json.loads(out.stdout)
    result["returncode"] = out.returncode
    return result


def test_both_readers_open_the_file(run: Run) -> None:
    if run.daemon.proc.poll() is None:
        pytest.skip("needs the SIGTERM test first")
    require_service(node_available(), "node or tests/js/node_modules missing (npm ci in tests/js)")
    picks = stored(run)
    ids: set[str] = set()
    for f in sorted(run.picks_dir.glob("*.mcap")):
        out = node_read(f)
        assert out["returncode"] == 0, out
        for entry in out["picks"].values():
            assert sorted(entry["topics"]) == sorted(entry["expected_topics"]), entry
            ids.add(entry["pick_id"])
    assert ids == {p.record.pick_id for p in picks}


def test_sigkill_under_load_loses_no_acknowledged_pick(tmp_path: Path) -> None:
    """SIGKILL while picks stream in; the restarted daemon repairs the leftover file, and every
    pick acknowledged (202) more than one fsync interval (0.5 s) before the kill is in it,
    complete, and in the pick index; a client retrying an acknowledged pick after the restart
    gets "duplicate", not a second copy."""
    url, cfg = commissioned_db(tmp_path)
    port = free_port()
    path = write_config(tmp_path, url, cfg, port)
    path.write_text(
        path.read_text().replace("max_request_bytes = 65536", f"max_request_bytes = {MAX_BYTES}")
    )
    d = start_daemon(path, port)
    cam = open_camera(cfg.source, time.time_ns, serial=cfg.serial, fiducial=cfg.fiducial)
    assert cam.cell is not None
    pngs = [
        cv2.imencode(".png", cam.cell.render(time.time_ns() + i))[1].tobytes() for i in range(3)
    ]
    acked: dict[str, float] = {}  # pick id -> time.monotonic() of the 202
    killed_at = 0.0
    with d.client() as c:
        i = 0
        start = time.monotonic()
        while time.monotonic() - start < 3.0:
            rec = record(i % 50, pick_id=f"load-{i:05d}")
            files = {
                "record": (None, json.dumps(rec), "application/json"),
                "frame": ("f.png", pngs[i % 3], "image/png"),
            }
            r = c.post("/v1/picks", files=files)
            assert r.status_code == 202, r.text
            acked[rec["pick_id"]] = time.monotonic()
            i += 1
        d.proc.kill()
        killed_at = time.monotonic()
    d.proc.wait(10)
    picks_dir = tmp_path / "picks"
    assert list(picks_dir.glob("*.mcap.active")), "the kill should leave an unfinished file"
    again = start_daemon(path, port)
    first = min(acked)
    retry = post(again, record(0, pick_id=first), None)
    assert retry.status_code == 200 and retry.json()["duplicate"] is True, retry.text
    assert again.stop() == 0
    out = again.output()
    assert "repaired a file left by an unclean stop" in out, out
    assert not list(picks_dir.glob("*.active"))
    stored_ids = set()
    for f in sorted(picks_dir.glob("*.mcap")):
        for p in read_picks(f):
            if p.record.pick_id.startswith("load-"):
                assert p.complete, (p.record.pick_id, p.topics)
                stored_ids.add(p.record.pick_id)
    must = {pid for pid, t in acked.items() if killed_at - t > 0.5}
    assert len(acked) > 10 and must, len(acked)
    assert must <= stored_ids, sorted(must - stored_ids)[:5]
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            indexed = set(conn.execute(select(picks_table.c.pick_id)).scalars())
    finally:
        engine.dispose()
    assert stored_ids <= indexed, sorted(stored_ids - indexed)[:5]  # the repaired file too


def test_disabled_pick_log(tmp_path: Path) -> None:
    url, cfg = commissioned_db(tmp_path)
    port = free_port()
    path = write_config(tmp_path, url, cfg, port)
    path.write_text(path.read_text().replace("[picklog]\n", "[picklog]\nenabled = false\n"))
    d = start_daemon(path, port)
    try:
        with d.client() as c:
            assert c.get("/healthz").json()["pick_log"] is None
        r = post(d, record(1), None)
        assert r.status_code == 503 and "disabled" in r.json()["detail"], r.text
    finally:
        assert d.stop() == 0
    assert not (tmp_path / "picks").exists()
