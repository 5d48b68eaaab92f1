"""Reading a `.viser` recording back: its length and its timed scene messages.

The format is the one `viser.infra.StateSerializer.serialize` writes and the client's
`PlaybackDecode.ts` reads: an 8-byte little-endian size of the decompressed payload, then a
zstd stream of [8-byte msgpack length][msgpack {durationSeconds, messages, viserVersion,
binaryBufferLengths}][binary buffers, each aligned to 8 bytes]. Arrays inside messages are
placeholders `{"__binary_index": i, "dtype": ...}`, resolved here to flat numpy arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import msgspec
import numpy as np
import zstandard

from app.errors import CalibrateError


class RecordingFormatError(CalibrateError):
    """Bytes that are not a readable `.viser` recording."""


@dataclass(frozen=True)
class Recording:
    """A decoded recording.

    Attributes:
        duration: playback length (s); the client loops after it.
        viser_version: version of viser that wrote it.
        messages: (time in s, message dict with its "type") in playback order.
    """

    duration: float
    viser_version: str
    messages: tuple[tuple[float, dict[str, Any]], ...]

    def of_type(self, message_type: str) -> list[tuple[float, dict[str, Any]]]:
        """The messages of one type (e.g. "SetOrientationMessage"), with their times."""
        return [(t, m) for t, m in self.messages if m.get("type") == message_type]

    def times(self) -> list[float]:
        """The distinct times at which something changes, ascending (s)."""
        return sorted({t for t, _ in self.messages})


def _resolve(obj: Any, buffers: list[np.ndarray[Any, Any]]) -> Any:
    if isinstance(obj, dict):
        if "__binary_index" in obj and "dtype" in obj:
            return buffers[obj["__binary_index"]].view(np.dtype(obj["dtype"]))
        return {k: _resolve(v, buffers) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_resolve(v, buffers) for v in obj]
    return obj


def read_recording(data: bytes) -> Recording:
    """Decode a `.viser` recording.

    Raises:
        RecordingFormatError: when `data` is truncated or not a recording.
    """
    try:
        size = int.from_bytes(data[:8], "little")
        inner = zstandard.ZstdDecompressor().decompress(data[8:], max_output_size=size)
        meta_len = int.from_bytes(inner[:8], "little")
        meta = msgspec.msgpack.decode(inner[8 : 8 + meta_len])
        offset = 8 + meta_len
        buffers: list[np.ndarray[Any, Any]] = []
        for length in meta.get("binaryBufferLengths", ()):
            offset += (8 - offset % 8) % 8
            buffers.append(np.frombuffer(inner, dtype=np.uint8, count=length, offset=offset))
            offset += length
        messages = tuple((float(t), _resolve(m, buffers)) for t, m in meta["messages"])
        return Recording(
            duration=float(meta["durationSeconds"]),
            viser_version=str(meta["viserVersion"]),
            messages=messages,
        )
    except (zstandard.ZstdError, msgspec.DecodeError, KeyError, TypeError, ValueError) as exc:
        raise RecordingFormatError(f"not a readable .viser recording: {exc}") from exc
