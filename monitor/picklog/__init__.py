"""The pick log: every pick's inputs to crash-safe, Foxglove-native MCAP, and file-level review.

``PickLogger`` (in-process API) -> encoder pool -> ``PickLogWriter`` (one chunk per pick,
``*.mcap.active`` until finished) ; ``repair_file`` / ``verify_file`` / ``read_picks`` for review;
``PickIndex`` (the logger's ``index_sink``) and ``reindex`` keep the registry DB's pick index.
"""

from monitor.picklog.calibration import CalibrationSet, RosDistortionModel
from monitor.picklog.encoder import EncoderKind, FrameEncoder, FrameFormat, encode_frame
from monitor.picklog.errors import (
    AmbiguousPick,
    CorruptMcapFile,
    DuplicatePick,
    InvalidPick,
    PickFileRemoved,
    PickLogClosed,
    PickLogError,
    PickLogWriteError,
    PickNotFound,
    PickNotWritten,
    RepairRefused,
)
from monitor.picklog.frame_policy import FramePolicy, FramePreset, FrameRule
from monitor.picklog.index import PickIndex
from monitor.picklog.lock import DirectoryLock, directory_in_use
from monitor.picklog.logger import LogOutcome, PickLogger
from monitor.picklog.metrics import DropReason, PickLogMetrics
from monitor.picklog.pick_rows import FileRemoval, PickIndexEntry
from monitor.picklog.pickfile import FileHeader, PickFile
from monitor.picklog.reader import StoredPick, find_picks, read_picks
from monitor.picklog.record import FrameInfo, Pick, PickOutcome, PickRecord
from monitor.picklog.reindex import ReindexReport, reindex
from monitor.picklog.repair import RepairReport, repair_file, repair_leftovers
from monitor.picklog.retention import Retention, apply_retention
from monitor.picklog.schemas import Topics
from monitor.picklog.verify import VerifyReport, verify_file
from monitor.picklog.writer import PickLogWriter, Rotation

__all__ = [
    "AmbiguousPick",
    "CalibrationSet",
    "CorruptMcapFile",
    "DirectoryLock",
    "DropReason",
    "DuplicatePick",
    "EncoderKind",
    "FileHeader",
    "FileRemoval",
    "FrameEncoder",
    "FrameFormat",
    "FrameInfo",
    "FramePolicy",
    "FramePreset",
    "FrameRule",
    "InvalidPick",
    "LogOutcome",
    "Pick",
    "PickFile",
    "PickFileRemoved",
    "PickIndex",
    "PickIndexEntry",
    "PickLogClosed",
    "PickLogError",
    "PickLogMetrics",
    "PickLogWriteError",
    "PickLogWriter",
    "PickLogger",
    "PickNotFound",
    "PickNotWritten",
    "PickOutcome",
    "PickRecord",
    "ReindexReport",
    "RepairRefused",
    "RepairReport",
    "Retention",
    "RosDistortionModel",
    "Rotation",
    "StoredPick",
    "Topics",
    "VerifyReport",
    "apply_retention",
    "directory_in_use",
    "encode_frame",
    "find_picks",
    "read_picks",
    "reindex",
    "repair_file",
    "repair_leftovers",
    "verify_file",
]
