"""[monitor] and [daemon] settings: parsing, refusals with named keys, env overrides."""

from __future__ import annotations

from pathlib import Path

import pytest

from monitor.config import DaemonSettings, MonitorSettings, load_section
from registry.errors import InvalidInput

GOOD = """
[monitor]
timezone = "Europe/Berlin"
[[monitor.cameras]]
serial = "CAM1"
lens = "kowa-8mm"
source = "opencv:0"
fiducial = "aruco:DICT_5X5_250:7:0.1"
warn_mm = 0.4
check_pose = [0.5, 0.0, 0.4, 1.0, 0.0, 0.0, 0.0]
check_pose_units = "m"
[[monitor.shifts]]
name = "early"
cron = "0 6 * * mon-fri"
[daemon]
port = 9000
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "calwatch.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_good_config_parses(tmp_path: Path) -> None:
    path = write(tmp_path, GOOD)
    m = load_section(MonitorSettings, path)
    cam = m.camera("CAM1")
    assert cam.frames_per_check == 5
    assert cam.thresholds().warn_mm == 0.4
    T = cam.T_base_flange()
    assert T is not None and T.name == "T_base_flange"
    assert T.t.tolist() == [0.5, 0.0, 0.4]
    assert cam.fiducial_kind().marker_id == 7
    assert m.shifts[0].cron == "0 6 * * mon-fri"
    assert load_section(DaemonSettings, path).port == 9000


def test_env_overrides_the_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write(tmp_path, GOOD)
    monkeypatch.setenv("CALWATCH_DAEMON_PORT", "9123")
    monkeypatch.setenv("CALWATCH_MONITOR_TIMEZONE", "America/Chicago")
    assert load_section(DaemonSettings, path).port == 9123
    assert load_section(MonitorSettings, path).timezone == "America/Chicago"


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("port = 9000", "prot = 9000"), "[daemon]: prot: Extra inputs are not permitted"),
        (('source = "opencv:0"', 'source = "usb:0"'), "frame source 'usb:0'"),
        (('timezone = "Europe/Berlin"', 'timezone = "Mars/Olympus"'), "unknown IANA time zone"),
        (('timezone = "Europe/Berlin"', ""), "shifts need an explicit timezone"),
        (('cron = "0 6 * * mon-fri"', 'cron = "61 6 * * *"'), "is not a crontab expression"),
        (("warn_mm = 0.4", "warn_mm = 3.0"), "warn_mm 3.0 must be below alarm_mm"),
        (("0:7:0.1", "0:7000:0.1"), "marker id must be in 0..249"),
        (('check_pose_units = "m"', 'check_pose_units = "inch"'), "inch"),
    ],
)
def test_bad_config_is_one_named_error(tmp_path: Path, edit: tuple[str, str], message: str) -> None:
    assert edit[0] in GOOD
    path = write(tmp_path, GOOD.replace(*edit))
    section = DaemonSettings if "prot" in edit[1] else MonitorSettings
    with pytest.raises(InvalidInput) as info:
        load_section(section, path)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_named_config_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(InvalidInput, match="does not exist"):
        load_section(MonitorSettings, tmp_path / "nope.toml")


def test_invalid_toml_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(InvalidInput, match="not valid TOML"):
        load_section(MonitorSettings, write(tmp_path, "[monitor\n"))


def test_unknown_camera_names_the_configured_ones(tmp_path: Path) -> None:
    m = load_section(MonitorSettings, write(tmp_path, GOOD))
    with pytest.raises(
        InvalidInput, match=r"'CAM9' is not in \[monitor\] cameras \(configured: CAM1\)"
    ):
        m.camera("CAM9")


def test_absent_section_is_defaults(tmp_path: Path) -> None:
    path = write(tmp_path, '[monitor]\ntimezone = "UTC"\n')
    d = load_section(DaemonSettings, path)
    assert (d.host, d.port, d.token) == ("127.0.0.1", 9468, None)


VERIFY = 'check_pose_units = "m"\nverify_fiducial = "{spec}"'


@pytest.mark.parametrize(
    "spec",
    [
        "aruco:DICT_5X5_250:8:0.1",  # another id of the same dictionary
        "aruco:DICT_4X4_50:7:0.1",  # the same id of another family
        "charuco:6x4:0.025:0.018:DICT_6X6_250",
        "arucogrid:DICT_5X5_1000:2x2:0.04:0.01:20",  # same family, ids 20..23
    ],
)
def test_a_second_fiducial_that_is_another_target(tmp_path: Path, spec: str) -> None:
    path = write(tmp_path, GOOD.replace('check_pose_units = "m"', VERIFY.format(spec=spec)))
    cam = load_section(MonitorSettings, path).camera("CAM1")
    assert cam.verify_fiducial == spec and cam.verify_fiducial_kind() is not None


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("aruco:DICT_5X5_250:7:0.1", "is the fiducial itself"),
        ("aruco:DICT_5X5_250:7:0.10", "is the fiducial itself"),  # the same target, spelt apart
        ("aruco:DICT_5X5_250:7:0.05", "shares marker id(s) 7 of DICT_5X5_250"),
        ("aruco:DICT_5X5_50:7:0.05", "shares marker id(s) 7 of DICT_5X5_50"),  # one family
        ("arucogrid:DICT_5X5_100:2x2:0.04:0.01:6", "shares marker id(s) 7 of DICT_5X5_100"),
        ("charuco:6x4:0.025:0.018:DICT_5X5_250", "shares marker id(s) 7 of DICT_5X5_250"),
        ("aruco:DICT_5X5_250:7000:0.1", "verify_fiducial: "),
    ],
)
def test_a_second_fiducial_the_detector_would_confuse_is_refused(
    tmp_path: Path, spec: str, message: str
) -> None:
    path = write(tmp_path, GOOD.replace('check_pose_units = "m"', VERIFY.format(spec=spec)))
    with pytest.raises(InvalidInput) as info:
        load_section(MonitorSettings, path)
    assert message in str(info.value)
    assert "\n" not in str(info.value)
