"""Pose tables as recording tools write them: pose rows, optionally keyed by image, index or time.

A table is CSV (``,``, tab, or ``;`` with decimal points or commas) or whitespace separated,
``#`` starts a comment, CRLF and a UTF-8 byte-order mark are fine, fields may be quoted. Its
columns, by the header line where there is one (a commented header such as TUM's
``# timestamp tx ty tz qx qy qz qw`` counts when it names every column):

- a **key column** that says which image a row belongs to: an image name (header ``image``,
  ``file``, ``filename``, ``name``, ``path``...; or a first column of non-numbers), an index
  (``index``, ``idx``, ``id``, ``frame``, ``pose``...) or a timestamp (``timestamp``, ``time``,
  ``stamp``, ``t``...);
- the **pose columns**: by name where the header names every column of the stated format
  (``x,y,z,a,b,c`` for ``kuka``; ``tx``.. for ``x``..; case and a unit suffix such as ``_mm`` or
  `` [mm]`` do not matter), and other columns are then ignored; otherwise every column that is
  not a key column, in order, as many as the format has values.

A translation column whose unit suffix contradicts the stated units is refused. Nothing is
guessed: a row that has one number more than the format and no header naming the extra column
is refused with that advice.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from enum import StrEnum

from registry.core.poses import PoseFormat, RotationRep, Units
from registry.errors import InvalidPoseFormat

__all__ = ["KeyKind", "PoseRow", "PoseTable", "parse_pose_table"]

_HEADER = re.compile(r"#\s*calwatch poses:\s*format=(\S+)\s+units=(\S+)")
_UNIT = re.compile(r"^(.*?)[\s_]*(?:\[([a-z]+)\]|\(([a-z]+)\)|_(mm|m|deg|rad))$")

_NAME_KEYS = {
    "image",
    "images",
    "img",
    "image_name",
    "imagename",
    "image_file",
    "imagefile",
    "image_path",
    "file",
    "filename",
    "file_name",
    "name",
    "path",
}
_INDEX_KEYS = {"index", "idx", "i", "n", "no", "id", "frame", "pose", "pose_id", "view", "sample"}
_TIME_KEYS = {"timestamp", "time", "stamp", "t", "time_ns", "timestamp_ns", "ns", "sec", "secs"}
_ALIASES = {"tx": "x", "ty": "y", "tz": "z", "pos_x": "x", "pos_y": "y", "pos_z": "z"}


class KeyKind(StrEnum):
    """What a table's key column holds (``none``: rows pair with images in order)."""

    NONE = "none"
    NAME = "name"
    INDEX = "index"
    TIME = "time"


@dataclass(frozen=True)
class PoseRow:
    """One pose row: its line (1-based), its key as written (``None`` without a key column),
    and its pose values as read (not yet interpreted)."""

    line: int
    key: str | None
    values: tuple[float, ...]


@dataclass(frozen=True)
class PoseTable:
    """The rows of one pose file; ``key_column`` is the key's header name where there is one."""

    source: str
    key_kind: KeyKind
    key_column: str | None
    rows: tuple[PoseRow, ...]


def _number(token: str) -> float | None:
    try:
        return float(token)
    except ValueError:
        return None


def _norm(name: str) -> tuple[str, str | None]:
    """A header name lower-cased without its unit suffix, and the unit (``x [mm]`` -> x, mm)."""
    text = name.strip().lower()
    m = _UNIT.match(text)
    if m and m.group(1):
        base = m.group(1).strip()
        return _ALIASES.get(base, base), m.group(2) or m.group(3) or m.group(4)
    return _ALIASES.get(text, text), None


_DECIMAL_COMMA = re.compile(r"^[+-]?\d*,\d+(?:[eE][+-]?\d+)?$")


def _delimiter(line: str) -> str | None:
    for d in (";", ",", "\t"):  # ';' first: its files write decimal commas
        if d in line:
            return d
    return None  # whitespace


def _fields(line: str, delimiter: str | None) -> list[str]:
    if delimiter is None:
        if '"' not in line:
            return line.split()
        (row,) = csv.reader([line.replace("\t", " ")], delimiter=" ", skipinitialspace=True)
        out = [f for f in row if f]
    else:
        (row,) = csv.reader([line], delimiter=delimiter, skipinitialspace=True)
        out = [f.strip() for f in row]
        if delimiter == ";":  # a spreadsheet in a locale that writes 512,3 for 512.3
            out = [f.replace(",", ".") if _DECIMAL_COMMA.match(f) else f for f in out]
    while out and out[-1] == "":  # spreadsheet exports end rows with a delimiter
        out.pop()
    return out


def check_header(name: str, units: str, fmt: PoseFormat, stated: Units, source: str) -> None:
    """Refuse a ``# calwatch poses:`` header that disagrees with the stated format and units."""
    if PoseFormat.from_name(name) != fmt or units != stated.value:
        raise InvalidPoseFormat(
            f"{source}: file says format={name} units={units}, but it is being read as "
            f"format={fmt.name} units={stated.value}; state the format the file was written in"
        )


def _key_kind(name: str) -> KeyKind | None:
    base, _ = _norm(name)
    for kind, names in (
        (KeyKind.NAME, _NAME_KEYS),
        (KeyKind.INDEX, _INDEX_KEYS),
        (KeyKind.TIME, _TIME_KEYS),
    ):
        if base in names:
            return kind
    return None


@dataclass(frozen=True)
class _Layout:
    key_kind: KeyKind
    key_index: int | None
    key_column: str | None
    pose_index: tuple[int, ...] | None  # None: every non-key column (no header)


def _layout(
    header: list[str] | None,
    first: list[str],
    fmt: PoseFormat,
    stated: Units,
    pose_names: list[str],
    where: str,
) -> _Layout:
    """Which column is the key and which are the pose values, from the header and first row."""
    if header is None:
        if first and _number(first[0]) is None:
            return _Layout(KeyKind.NAME, 0, None, None)
        return _Layout(KeyKind.NONE, None, None, None)
    kinds = [_key_kind(h) for h in header]
    wanted = [n.lower() for n in pose_names]
    normed = [_norm(h) for h in header]
    key_index: int | None = None
    for kind in (KeyKind.NAME, KeyKind.INDEX, KeyKind.TIME):  # an image name beats an index
        if kind in kinds:
            key_index = kinds.index(kind)
            break
    if key_index is None and first and _number(first[0]) is None and normed[0][0] not in wanted:
        key_index = 0  # a first column of names under a header we do not know
    key_kind = KeyKind.NONE
    if key_index is not None:
        key_kind = kinds[key_index] or KeyKind.NAME
    others = [i for i, k in enumerate(kinds) if k is None and i != key_index]
    by_name = {n: i for i, (n, _) in enumerate(normed) if i in others}
    if all(w in by_name for w in wanted):
        pose_index = tuple(by_name[w] for w in wanted)
    elif len(others) in (fmt.n_values, 12 if fmt.n_values == 16 else fmt.n_values):
        pose_index = tuple(others)
    else:
        extra = [header[i] for i in others]
        raise InvalidPoseFormat(
            f"{where}: the header has {len(others)} pose columns ({', '.join(extra)}) but "
            f"format {fmt.name} has {fmt.n_values} ({', '.join(pose_names)}): name them so in "
            "the header (other columns are then ignored), or remove the extra columns"
        )
    translation = {
        RotationRep.MATRIX: (3, 7, 11),
        RotationRep.MATRIX_COLUMN_MAJOR: (12, 13, 14),
    }.get(fmt.rotation, (0, 1, 2))
    for i in (pose_index[j] for j in translation if j < len(pose_index)):
        unit = normed[i][1]
        if unit in ("m", "mm") and unit != stated.value:
            raise InvalidPoseFormat(
                f"{where}: column {header[i]!r} says {unit}, but the poses are being read in "
                f"{stated.value}; state --units {unit}"
            )
    return _Layout(
        key_kind, key_index, header[key_index] if key_index is not None else None, pose_index
    )


def _identifiers(tokens: list[str]) -> bool:
    return bool(tokens) and all(
        _number(t) is None and re.match(r"^[\w\[\]()#. -]+$", t) for t in tokens
    )


def parse_pose_table(
    text: str, fmt: PoseFormat, stated: Units, pose_names: list[str], *, source: str
) -> PoseTable:
    """The table in ``text`` (not JSON; see the module docstring). ``pose_names`` are the
    format's column names; errors name ``source`` and the line."""
    lines = text.lstrip("\ufeff").splitlines()
    delimiter: str | None = None
    header: list[str] | None = None
    commented: list[str] | None = None
    body: list[tuple[int, list[str], str]] = []
    for lineno, raw in enumerate(lines, start=1):
        stripped = raw.strip()
        calwatch = _HEADER.match(stripped)
        if calwatch:
            check_header(calwatch.group(1), calwatch.group(2), fmt, stated, source)
            continue
        if stripped.startswith("#"):
            if not body and header is None:
                inner = stripped.lstrip("#").strip()
                tokens = _fields(inner, _delimiter(inner))
                commented = tokens if _identifiers(tokens) else commented
            continue
        line = stripped if '"' in stripped else stripped.split("#", 1)[0].strip()
        if not line:
            continue
        if delimiter is None and not body and header is None:
            delimiter = _delimiter(line)
        fields = _fields(line, delimiter)
        if not body and header is None and all(_number(f) is None for f in fields):
            header = fields  # one line of column names
            continue
        body.append((lineno, fields, line))
    if not body:
        raise InvalidPoseFormat(f"{source}: no pose rows found")
    if header is None and commented is not None and len(commented) == len(body[0][1]):
        header = commented
    where = f"{source}:{body[0][0]}"
    layout = _layout(header, body[0][1], fmt, stated, pose_names, where)
    rows = []
    for lineno, fields, line in body:
        if header is not None and len(fields) != len(header):
            raise InvalidPoseFormat(
                f"{source}:{lineno}: {len(fields)} fields but the header has {len(header)} "
                f"({', '.join(header)})"
            )
        key = None if layout.key_index is None else fields[layout.key_index]
        picked = (
            [f for i, f in enumerate(fields) if i != layout.key_index]
            if layout.pose_index is None
            else [fields[i] for i in layout.pose_index]
        )
        values = [_number(f) for f in picked]
        if not picked or any(v is None for v in values):
            raise InvalidPoseFormat(f"{source}:{lineno}: not a row of numbers: {line!r}")
        rows.append(PoseRow(lineno, key, tuple(float(v) for v in values if v is not None)))
    return PoseTable(source, layout.key_kind, layout.key_column, tuple(rows))
