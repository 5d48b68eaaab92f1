"""One typed settings object, read from the environment (prefix `CALIBRATE_`) or a `.env` file."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

from app.robots.config import DEFAULT_CONFIG_DIR


class Settings(BaseSettings):
    """Server and planner settings.

    Every field can be set as `CALIBRATE_<NAME>` in the environment, e.g.
    `CALIBRATE_DATABASE_URL=sqlite:///study.db`.
    """

    model_config = SettingsConfigDict(env_prefix="CALIBRATE_", env_file=".env", extra="ignore")

    environment: Literal["development", "production"] = "development"
    database_url: str = Field(default="sqlite:///calibrate.db")
    config_dir: Path = Field(default=DEFAULT_CONFIG_DIR, description="The study_config/ folder.")
    cache_dir: Path = Field(
        default=Path(".calibrate_cache"), description="Where planned demonstrations are cached."
    )
    admin_password: SecretStr | None = None
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=1, le=65535)
