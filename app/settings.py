"""One typed settings object, read from the environment (prefix `CALIBRATE_`) or a `.env` file."""

from __future__ import annotations

import secrets
from pathlib import Path
from typing import Literal
from urllib.parse import urlsplit

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from app.core.robots.robot_file import DEFAULT_CONFIG_DIR, config_dir_for

_PLACEHOLDERS = {
    "",
    "changethis",
    "change-me",
    "changeme",
    "admin",
    "administrator",
    "password",
    "passwort",
    "secret",
    "letmein",
    "calibrate",
    "qwerty",
    "welcome",
}
_MIN_PASSWORD_CHARS = 12
_MIN_DISTINCT_CHARS = 8
# Runs along the alphabet, the digits and the keyboard, which pass a count of distinct characters.
_RUNS = ("abcdefghijklmnopqrstuvwxyz", "0123456789" * 3, "qwertyuiopasdfghjklzxcvbnm")


def admin_password_problem(password: str) -> str | None:
    """Why `password` is no real admin password for a live study, or None.

    A real one has at least 12 characters, at least 8 different ones (so no run of spaces,
    `aaaaaaaaaaaa` or `abcabcabcabc`), is no run along the alphabet, digits or keyboard, and is
    no known placeholder, however decorated with digits and punctuation (`Password1234!`).
    """
    if not password:
        return "is not set"
    if not password.strip():
        return "is only whitespace"
    if len(password) < _MIN_PASSWORD_CHARS:
        return f"has fewer than {_MIN_PASSWORD_CHARS} characters"
    if len(set(password)) < _MIN_DISTINCT_CHARS:
        return f"has fewer than {_MIN_DISTINCT_CHARS} different characters"
    plain = password.lower().replace(" ", "")
    if any(plain in run for run in _RUNS):
        return "is a run of consecutive letters, digits or keys"
    letters = "".join(c for c in password.lower() if c.isalpha())
    if any(letters == p * (len(letters) // len(p)) for p in _PLACEHOLDERS if p and letters):
        return "is a known placeholder"
    return None


class Settings(BaseSettings):
    """Server, storage and planner settings.

    Every field can be set as `CALIBRATE_<NAME>` in the environment, e.g.
    `CALIBRATE_DATABASE_URL=sqlite:///study.db`.
    """

    model_config = SettingsConfigDict(
        env_prefix="CALIBRATE_",
        env_file=".env",
        extra="ignore",
        hide_input_in_errors=True,  # a refused admin password is not echoed to the log
    )

    environment: Literal["development", "production"] = "development"
    database_url: str = Field(default="sqlite:///calibrate.db")
    config_dir: Path = Field(
        default=DEFAULT_CONFIG_DIR,
        description="The folder of robots/ and params/; default the study file's folder when "
        "that has a robots/ folder, else the repository's study_config/.",
    )
    study_config: Path | None = Field(
        default=None,
        description="The study file (TOML); default `<config_dir>/study.toml`.",
    )
    cache_dir: Path = Field(
        default=Path(".calibrate_cache"),
        description="Where planned demonstrations and their recordings are cached.",
    )
    admin_password: SecretStr | None = Field(
        default=None,
        description="Password of the admin dashboard; generated and printed when unset.",
    )
    admin_session_hours: float = Field(
        default=12.0, gt=0, le=24 * 30, description="How long a dashboard login lasts (h)."
    )
    admin_max_failures: int = Field(
        default=5, ge=1, description="Wrong passwords in a row before logins are held back."
    )
    admin_lockout_seconds: float = Field(
        default=60.0,
        ge=0,
        description="How long logins from a client are refused after too many wrong passwords.",
    )
    admin_target_per_cell: int | None = Field(
        default=None,
        ge=1,
        description="Participants wanted per robot x condition cell (the overview's 'full').",
    )
    sqlite_busy_timeout_ms: int = Field(
        default=15_000, ge=0, description="How long a SQLite writer waits for the lock."
    )
    db_read_threads: int = Field(
        default=4,
        ge=1,
        le=64,
        description="Worker threads for participants' reads (each holds one pooled connection).",
    )
    db_write_threads: int | None = Field(
        default=None,
        ge=1,
        le=64,
        description="Worker threads for participants' writes; default 1 on SQLite (which "
        "writes one at a time: more threads only wait), 8 elsewhere.",
    )
    db_pool_size: int | None = Field(
        default=None,
        ge=1,
        description="Pooled connections per process; default: the worker threads plus 8.",
    )
    db_max_overflow: int = Field(
        default=8, ge=0, description="Connections opened beyond the pool under a burst."
    )
    db_wait_seconds: float = Field(
        default=10.0,
        gt=0,
        le=120,
        description="How long a request waits for the database before it is answered 503.",
    )
    db_synchronous_commit: bool = Field(
        default=True,
        description="PostgreSQL: each commit waits until it is on disk. Off, a crash of the "
        "PostgreSQL server or machine (never of this server) may lose the last moments' "
        "answers; SQLite's WAL mode makes that trade by default.",
    )
    thread_switch_ms: float = Field(
        default=1.0,
        gt=0,
        le=100,
        description="How long a thread of a server process may hold Python's interpreter lock "
        "while another waits (Python's default is 5): a request returning from each database "
        "call waits up to this long for its turn.",
    )
    touch_interval_seconds: float = Field(
        default=1.0,
        gt=0,
        le=60,
        description="How often page-view bookkeeping (last seen, page loads) is written.",
    )
    workers: int = Field(
        default=1,
        ge=1,
        le=64,
        description="Server processes (`python -m app --workers N`); all share the database.",
    )
    trusted_proxies: str | None = Field(
        default=None,
        description="Addresses of reverse proxies whose X-Forwarded-For/-Proto are believed "
        "(comma-separated IPs or networks, '*' for any); default none: the client address is "
        "the connection's.",
    )
    max_request_bytes: int = Field(
        default=1024 * 1024, gt=0, description="Largest accepted request body (bytes)."
    )
    show_progress: bool = Field(
        default=True, description="Print progress bars while preparing the study on start."
    )
    prepare_workers: int = Field(
        default=0,
        ge=0,
        le=64,
        description="Processes that plan and record demonstrations (only when something is not "
        "cached yet); 0: one per CPU core. The random pool is prepared behind the running server.",
    )
    science_check: bool = Field(
        default=True,
        description="Check each robot's science at start-up, in the background: with its "
        "planner and simulated-human parameters, do the simulated people differ and does belief "
        "beat static and random (kept in the cache folder; the log and the dashboard warn).",
    )
    adaptive_workers: int = Field(
        default=0,
        ge=0,
        le=64,
        description="Processes per server process that plan and record the adaptive "
        "condition's demonstrations while participants wait; 0: one per CPU core. Started only "
        "when the study lists the adaptive condition.",
    )
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=1, le=65535)
    entry_limit_per_address: int = Field(
        default=20,
        ge=0,
        description="New participants one client address may make per "
        "`entry_limit_window_seconds` (per server process); the next entry is answered 429. "
        "0: no limit (bots and load tests from one machine).",
    )
    entry_limit_window_seconds: float = Field(
        default=600.0, gt=0, le=24 * 3600, description="The entry limit's window (s)."
    )
    public_url: str | None = Field(
        default=None,
        description="The address participants and the experimenter open the study at, e.g. "
        "`https://study.example.org` (scheme, host and a port other than the scheme's; no "
        "path): the dashboard's entry link and bots command name it, and a dashboard change is "
        "accepted only from a page of this origin. Required in production (https); in "
        "development the address the server listens on, `http://{host}:{port}`. Never taken "
        "from a request's `Host`.",
    )

    @field_validator("public_url")
    @classmethod
    def _an_origin(cls, value: str | None) -> str | None:
        if value is None:
            return None
        parts = urlsplit(value.strip())
        try:
            parts.port  # noqa: B018 (raises for a port that is no number or out of range)
        except ValueError as exc:
            raise ValueError(f"public_url {value!r}: {exc}") from exc
        path = parts.path not in ("", "/") or parts.query or parts.fragment or "@" in parts.netloc
        if parts.scheme.lower() not in ("http", "https") or not parts.hostname or path:
            raise ValueError(
                f"public_url {value!r} must be http(s)://host[:port], with no path, query or user"
            )
        return f"{parts.scheme.lower()}://{parts.netloc.lower()}"

    @model_validator(mode="after")
    def _config_dir_beside_study(self) -> Settings:
        # A study file elsewhere brings its own robots and parameters (docs/own-robot.md).
        if "config_dir" not in self.model_fields_set:
            self.config_dir = config_dir_for(self.study_config)
        return self

    @model_validator(mode="after")
    def _real_secrets_in_production(self) -> Settings:
        if self.is_production:
            pw = self.admin_password.get_secret_value() if self.admin_password else ""
            if (problem := admin_password_problem(pw)) is not None:
                raise ValueError(
                    f"CALIBRATE_ADMIN_PASSWORD {problem}: production needs a real password of "
                    f"at least {_MIN_PASSWORD_CHARS} characters, {_MIN_DISTINCT_CHARS} of them "
                    "different, no run of keys and no placeholder"
                )
            if self.public_url is None or not self.public_url.startswith("https://"):
                raise ValueError(
                    "CALIBRATE_PUBLIC_URL must be set in production to the https:// address "
                    "participants open the study at (e.g. https://study.example.org)"
                )
        return self

    @property
    def base_url(self) -> str:
        """The study's address: `public_url`, or in development `http://{host}:{port}`."""
        if self.public_url is not None:
            return self.public_url
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    @property
    def is_production(self) -> bool:
        """A live study: real secrets, real codes, the consent page's real details (the study's
        own checks are `app.study.study_file.production_problems`)."""
        return self.environment == "production"

    @property
    def write_threads(self) -> int:
        """Worker threads for participants' writes."""
        if self.db_write_threads is not None:
            return self.db_write_threads
        return 1 if self.database_url.startswith("sqlite") else 8

    @property
    def pool_size(self) -> int:
        """Pooled connections per process."""
        return self.db_pool_size or self.db_read_threads + self.write_threads + 8

    @property
    def study_config_path(self) -> Path:
        """The study file that will be loaded."""
        return self.study_config or self.config_dir / "study.toml"

    def ensure_admin_password(self) -> tuple[SecretStr, bool]:
        """The admin password, generating one (development only) when none is configured.

        Returns:
            the password and whether it was generated now (so the caller prints it once).
        """
        if self.admin_password is not None:
            return self.admin_password, False
        self.admin_password = SecretStr(secrets.token_urlsafe(12))
        return self.admin_password, True
