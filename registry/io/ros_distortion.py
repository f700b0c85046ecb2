"""The ROS names of the distortion models: the one conversion at the edge.

Inside calwatch a lens is a :class:`~registry.core.distortion.DistortionModel`. Two outside
namings exist and both are kept byte for byte in what calwatch writes:

- ``camera_info`` (ROS ``camera_calibration_parsers``, ``image_geometry``): ``plumb_bob`` =
  radtan5, ``rational_polynomial`` = radtan8, ``equidistant`` = fisheye; radtan12/14 have no
  name there.
- ``foxglove`` (``foxglove.CameraCalibration`` in the pick log): ``plumb_bob`` = radtan5,
  ``rational_polynomial`` = radtan8/12/14 (the coefficient count says which), ``kannala_brandt``
  = fisheye.
"""

from __future__ import annotations

from enum import StrEnum

from registry.core.distortion import DistortionModel
from registry.errors import InvalidInput

__all__ = ["RosNaming", "distortion_from_ros", "ros_distortion_name", "ros_names"]


class RosNaming(StrEnum):
    """Which outside naming of the distortion models."""

    CAMERA_INFO = "camera_info"
    FOXGLOVE = "foxglove"


_M = DistortionModel
_NAMES: dict[RosNaming, dict[str, tuple[DistortionModel, ...]]] = {
    RosNaming.CAMERA_INFO: {
        "plumb_bob": (_M.RADTAN5,),
        "rational_polynomial": (_M.RADTAN8,),
        "equidistant": (_M.FISHEYE,),
    },
    RosNaming.FOXGLOVE: {
        "plumb_bob": (_M.RADTAN5,),
        "rational_polynomial": (_M.RADTAN8, _M.RADTAN12, _M.RADTAN14),
        "kannala_brandt": (_M.FISHEYE,),
    },
}


def ros_names(naming: RosNaming) -> tuple[str, ...]:
    """The distortion model names ``naming`` knows, in its order."""
    return tuple(_NAMES[naming])


def ros_distortion_name(model: DistortionModel, naming: RosNaming) -> str:
    """The ``naming`` name of ``model``; raises :class:`InvalidInput` when it has none."""
    for name, models in _NAMES[naming].items():
        if model in models:
            return name
    raise InvalidInput(
        f"{naming.value} has no distortion model for {model.value}: it names "
        f"{', '.join(m.value for ms in _NAMES[naming].values() for m in ms)}"
    )


def distortion_from_ros(name: str, naming: RosNaming, n_coefficients: int) -> DistortionModel:
    """The model ``name`` stands for in ``naming``, with ``n_coefficients`` deciding between
    the models one name covers (Foxglove's ``rational_polynomial``). A name of one model
    returns it whatever the count (the payload or camera built from it checks the count).
    Raises :class:`InvalidInput` for an unknown name or a count no model of the name has."""
    models = _NAMES[naming].get(name)
    if models is None:
        raise InvalidInput(
            f"distortion_model {name!r} is not one of {', '.join(ros_names(naming))}"
        )
    if len(models) == 1:
        return models[0]
    for m in models:
        if m.accepts(n_coefficients):
            return m
    counts = " or ".join(str(m.n_coefficients) for m in models)
    raise InvalidInput(f"{name} takes {counts} coefficients, got {n_coefficients}")
