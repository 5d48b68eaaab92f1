"""Dashboard access: one password from the settings, server-side sessions, a lock-out delay.

- The password is compared in constant time (`hmac.compare_digest` over SHA-256 digests, so
  neither its content nor its length leaks through timing).
- A login yields a random session token for an HttpOnly, SameSite=Strict cookie; the server
  keeps only the token's SHA-256 with its expiry, so logout ends the session for good. Sessions
  live in memory: a server restart logs everyone out, which a single-process study server can
  afford.
- After `max_failures` wrong passwords in a row from one client, that client's logins are
  refused, right password or not, for `lockout_seconds`; each further wrong password after the
  delay starts another one. A right password clears the count.
- Time comes from an injectable monotonic clock, so tests step it instead of sleeping.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import SecretStr

from app.errors import CalibrateError

COOKIE_NAME = "calibrate_admin"
_MAX_TRACKED_CLIENTS = 10_000


class AdminAuthError(CalibrateError):
    """A login or a session the dashboard refuses."""


class NotConfiguredError(AdminAuthError):
    """No admin password is configured (set CALIBRATE_ADMIN_PASSWORD)."""


class WrongPasswordError(AdminAuthError):
    """The password is not the admin password."""


class LockedOutError(AdminAuthError):
    """Too many wrong passwords from this client; retry after `retry_after` seconds."""

    def __init__(self, retry_after: float) -> None:
        super().__init__(
            f"too many wrong passwords: logins from here are held back for "
            f"{max(1, round(retry_after))} s"
        )
        self.retry_after = retry_after


def _digest(value: str) -> bytes:
    return hashlib.sha256(value.encode()).digest()


@dataclass(frozen=True)
class AdminSession:
    """A logged-in dashboard session (`expires_at` on the auth's clock)."""

    token_sha256: str
    expires_at: float


@dataclass
class _Failures:
    count: int = 0
    locked_until: float = 0.0


class AdminAuth:
    """The dashboard's password check, sessions and lock-out (thread-safe)."""

    def __init__(
        self,
        password: SecretStr | None,
        *,
        session_seconds: float,
        max_failures: int,
        lockout_seconds: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._password = _digest(password.get_secret_value()) if password else None
        self.session_seconds = session_seconds
        self.max_failures = max_failures
        self.lockout_seconds = lockout_seconds
        self.clock = clock
        self._sessions: dict[str, AdminSession] = {}
        self._failures: OrderedDict[str, _Failures] = OrderedDict()
        self._lock = threading.Lock()

    @property
    def configured(self) -> bool:
        """Whether a password is set (without one nobody can log in)."""
        return self._password is not None

    def login(self, password: str, client: str) -> str:
        """A new session token for the right password.

        Raises:
            NotConfiguredError: no admin password is set.
            LockedOutError: this client gave too many wrong passwords recently.
            WrongPasswordError: the password is wrong.
        """
        if self._password is None:
            raise NotConfiguredError("no admin password is configured (CALIBRATE_ADMIN_PASSWORD)")
        now = self.clock()
        with self._lock:
            f = self._failures.get(client)
            if f is not None and now < f.locked_until:
                raise LockedOutError(f.locked_until - now)
        # Compare digests: equal lengths, and compare_digest takes the same time for any input.
        ok = hmac.compare_digest(_digest(password), self._password)
        with self._lock:
            if not ok:
                f = self._failures.setdefault(client, _Failures())
                self._failures.move_to_end(client)
                f.count += 1
                if f.count >= self.max_failures:
                    f.locked_until = now + self.lockout_seconds
                while len(self._failures) > _MAX_TRACKED_CLIENTS:
                    self._failures.popitem(last=False)
                raise WrongPasswordError("wrong password")
            self._failures.pop(client, None)
            token = secrets.token_urlsafe(32)
            key = hashlib.sha256(token.encode()).hexdigest()
            self._sessions[key] = AdminSession(key, now + self.session_seconds)
            self._prune(now)
            return token

    def session(self, token: str | None) -> AdminSession | None:
        """The live session of a cookie's token, or None (unknown, expired or logged out)."""
        if not token or len(token) > 256:
            return None
        key = hashlib.sha256(token.encode()).hexdigest()
        now = self.clock()
        with self._lock:
            s = self._sessions.get(key)
            if s is None:
                return None
            if now >= s.expires_at:
                del self._sessions[key]
                return None
            return s

    def logout(self, token: str | None) -> None:
        """End the session of `token` (nothing happens for an unknown token)."""
        if not token:
            return
        key = hashlib.sha256(token.encode()).hexdigest()
        with self._lock:
            self._sessions.pop(key, None)

    def seconds_left(self, s: AdminSession) -> float:
        """How long the session lasts from now (s)."""
        return max(0.0, s.expires_at - self.clock())

    def _prune(self, now: float) -> None:
        for key in [k for k, s in self._sessions.items() if now >= s.expires_at]:
            del self._sessions[key]
