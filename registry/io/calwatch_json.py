"""calwatch JSON: a lossless file of one artefact (and, when exported from a registry, its
version, content hash, provenance and status).

``{"calwatch": "artefact", "format_version": 1, "artefact": {...}, "version": N,
"content_hash": "sha256:...", "provenance": {...}, "status": "...", "gate_failures": [...]}``;
a hand-written file may hold only ``artefact``. On reading, a stated content hash must match
the artefact, so a corrupted or hand-edited export is caught.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from registry.artefacts import (
    Artefact,
    ArtefactVersion,
    Provenance,
    describe_validation_error,
)
from registry.errors import InvalidArtefactFile

__all__ = ["FORMAT_VERSION", "LoadedArtefact", "dump_artefact_version", "load_calwatch_json"]

FORMAT_VERSION = 1


@dataclass(frozen=True)
class LoadedArtefact:
    artefact: Artefact
    version: ArtefactVersion | None
    """The full stored version when the file is a registry export, else ``None``."""
    provenance: Provenance | None


def dump_artefact_version(version: ArtefactVersion) -> str:
    """Pretty, sorted JSON of ``version`` (floats in shortest round-trip form)."""
    data = version.model_dump(mode="json")
    doc = {"calwatch": "artefact", "format_version": FORMAT_VERSION, **data}
    return json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n"


def dump_artefact(artefact: Artefact) -> str:
    doc = {
        "calwatch": "artefact",
        "format_version": FORMAT_VERSION,
        "artefact": artefact.model_dump(mode="json"),
    }
    return json.dumps(doc, indent=2, sort_keys=True, allow_nan=False) + "\n"


def _parse(text: str, source: str) -> dict[str, Any]:
    if not text.strip():
        raise InvalidArtefactFile(source, "the file is empty")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        truncated = " (truncated?)" if exc.pos >= len(text.rstrip()) else ""
        raise InvalidArtefactFile(
            source, f"malformed JSON at line {exc.lineno} column {exc.colno}: {exc.msg}{truncated}"
        ) from exc
    if not isinstance(doc, dict) or doc.get("calwatch") != "artefact":
        raise InvalidArtefactFile(
            source, 'not a calwatch artefact file (no "calwatch": "artefact")'
        )
    if doc.get("format_version") != FORMAT_VERSION:
        raise InvalidArtefactFile(
            source, f"format_version {doc.get('format_version')!r}, expected {FORMAT_VERSION}"
        )
    return doc


def load_calwatch_json(text: str, source: str) -> LoadedArtefact:
    """Read a calwatch JSON file; raise :class:`InvalidArtefactFile` naming the problem."""
    doc = _parse(text, source)
    if "artefact" not in doc:
        raise InvalidArtefactFile(source, 'missing "artefact"')
    try:
        if "version" in doc:
            body = {k: v for k, v in doc.items() if k not in ("calwatch", "format_version")}
            version = ArtefactVersion.model_validate(body)
            artefact = version.artefact
        else:
            version = None
            artefact = Artefact.model_validate(doc["artefact"])
            if "provenance" in doc:
                raise InvalidArtefactFile(source, 'provenance without "version"')
    except ValidationError as exc:
        raise InvalidArtefactFile(source, describe_validation_error(exc)) from exc
    stated = doc.get("content_hash")
    if stated is not None and stated != artefact.content_hash():
        raise InvalidArtefactFile(
            source,
            f"content_hash {stated} does not match the artefact ({artefact.content_hash()}): "
            "the file was changed after export",
        )
    provenance = None if version is None else version.provenance
    return LoadedArtefact(artefact=artefact, version=version, provenance=provenance)
