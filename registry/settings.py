"""Registry configuration: TOML section ``[registry]``, environment overrides, URL resolution.

Precedence, highest first: explicit arguments (``--db``), environment (``CALWATCH_DB``,
``CALWATCH_DATA_DIR``, ``CALWATCH_REGISTRY_<KEY>``), the config file's ``[registry]`` section,
defaults. Unknown keys are refused. A config file that is named but missing is an error, never
silent defaults.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, TypeVar

from pydantic import Field, ValidationError, model_validator
from pydantic_settings import (
    BaseSettings,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    TomlConfigSettingsSource,
)

from registry.artefacts import describe_validation_error
from registry.errors import InvalidInput
from registry.gates import GateThresholds
from registry.io.ros_frames import TfNames

__all__ = [
    "ConfigSection",
    "DbTarget",
    "RegistrySettings",
    "load_registry_settings",
    "load_section",
    "resolve_data_dir",
    "resolve_db",
]


class ConfigSection(BaseSettings):
    """One ``[section]`` of the calwatch TOML file: init arguments, then the environment, then the
    file (the precedence documented above). Subclasses set ``toml_table_header``."""

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        return (init_settings, env_settings, TomlConfigSettingsSource(settings_cls))


S = TypeVar("S", bound=ConfigSection)


def load_section(cls: type[S], config_path: str | Path | None) -> S:
    """Read section ``cls`` from ``config_path`` (must exist when given) plus the environment.

    A file without the section gives its defaults (pydantic-settings would raise KeyError)."""
    name = cls.model_config.get("toml_table_header", ("?",))[0]
    if config_path is None:
        try:
            return cls()
        except ValidationError as exc:
            raise InvalidInput(f"[{name}] settings: {describe_validation_error(exc)}") from exc
    path = Path(config_path)
    if not path.is_file():
        raise InvalidInput(f"config file {path} does not exist (given by --config/CALWATCH_CONFIG)")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InvalidInput(f"config file {path} is not valid TOML: {exc}") from exc
    if name not in data:
        return load_section(cls, None)
    config = SettingsConfigDict(**{**cls.model_config, "toml_file": path})
    bound: type[S] = type(f"_{cls.__name__}FromFile", (cls,), {"model_config": config})
    try:
        return bound()
    except ValidationError as exc:
        raise InvalidInput(
            f"config file {path} [{name}]: {describe_validation_error(exc)}"
        ) from exc


_TF_NAME = r"^[A-Za-z_][A-Za-z0-9_/]{0,127}$"
"""A ROS TF frame id: letters, digits, underscores, slashes (``base_link``, ``camera/optical``)."""


class RegistrySettings(ConfigSection):
    """``[registry]`` keys. Gate thresholds are documented in :mod:`registry.gates`."""

    model_config = SettingsConfigDict(
        env_prefix="CALWATCH_REGISTRY_", extra="forbid", toml_table_header=("registry",)
    )
    db_url: str | None = Field(None, description="SQLAlchemy URL; default SQLite in data_dir")
    data_dir: Path | None = Field(None, description="default $XDG_DATA_HOME/calwatch")
    auto_migrate_default: bool = Field(
        True, description="register creates+migrates a brand-new embedded default SQLite file"
    )
    intrinsics_rms_good_px: float = 0.3
    intrinsics_rms_max_px: float = 0.5
    hand_eye_consistency_good_mm: float = 1.0
    hand_eye_consistency_max_mm: float = 3.0
    hand_eye_consistency_max_deg: float = 1.5
    grasp_error_max_mm: float | None = None
    fiducial_noise_max_mm: float | None = None
    tf_base_frame: str | None = Field(
        None, pattern=_TF_NAME, description="the cell's TF name of calwatch's base frame"
    )
    tf_flange_frame: str | None = Field(
        None, pattern=_TF_NAME, description="the cell's TF name of calwatch's flange frame"
    )
    tf_cam_frame: str | None = Field(
        None, pattern=_TF_NAME, description="the cell's TF name of calwatch's cam frame"
    )
    tf_cam_frames: dict[str, Annotated[str, Field(pattern=_TF_NAME)]] = Field(
        default_factory=dict,
        description="per camera serial: its TF name of the cam frame (overrides tf_cam_frame)",
    )

    @model_validator(mode="after")
    def _distinct_cameras(self) -> RegistrySettings:
        names = list(self.tf_cam_frames.values())
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(
                f"tf_cam_frames: {', '.join(dup)} named for several cameras; each camera needs "
                "its own TF frame"
            )
        return self

    def tf_names(self, camera: str | None = None) -> TfNames:
        """calwatch frame -> the cell's TF name, for every ROS-facing output (``camera``: the
        camera's own cam frame name from ``tf_cam_frames`` where given)."""
        cam = self.tf_cam_frames.get(camera or "", self.tf_cam_frame)
        return TfNames(base=self.tf_base_frame, flange=self.tf_flange_frame, cam=cam)

    def gates(self) -> GateThresholds:
        return GateThresholds(**{k: getattr(self, k) for k in GateThresholds.model_fields})


def load_registry_settings(config_path: str | Path | None) -> RegistrySettings:
    """Read ``[registry]`` from ``config_path`` (must exist when given) plus the environment."""
    return load_section(RegistrySettings, config_path)


@dataclass(frozen=True)
class DbTarget:
    """The resolved database URL, and whether it is the embedded default SQLite file."""

    url: str
    embedded_default: bool


def resolve_db(
    db_url: str | None, settings: RegistrySettings, env: Mapping[str, str] | None = None
) -> DbTarget:
    """``--db``/``CALWATCH_DB`` (``db_url``), else ``[registry] db_url``, else SQLite in data_dir.

    data_dir is ``CALWATCH_DATA_DIR``, else ``[registry] data_dir``, else
    ``$XDG_DATA_HOME/calwatch`` (``~/.local/share/calwatch``).
    """
    if db_url:
        return DbTarget(db_url, embedded_default=False)
    if settings.db_url:
        return DbTarget(settings.db_url, embedded_default=False)
    path = resolve_data_dir(settings, env) / "calwatch.db"
    return DbTarget(f"sqlite:///{path}", embedded_default=True)


def resolve_data_dir(settings: RegistrySettings, env: Mapping[str, str] | None = None) -> Path:
    """``CALWATCH_DATA_DIR``, else ``[registry] data_dir``, else ``$XDG_DATA_HOME/calwatch``
    (``~/.local/share/calwatch``), absolute."""
    env = os.environ if env is None else env
    data_dir: Any = env.get("CALWATCH_DATA_DIR") or settings.data_dir
    if not data_dir:
        xdg = env.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
        data_dir = Path(xdg) / "calwatch"
    return Path(data_dir).expanduser().resolve()
