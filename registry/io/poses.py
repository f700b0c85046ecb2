"""Robot pose files: one pose row per line, in a stated :class:`~registry.core.poses.PoseFormat`.

Layout read and written here (CSV or whitespace separated, ``#`` starts a comment)::

    # calwatch poses: format=kuka units=mm
    X,Y,Z,A,B,C
    512.3,-120.0,801.5,12.0,-3.5,178.2
    ...

The header comment is optional; when present it must agree with the format and units the caller
states (formats are stated, never guessed). A first line of column names is skipped. JSON files
``{"format": ..., "units": ..., "poses": [[...], ...]}`` or a bare list of rows are read too.

A directory holds one pose per file (:func:`read_pose_dir`), as many recording tools write
them: every number in a file, in reading order, is that pose's row, so a 4x4 matrix written as
four lines of four (``matrix``) or one JSON list is one pose. Files pair with images in natural
order (``pose_2`` before ``pose_10``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from registry.core.poses import (
    PoseFormat,
    RotationRep,
    T_from_pose,
    Units,
    pose_from_T,
)
from registry.errors import InvalidPoseFormat
from registry.io.files import FORMAT_LIMITS, POSE_FILE_LIMIT, read_text_bounded
from registry.io.formats import FileFormat
from registry.io.images import natural_key
from registry.io.pose_table import KeyKind, PoseRow, PoseTable, check_header, parse_pose_table

__all__ = [
    "column_names",
    "format_pose_text",
    "parse_pose_rows",
    "parse_pose_text",
    "poses_of_table",
    "read_pose_dir",
    "read_pose_file",
    "read_pose_table",
]


def column_names(fmt: PoseFormat) -> list[str]:
    """Column names of a pose row in ``fmt`` (vendor names for the presets)."""
    vendor = {
        "kuka": ["X", "Y", "Z", "A", "B", "C"],
        "fanuc": ["X", "Y", "Z", "W", "P", "R"],
        "abb": ["x", "y", "z", "q1", "q2", "q3", "q4"],
        "ur": ["x", "y", "z", "rx", "ry", "rz"],
    }
    if fmt.name in vendor:
        return vendor[fmt.name]
    if fmt.rotation in (RotationRep.MATRIX, RotationRep.MATRIX_COLUMN_MAJOR):
        major = "c" if fmt.rotation is RotationRep.MATRIX_COLUMN_MAJOR else "r"
        return [f"m{major}{i}" for i in range(16)]
    rot = {
        RotationRep.QUAT_WXYZ: ["qw", "qx", "qy", "qz"],
        RotationRep.QUAT_XYZW: ["qx", "qy", "qz", "qw"],
        RotationRep.ROTVEC: ["rx", "ry", "rz"],
    }.get(fmt.rotation)
    if rot is None:
        assert fmt.euler_order is not None
        rot = [f"a{axis.lower()}{i + 1}" for i, axis in enumerate(fmt.euler_order)]
    return ["x", "y", "z", *rot]


def read_pose_table(
    text: str, fmt: PoseFormat, units: Units | str | None = None, *, source: str = "<text>"
) -> PoseTable:
    """The pose table of ``text`` (see :mod:`registry.io.pose_table`; JSON rows have no key),
    after checking any header against the stated ``fmt`` and ``units``. Values are not
    interpreted."""
    stated = fmt.units_or(units)
    stripped = text.lstrip("\ufeff").lstrip()
    if stripped.startswith(("{", "[")):
        rows = _json_rows(stripped, fmt, stated, source)
        return PoseTable(
            source, KeyKind.NONE, None, tuple(PoseRow(0, None, tuple(r)) for r in rows)
        )
    return parse_pose_table(text, fmt, stated, column_names(fmt), source=source)


def parse_pose_rows(
    text: str, fmt: PoseFormat, units: Units | str | None = None, *, source: str = "<text>"
) -> list[tuple[int, list[float]]]:
    """The raw pose rows of ``text`` with their line numbers (1-based; 0 for JSON rows), in file
    order, after checking any header against the stated ``fmt`` and ``units``."""
    table = read_pose_table(text, fmt, units, source=source)
    return [(r.line, list(r.values)) for r in table.rows]


def poses_of_table(
    table: PoseTable, fmt: PoseFormat, units: Units | str | None = None
) -> list[NDArray[np.float64]]:
    """``T_base_flange`` (4x4, metres) per row of ``table``; errors name the source and line."""
    stated = fmt.units_or(units)
    poses = []
    for index, row in enumerate(table.rows):
        try:
            poses.append(T_from_pose(list(row.values), fmt, stated))
        except InvalidPoseFormat as exc:
            where = f"{table.source}:{row.line}" if row.line else f"{table.source}: pose {index}"
            hint = ""
            if table.key_kind is KeyKind.NONE and len(row.values) == fmt.n_values + 1:
                hint = (
                    "; a first column of indices or timestamps needs a header line naming it "
                    f"(e.g. index,{','.join(column_names(fmt))})"
                )
            raise InvalidPoseFormat(f"{where}: {exc}{hint}") from exc
    return poses


def parse_pose_text(
    text: str, fmt: PoseFormat, units: Units | str | None = None, *, source: str = "<text>"
) -> list[NDArray[np.float64]]:
    """``T_base_flange`` (4x4, metres) per pose row of ``text``, in file order."""
    return poses_of_table(read_pose_table(text, fmt, units, source=source), fmt, units)


def _json_rows(text: str, fmt: PoseFormat, stated: Units, source: str) -> list[list[float]]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidPoseFormat(f"{source}: malformed JSON ({exc})") from exc
    if isinstance(data, dict):
        if "format" in data and "units" in data:
            check_header(str(data["format"]), str(data["units"]), fmt, stated, source)
        data = data.get("poses")
    if not isinstance(data, list) or not data:
        raise InvalidPoseFormat(f"{source}: expected a non-empty list of pose rows under 'poses'")
    rows = []
    for i, row in enumerate(data):
        if not isinstance(row, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in row
        ):
            raise InvalidPoseFormat(f"{source}: pose {i} is not a list of numbers: {row!r}")
        rows.append([float(v) for v in row])
    return rows


def read_pose_file(
    path: str | Path, fmt: PoseFormat, units: Units | str | None = None
) -> list[NDArray[np.float64]]:
    """Read a pose file (see the module docstring)."""
    p = Path(path)
    text = read_text_bounded(p, POSE_FILE_LIMIT, "robot pose file")
    return parse_pose_text(text, fmt, units, source=str(p))


def _one_pose_row(text: str, fmt: PoseFormat, stated: Units, source: str) -> list[float]:
    """The single pose in ``text``: every number of every row (or of the JSON) in order."""
    stripped = text.lstrip()
    if stripped.startswith(("{", "[")):
        try:
            data = json.loads(stripped)
        except json.JSONDecodeError as exc:
            raise InvalidPoseFormat(f"{source}: malformed JSON ({exc})") from exc
        if isinstance(data, dict):
            if "format" in data and "units" in data:
                check_header(str(data["format"]), str(data["units"]), fmt, stated, source)
            data = data.get("pose")
        values = np.asarray(data, dtype=object).ravel().tolist() if isinstance(data, list) else []
        if not values or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
        ):
            raise InvalidPoseFormat(
                f"{source}: expected one pose: a list of numbers (or 4 lists of 4), "
                'or {"pose": [...]}'
            )
        return [float(v) for v in values]
    return [v for _, row in parse_pose_rows(text, fmt, stated, source=source) for v in row]


def read_pose_dir(
    directory: str | Path, fmt: PoseFormat, units: Units | str | None = None
) -> tuple[list[NDArray[np.float64]], list[list[float]], list[Path]]:
    """One pose per file in ``directory`` (natural order; hidden files skipped): the
    ``T_base_flange`` (4x4, metres), the raw rows and the files. Errors name the file."""
    d = Path(directory)
    files = sorted(
        (f for f in d.iterdir() if f.is_file() and not f.name.startswith(".")), key=natural_key
    )
    if not files:
        raise InvalidPoseFormat(f"{d}: no pose files (expected one file per image)")
    stated = fmt.units_or(units)
    poses, rows = [], []
    for f in files:
        text = read_text_bounded(f, FORMAT_LIMITS[FileFormat.POSE], "robot pose file")
        row = _one_pose_row(text, fmt, stated, str(f))
        try:
            poses.append(T_from_pose(row, fmt, stated))
        except InvalidPoseFormat as exc:
            raise InvalidPoseFormat(f"{f}: {exc} (one pose per file)") from exc
        rows.append(row)
    return poses, rows, files


def format_pose_text(
    poses: Sequence[NDArray[np.float64]], fmt: PoseFormat, units: Units | str | None = None
) -> str:
    """A pose file (header comment, column names, one CSV row per pose) for ``poses`` (4x4, m)."""
    stated = fmt.units_or(units)
    lines = [
        f"# calwatch poses: format={fmt.name} units={stated.value}",
        ",".join(column_names(fmt)),
    ]
    lines += [",".join(repr(v) for v in pose_from_T(T, fmt, stated)) for T in poses]
    return "\n".join(lines) + "\n"
