"""The pixel size a PNG or JPEG declares in its header, read without decoding the image.

A 1 MB PNG can declare 30000x30000 px (a decompression bomb: ``cv2.imdecode`` allocates what
the header says). Reading the size first lets a caller refuse a frame before any pixel is
decoded: PNG's ``IHDR`` is the first chunk after the signature; a JPEG's size is in its first
start-of-frame (``SOFn``) segment, found by walking the segment lengths from ``SOI``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

__all__ = ["ImageHeader", "read_image_header"]

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SOI = b"\xff\xd8"
# SOF0..SOF15 carry the frame size, except DHT (C4), JPG (C8) and DAC (CC)
_JPEG_SOF = {0xC0 + n for n in range(16)} - {0xC4, 0xC8, 0xCC}
_JPEG_STANDALONE = {0x01, *range(0xD0, 0xD8)}  # TEM, RST0..7: no length field
_JPEG_SOS, _JPEG_EOI = 0xDA, 0xD9


@dataclass(frozen=True)
class ImageHeader:
    """``format`` ('png' or 'jpeg') and the declared size in pixels."""

    format: str
    width_px: int
    height_px: int


def read_image_header(data: bytes) -> ImageHeader:
    """The format and declared size of PNG/JPEG ``data``; ValueError naming what is wrong."""
    if data.startswith(_PNG_SIGNATURE):
        return _png(data)
    if data.startswith(_JPEG_SOI):
        return _jpeg(data)
    raise ValueError("frame: not a PNG or JPEG (no PNG signature, no JPEG SOI marker)")


def _png(data: bytes) -> ImageHeader:
    head = data[8:24]  # length (4), 'IHDR', width (4), height (4)
    if len(head) < 16 or head[4:8] != b"IHDR":
        raise ValueError("frame: PNG without an IHDR chunk after its signature")
    width, height = struct.unpack(">II", head[8:16])
    return ImageHeader("png", width, height)


def _jpeg(data: bytes) -> ImageHeader:
    pos = 2
    while pos + 4 <= len(data):
        if data[pos] != 0xFF:
            raise ValueError(f"frame: JPEG segment marker expected at byte {pos}")
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte before a marker
            pos += 1
            continue
        if marker in _JPEG_STANDALONE:
            pos += 2
            continue
        if marker in (_JPEG_SOS, _JPEG_EOI):
            break
        (length,) = struct.unpack(">H", data[pos + 2 : pos + 4])
        if marker in _JPEG_SOF:
            body = data[pos + 4 : pos + 9]  # precision (1), height (2), width (2)
            if len(body) < 5:
                break
            height, width = struct.unpack(">HH", body[1:5])
            return ImageHeader("jpeg", width, height)
        if length < 2:
            raise ValueError(f"frame: JPEG segment of length {length} at byte {pos}")
        pos += 2 + length
    raise ValueError("frame: JPEG without a start-of-frame (SOF) segment before its scan data")
