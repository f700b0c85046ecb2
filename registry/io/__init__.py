"""File formats in and out: calibration interchange, robot pose files, datasets.

Calibration interchange: ROS camera_info YAML, OpenCV FileStorage YAML/JSON, calwatch JSON, the
ROS static-transform line, and the importer that turns a file plus options into an artefact
(robot pose files: :mod:`registry.io.poses`; datasets: their own modules).

Readers take the file's text and a ``source`` name (for messages) and raise
:class:`~registry.errors.InvalidArtefactFile` naming the file and the problem; writers return
text. Files are read and written by the caller (the CLI), so these functions stay testable.
"""

from registry.io.calwatch_json import LoadedArtefact, dump_artefact_version, load_calwatch_json
from registry.io.camera_info import CameraInfo, read_camera_info, write_camera_info
from registry.io.formats import FileFormat
from registry.io.opencv_storage import OpenCVCalibration, read_opencv_storage, write_opencv_storage
from registry.io.tf import format_static_transform, parse_static_transform

__all__ = [
    "CameraInfo",
    "FileFormat",
    "LoadedArtefact",
    "OpenCVCalibration",
    "dump_artefact_version",
    "format_static_transform",
    "load_calwatch_json",
    "parse_static_transform",
    "read_camera_info",
    "read_opencv_storage",
    "write_camera_info",
    "write_opencv_storage",
]
