"""[registry] settings: precedence, unknown keys, a named config that does not exist."""

from __future__ import annotations

from pathlib import Path

import pytest

from registry.errors import InvalidInput
from registry.settings import RegistrySettings, load_registry_settings, resolve_db


def test_precedence_env_over_file_over_default(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cfg = tmp_path / "calwatch.toml"
    cfg.write_text(
        '[registry]\nintrinsics_rms_max_px = 0.7\ndata_dir = "/srv/cw"\n[monitor]\nx = 1\n'
    )
    assert load_registry_settings(cfg).intrinsics_rms_max_px == 0.7
    monkeypatch.setenv("CALWATCH_REGISTRY_INTRINSICS_RMS_MAX_PX", "0.9")
    s = load_registry_settings(cfg)
    assert s.intrinsics_rms_max_px == 0.9 and s.gates().intrinsics_rms_max_px == 0.9
    assert load_registry_settings(None).hand_eye_consistency_max_mm == 3.0


def test_bad_config(tmp_path: Path) -> None:
    with pytest.raises(InvalidInput, match="does not exist"):
        load_registry_settings(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[registry]\nbogus = 1\n")
    with pytest.raises(InvalidInput, match="bogus: Extra inputs are not permitted"):
        load_registry_settings(bad)
    bad.write_text("[registry\n")
    with pytest.raises(InvalidInput, match="not valid TOML"):
        load_registry_settings(bad)


def test_db_url_resolution(tmp_path: Path) -> None:
    s = RegistrySettings(data_dir=tmp_path / "cfg")
    assert resolve_db("sqlite:///x.db", s, {}).url == "sqlite:///x.db"
    assert resolve_db(
        None, RegistrySettings(db_url="postgresql+psycopg://h/db"), {}
    ).url.startswith("postgresql")
    env = {"CALWATCH_DATA_DIR": str(tmp_path / "env")}
    assert resolve_db(None, s, env).url == f"sqlite:///{tmp_path}/env/calwatch.db"
    got = resolve_db(None, s, {})
    assert got.url == f"sqlite:///{tmp_path}/cfg/calwatch.db" and got.embedded_default
    xdg = resolve_db(None, RegistrySettings(), {"XDG_DATA_HOME": str(tmp_path / "xdg")})
    assert xdg.url == f"sqlite:///{tmp_path}/xdg/calwatch/calwatch.db"


def test_a_config_file_without_a_registry_section_gives_its_defaults(tmp_path: Path) -> None:
    # A cell's config may hold only [monitor]/[daemon]: every command reads [registry] from it.
    cfg = tmp_path / "calwatch.toml"
    cfg.write_text("[daemon]\nport = 9999\n")
    assert load_registry_settings(cfg) == RegistrySettings()
