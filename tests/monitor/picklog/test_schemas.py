"""The files speak Foxglove: exact schema names, self-contained descriptors, poses and
calibration in Foxglove's conventions (checked with SciPy, not with calwatch's own code)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from prometheus_client import CollectorRegistry
from scipy.spatial.transform import Rotation

from monitor import picklog
from monitor.picklog import PickLogger, Topics
from tests.monitor.picklog import synth


def test_schema_names_and_encodings(tmp_path: Path) -> None:
    rng = np.random.default_rng(51)
    with PickLogger(tmp_path, [synth.calibration()], registry=CollectorRegistry()) as lg:
        p = synth.pick(0, rng)
        lg.log(p)
    (f,) = tmp_path.glob("*.mcap")
    with open(f, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        by_topic = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        assert {s.name for s in by_topic.values()} == {
            "foxglove.CompressedImage",
            "foxglove.ImageAnnotations",
            "foxglove.PoseInFrame",
            "foxglove.FrameTransform",
            "foxglove.CameraCalibration",
            "calwatch.PickRecord",
        }
        assert by_topic[Topics.RECORD].encoding == "jsonschema"
        fds = FileDescriptorSet.FromString(by_topic[Topics.image("cam0")].data)
        assert "google/protobuf/timestamp.proto" in [x.name for x in fds.file]  # self-contained
        decoded = {
            c.topic: m
            for _, c, _, m in reader.iter_decoded_messages(topics=[Topics.T_BASE_OBJ, Topics.TF])
        }
    pose = decoded[Topics.T_BASE_OBJ].pose
    assert decoded[Topics.T_BASE_OBJ].frame_id == "base"
    T = synth.calibration().hand_eye.matrix @ p.T_cam_obj.matrix
    np.testing.assert_allclose([pose.position.x, pose.position.y, pose.position.z], T[:3, 3])
    q = [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), T[:3, :3], atol=1e-12)


def test_public_names_are_curated() -> None:
    assert sorted(picklog.__all__) == picklog.__all__
    for name in picklog.__all__:
        assert getattr(picklog, name).__module__.startswith("monitor.picklog")


def test_quaternion_matches_scipy_on_random_and_near_pi_rotations() -> None:
    from monitor.picklog.schemas import _q_xyzw

    rng = np.random.default_rng(52)
    Rs = list(Rotation.random(200, random_state=52).as_matrix())
    for axis in np.eye(3):  # 180 degrees about each axis: the branches where w ~ 0
        Rs.append(Rotation.from_rotvec(np.pi * axis).as_matrix())
        Rs.append(Rotation.from_rotvec((np.pi - 1e-9) * axis).as_matrix())
    Rs.append(np.eye(3))
    del rng
    for R in Rs:
        q = np.array(_q_xyzw(R))
        assert q[3] >= 0
        np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), R, atol=1e-12)
