"""Forensic review of the pick log through the registry's pick index.

``lookup`` finds a pick by id (index row -> one seek in its MCAP file); ``export`` writes its frame,
an overlay and its record; ``replay`` recomputes its poses under another calibration version;
``timeline`` merges calibration events, checks, alarms and picks in time order.
"""

from monitor.review.calibration import hand_eye_version, intrinsics_version, stream_key
from monitor.review.export import ExportResult, decode_frame, draw_overlay, export_pick
from monitor.review.lookup import (
    file_calibration,
    file_removed_note,
    last_check_before,
    list_picks,
    load_pick,
    lookup_pick,
)
from monitor.review.replay import Intrinsics, ReplayResult, replay_pick, solve_pnp
from monitor.review.timeline import EventKind, TimelineEvent, timeline

__all__ = [
    "EventKind",
    "ExportResult",
    "Intrinsics",
    "ReplayResult",
    "TimelineEvent",
    "decode_frame",
    "draw_overlay",
    "export_pick",
    "file_calibration",
    "file_removed_note",
    "hand_eye_version",
    "intrinsics_version",
    "last_check_before",
    "list_picks",
    "load_pick",
    "lookup_pick",
    "replay_pick",
    "solve_pnp",
    "stream_key",
    "timeline",
]
