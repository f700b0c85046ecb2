"""Monitor and daemon configuration: TOML sections ``[monitor]``, ``[daemon]`` and ``[picklog]``.

Precedence, highest first: environment (``CALWATCH_MONITOR_<KEY>``, ``CALWATCH_DAEMON_<KEY>``,
``CALWATCH_PICKLOG_<KEY>``; lists and tables as JSON), the config file's section, defaults.
Unknown keys are refused; a config file that is named but missing is an error, never silent
defaults.

A camera (``[[monitor.cameras]]``) names its registry key (``serial``, ``lens``), its frame
source URI (``opencv:<index|device|pipeline>``, a GStreamer pipeline only with an OpenCV built
with GStreamer; ``files:<glob>``, ``files:<directory>/`` fed by a capture tool;
``sim:<scenario>``), its
fiducial spec (a marker ``aruco:DICT:ID:SIDE_M``, a board ``charuco:...``/``arucogrid:...`` or a
marker plate ``markerplate:...``, :mod:`registry.core.fiducial_kinds`), optionally a second
fiducial in the same view (``verify_fiducial``, same forms; never the re-anchoring fiducial: it
is the evidence ``monitor verify`` holds a re-anchored X to), frames per check, drift
thresholds (mm, deg) and, eye-in-hand, the robot check pose ``T_base_flange`` (``check_pose`` in
``check_pose_format`` and ``check_pose_units``). Shifts (``[[monitor.shifts]]``) are cron
expressions read in the explicit IANA ``timezone``.
"""

from __future__ import annotations

import zoneinfo
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from apscheduler.triggers.cron import CronTrigger
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SecretStr,
    StrictInt,
    field_validator,
    model_validator,
)
from pydantic_settings import (
    SettingsConfigDict,
)

from monitor.picklog.encoder import FrameFormat
from monitor.picklog.frame_policy import FramePolicy, FramePreset, FrameRule
from monitor.picklog.record import PickOutcome
from monitor.picklog.retention import Retention
from registry.core.drift import MAX_FRAMES_PER_CHECK, MIN_FRAMES_PER_CHECK, DriftThresholds
from registry.core.fiducial_kinds import (
    Fiducial,
    dictionary_family,
    fiducial_markers,
    parse_fiducial_spec,
)
from registry.core.frames import FramedTransform
from registry.core.poses import PoseFormat, T_from_pose
from registry.errors import CalwatchError, InvalidInput
from registry.settings import ConfigSection, load_section

__all__ = [
    "CameraConfig",
    "DaemonSettings",
    "MonitorSettings",
    "PickLogSettings",
    "ShiftConfig",
    "load_section",
    "parse_fiducial",
]

_TOKEN = r"^[A-Za-z0-9][A-Za-z0-9._+-]*$"
_STRICT = ConfigDict(extra="forbid", frozen=True)


def parse_fiducial(spec: str) -> Fiducial:
    """The fiducial of a spec string: a single marker, a ChArUco or ArUco grid board, or a
    marker plate (:mod:`registry.core.fiducial_kinds`); raises InvalidInput otherwise."""
    return parse_fiducial_spec(spec)


class CameraConfig(BaseModel):
    """One monitored camera (``[[monitor.cameras]]``)."""

    model_config = _STRICT
    serial: str = Field(pattern=_TOKEN, description="camera serial (registry key)")
    lens: str = Field(pattern=_TOKEN, description="lens and its fixed settings (registry key)")
    source: str = Field(
        description=(
            "frame source: opencv:<index|device|pipeline>, files:<glob>, files:<directory>/, "
            "sim:<scenario>"
        )
    )
    fiducial: str = Field(
        description=(
            "fiducial spec: aruco:DICT:ID:SIDE_M (one marker), "
            "charuco:SQUARESXxSQUARESY:SQUARE_M:MARKER_M:DICT[:legacy], "
            "arucogrid:DICT:COLSxROWS:MARKER_M:SEP_M[:FIRST_ID] or "
            "markerplate:DICT:SIDE_M:ID@X,Y[,YAW_DEG];... (metres, degrees)"
        )
    )
    verify_fiducial: str | None = Field(
        None,
        description=(
            "a second fiducial in the view (same forms as fiducial; another target, no marker "
            "id of fiducial's dictionary in common): commissioned with it, never used to "
            "re-anchor, the independent evidence of `monitor verify`"
        ),
    )
    frames_per_check: StrictInt = Field(
        5, description="frames grabbed per check (2-100: one frame cannot estimate its own noise)"
    )
    warn_mm: float = Field(0.5, gt=0, description="translation drift warn threshold, mm")
    alarm_mm: float = Field(1.0, gt=0, description="translation drift alarm threshold, mm")
    warn_deg: float = Field(0.05, gt=0, description="rotation drift warn threshold, deg")
    alarm_deg: float = Field(0.1, gt=0, description="rotation drift alarm threshold, deg")
    false_alarm_rate: float = Field(
        1e-3, gt=0, lt=0.5, description="probability that a check without drift is not ok"
    )
    max_reprojection_px: float = Field(
        1.0, gt=0, description="a check whose corner RMS exceeds this fails"
    )
    check_pose: tuple[float, ...] | None = Field(
        None, description="eye-in-hand: robot pose T_base_flange of the check, one pose row"
    )
    check_pose_format: str = Field(
        "xyz-quat-wxyz", description="format of check_pose (registry pose format names)"
    )
    check_pose_units: str = Field("m", description="length unit of check_pose: m or mm")

    @field_validator("source")
    @classmethod
    def _source(cls, v: str) -> str:
        kind, sep, rest = v.partition(":")
        if kind not in ("opencv", "files", "sim") or not sep or not rest:
            raise ValueError(
                f"frame source {v!r}: expected opencv:<index|device|pipeline>, files:<glob>, "
                "files:<directory>/ (a capture tool's output) or sim:<scenario>"
            )
        if kind == "opencv" and "!" in rest:
            from monitor.opencv_build import gstreamer_refusal  # noqa: PLC0415 (cv2 on demand)

            why = gstreamer_refusal(v)
            if why is not None:
                raise ValueError(why)
        return v

    @field_validator("frames_per_check")
    @classmethod
    def _frames(cls, v: int) -> int:
        if not MIN_FRAMES_PER_CHECK <= v <= MAX_FRAMES_PER_CHECK:
            raise ValueError(
                f"{v}: expected {MIN_FRAMES_PER_CHECK} to {MAX_FRAMES_PER_CHECK} frames per check "
                "(the noise is estimated from the frame-to-frame scatter; one frame has none)"
            )
        return v

    @field_validator("fiducial", "verify_fiducial")
    @classmethod
    def _fiducial(cls, v: str | None) -> str | None:
        if v is None:
            return v
        try:
            parse_fiducial(v)
        except CalwatchError as exc:
            raise ValueError(str(exc)) from exc
        return v

    @model_validator(mode="after")
    def _consistent(self) -> CameraConfig:
        self.thresholds()  # warn < alarm
        self._verify_is_another_target()
        if self.check_pose is not None:
            self.T_base_flange()
        return self

    def _verify_is_another_target(self) -> None:
        if self.verify_fiducial is None:
            return
        main, second = self.fiducial_kind(), parse_fiducial(self.verify_fiducial)
        if main == second:
            raise ValueError(
                f"verify_fiducial {self.verify_fiducial!r} is the fiducial itself: expected a "
                "second target (re-checking the re-anchoring fiducial is circular)"
            )
        (d_main, ids_main), (d_second, ids_second) = (
            fiducial_markers(main),
            fiducial_markers(second),
        )
        shared = ids_main & ids_second
        if dictionary_family(d_main) == dictionary_family(d_second) and shared:
            listed = ", ".join(str(i) for i in sorted(shared)[:8]) + (
                "..." if len(shared) > 8 else ""
            )
            raise ValueError(
                f"verify_fiducial {self.verify_fiducial!r} shares marker id(s) {listed} of "
                f"{d_second} with fiducial {self.fiducial!r} ({d_main}): the detector would "
                "confuse them; expected another dictionary family (marker size) or disjoint ids"
            )

    def verify_fiducial_kind(self) -> Fiducial | None:
        """The parsed second fiducial, or ``None`` when none is configured."""
        return None if self.verify_fiducial is None else parse_fiducial(self.verify_fiducial)

    def thresholds(self) -> DriftThresholds:
        """The verdict thresholds of this camera."""
        return DriftThresholds(
            warn_mm=self.warn_mm,
            alarm_mm=self.alarm_mm,
            warn_deg=self.warn_deg,
            alarm_deg=self.alarm_deg,
            false_alarm_rate=self.false_alarm_rate,
            max_reprojection_px=self.max_reprojection_px,
        )

    def fiducial_kind(self) -> Fiducial:
        """The parsed fiducial (marker, board or marker plate)."""
        return parse_fiducial(self.fiducial)

    def T_base_flange(self) -> FramedTransform | None:
        """The configured eye-in-hand check pose (metres), or None."""
        if self.check_pose is None:
            return None
        fmt = PoseFormat.from_name(self.check_pose_format)
        T = T_from_pose(np.asarray(self.check_pose), fmt, self.check_pose_units)
        return FramedTransform("base", "flange", T)


class ShiftConfig(BaseModel):
    """One shift start (``[[monitor.shifts]]``): a check of every camera at ``cron``."""

    model_config = _STRICT
    name: str = Field(pattern=_TOKEN, description="shift name (logs)")
    cron: str = Field(description="crontab expression 'min hour day month day-of-week'")

    @field_validator("cron")
    @classmethod
    def _cron(cls, v: str) -> str:
        try:
            CronTrigger.from_crontab(v, timezone="UTC")
        except ValueError as exc:
            raise ValueError(f"cron {v!r} is not a crontab expression: {exc}") from exc
        return v


class MonitorSettings(ConfigSection):
    """``[monitor]``: cameras, shifts and their time zone."""

    model_config = SettingsConfigDict(
        env_prefix="CALWATCH_MONITOR_", extra="forbid", toml_table_header=("monitor",)
    )
    timezone: str | None = Field(
        None, description="IANA time zone the shift crons are read in (required with shifts)"
    )
    cameras: tuple[CameraConfig, ...] = Field((), description="monitored cameras")
    shifts: tuple[ShiftConfig, ...] = Field((), description="shift starts (cron)")
    misfire_grace_s: Annotated[int, Field(gt=0)] = Field(
        3600, description="a shift check delayed by less than this still runs"
    )

    @field_validator("timezone")
    @classmethod
    def _tz(cls, v: str | None) -> str | None:
        if v is None:
            return v
        try:
            zoneinfo.ZoneInfo(v)
        except (zoneinfo.ZoneInfoNotFoundError, ValueError) as exc:
            raise ValueError(f"unknown IANA time zone {v!r} (e.g. Europe/Berlin)") from exc
        return v

    @model_validator(mode="after")
    def _consistent(self) -> MonitorSettings:
        if self.shifts and self.timezone is None:
            raise ValueError("shifts need an explicit timezone (IANA name, e.g. Europe/Berlin)")
        serials = [c.serial for c in self.cameras]
        dup = {s for s in serials if serials.count(s) > 1}
        if dup:
            raise ValueError(f"camera serial(s) configured twice: {', '.join(sorted(dup))}")
        return self

    def camera(self, serial: str) -> CameraConfig:
        """The configured camera ``serial``; raises InvalidInput naming the configured ones."""
        for c in self.cameras:
            if c.serial == serial:
                return c
        known = ", ".join(c.serial for c in self.cameras) or "none"
        raise InvalidInput(f"camera {serial!r} is not in [monitor] cameras (configured: {known})")


class DaemonSettings(ConfigSection):
    """``[daemon]``: the HTTP API and the service."""

    model_config = SettingsConfigDict(
        env_prefix="CALWATCH_DAEMON_", extra="forbid", toml_table_header=("daemon",)
    )
    host: str = Field("127.0.0.1", description="bind address; not loopback needs a token")
    port: int = Field(9468, ge=0, le=65535, description="TCP port (0: any free port)")
    token: SecretStr | None = Field(None, description="bearer token of the HTTP API")
    token_credential: str | None = Field(
        None,
        pattern=_TOKEN,
        description="name of the systemd credential holding the token ($CREDENTIALS_DIRECTORY)",
    )
    max_request_bytes: int = Field(
        16 * 1024 * 1024,
        gt=0,
        description="larger request bodies get 413 (POST /v1/picks: also the frame bound)",
    )
    header_timeout_s: float = Field(
        10.0,
        gt=0,
        le=3600,
        description="a request's line and headers must arrive within this of the connection "
        "opening or the previous response (else closed)",
    )
    body_timeout_s: float = Field(
        60.0, gt=0, le=3600, description="a request's body must arrive within this (else 408)"
    )
    keep_alive_timeout_s: int = Field(
        5, ge=1, le=3600, description="an idle keep-alive connection is closed after this"
    )
    max_connections: int = Field(
        64,
        ge=2,
        le=65536,
        description="open connections: beyond, the one longest waiting for headers is closed "
        "(503 when every one carries a request)",
    )
    max_header_bytes: int = Field(
        16 * 1024, ge=1024, le=1024 * 1024, description="larger request line + headers get 400"
    )
    check_every_s: float | None = Field(
        None, gt=0, description="demo/accelerated: check every camera every N s instead of shifts"
    )


class PickLogSettings(ConfigSection):
    """``[picklog]``: the daemon's MCAP pick log (``POST /v1/picks`` and every check's frames)."""

    model_config = SettingsConfigDict(
        env_prefix="CALWATCH_PICKLOG_", extra="forbid", toml_table_header=("picklog",)
    )
    enabled: bool = Field(True, description="log picks (and check frames) to MCAP files")
    directory: Path | None = Field(None, description="MCAP directory; default <data_dir>/picks")
    cell: str = Field("cell", pattern=_TOKEN, description="cell name in every file header")
    frame_format: Literal["png", "jpeg"] = Field("png", description="frame encoding: png|jpeg")
    jpeg_quality: int = Field(95, ge=1, le=100, description="JPEG quality (frame_format jpeg)")
    max_queued_frames: int = Field(
        8, ge=1, description="frames waiting for the encoder before new frames are dropped"
    )
    max_queued_picks: int = Field(
        4096, ge=1, description="picks waiting for the writer before new picks are dropped"
    )
    max_frame_wait_s: float | None = Field(
        0.4, gt=0, description="a pick is written without its frame past this; keep < fsync"
    )
    fsync_interval_s: float = Field(0.5, gt=0, description="fsync the open file this often")
    rotation_max_bytes: int = Field(
        512 * 1024 * 1024, gt=0, description="start a new file past this size"
    )
    rotation_max_duration_s: float = Field(
        3600.0, gt=0, description="start a new file past this age"
    )
    retention_max_age_s: float | None = Field(
        90 * 24 * 3600.0, gt=0, description="delete finished files older than this (none: keep)"
    )
    retention_max_total_bytes: Annotated[int, Field(gt=0)] | Literal["auto", "unlimited"] = Field(
        "auto",
        description="size budget of the finished files, bytes; auto: "
        "retention_disk_fraction of the file system; unlimited: no cap (the free-space "
        "floor still holds)",
    )
    retention_disk_fraction: float = Field(
        0.8,
        gt=0,
        le=1,
        description="retention_max_total_bytes auto: this fraction of the file system holding "
        "the directory",
    )
    retention_min_free_bytes: int = Field(
        10 * 1024**3,
        ge=0,
        description="delete the oldest files while the file system has less free than this",
    )
    frame_policy: FramePreset = Field(
        FramePreset.FAILED_EVERY_N,
        description="which picks keep their frame: all | failed | failed+every-n | none "
        "(metadata is always kept; fiducial-check frames always)",
    )
    frame_every_n: int = Field(
        100, ge=1, description="every-n: keep the first and every N-th frame (per camera)"
    )
    frame_outcomes: dict[PickOutcome, FrameRule] = Field(
        default_factory=dict,
        description="per-outcome rule overriding frame_policy: {miss = 'keep', ...}; "
        "rules keep | every-n | skip",
    )
    frame_kinds: dict[str, FrameRule] = Field(
        default_factory=dict,
        description="per application kind (application.kind) rule, before the outcome's",
    )
    success_frame_format: Literal["png", "jpeg"] | None = Field(
        "jpeg", description="kept successes in this format (none: frame_format)"
    )
    success_frame_scale: float = Field(
        0.5, gt=0, le=1, description="kept successes shrunk by this factor (1: full size)"
    )

    @model_validator(mode="after")
    def _consistent(self) -> PickLogSettings:
        if self.max_frame_wait_s is not None and self.max_frame_wait_s >= self.fsync_interval_s:
            raise ValueError(
                f"max_frame_wait_s ({self.max_frame_wait_s}) must be below fsync_interval_s "
                f"({self.fsync_interval_s}) so a pick is on disk one fsync interval after it is "
                "acknowledged"
            )
        try:
            self.frames()
        except InvalidInput as exc:
            raise ValueError(str(exc)) from exc
        return self

    def frames(self) -> FramePolicy:
        """The frame policy these keys describe."""
        fmt = self.success_frame_format
        return FramePolicy(
            preset=self.frame_policy,
            every_n=self.frame_every_n,
            outcomes=dict(self.frame_outcomes),
            kinds=dict(self.frame_kinds),
            success_format=None if fmt is None else FrameFormat(fmt),
            success_scale=self.success_frame_scale,
        )

    def retention(self) -> Retention:
        """The retention these keys describe."""
        cap = self.retention_max_total_bytes
        return Retention(
            max_age_s=self.retention_max_age_s,
            max_total_bytes=cap if isinstance(cap, int) else None,
            disk_fraction=self.retention_disk_fraction if cap == "auto" else None,
            min_free_bytes=self.retention_min_free_bytes,
        )
