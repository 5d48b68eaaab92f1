"""Errors a player (or a buggy caller) can trigger in the game."""

from app.errors import CalibrateError


class IllegalMoveError(CalibrateError):
    """A move the rules do not allow in the current state (e.g. an object not on the table)."""
