"""A fading trail of the hand, drawn on the surface under it.

The trail is one line-segment node whose points are the hand's recent positions projected onto
the surface (root frame). A point's colour goes from the trail colour to the surface colour as
it ages, so the trail seems to fade into the surface, and points older than `seconds` are
dropped. Its arrays shift by one sample per frame, which zstd compresses almost to nothing.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import viser

from app.viewer.config import Rgb, TrailConfig

FloatArray = npt.NDArray[np.float64]


class HandTrail:
    """The trail node (and optional drop line from the hand to it) of one recording."""

    def __init__(
        self, scene: viser.SceneApi, name: str, config: TrailConfig, surface_color: Rgb
    ) -> None:
        self._config = config
        self._near = np.asarray(config.color, dtype=np.float64)
        self._far = np.asarray(surface_color, dtype=np.float64)
        self._times: list[float] = []
        self._points: list[FloatArray] = []
        dummy = np.zeros((1, 2, 3))
        # Per-vertex colours from the start: the client compiles the line's material once, so a
        # line created with one uniform colour stays white when given vertex colours later.
        self._line = scene.add_line_segments(
            f"{name}/line",
            dummy,
            colors=np.broadcast_to(np.asarray(config.color, dtype=np.uint8), (1, 2, 3)),
            thickness=config.thickness,
            visible=False,
        )
        self._drop = (
            scene.add_line_segments(
                f"{name}/drop",
                dummy,
                colors=config.color,
                thickness=config.thickness / 3,
                visible=False,
            )
            if config.drop_line
            else None
        )

    def add(self, t: float, on_surface: FloatArray, hand: FloatArray) -> None:
        """Record the hand at time `t` (s): its 3-D position `hand` (3,) and the point under
        it on the surface `on_surface` (3,), both in the root frame."""
        self._times.append(t)
        self._points.append(np.asarray(on_surface, dtype=np.float64))
        if self._drop is not None:
            self._drop.points = np.stack([hand, on_surface])[None].astype(np.float32)
            self._drop.visible = True

    def show(self, t: float) -> None:
        """Draw the trail as it looks at time `t` (s), no earlier than the last call's."""
        # Time only moves forward, so points that have faded out are gone for good.
        while self._times and self._times[0] < t - self._config.seconds - 1e-9:
            del self._times[0], self._points[0]
        if len(self._times) < 2:
            self._line.visible = False
            return
        pts = np.asarray(self._points)
        age = np.clip((t - np.asarray(self._times)) / self._config.seconds, 0.0, 1.0)
        rgb = (1.0 - age)[:, None] * self._near + age[:, None] * self._far
        colors = np.rint(rgb).astype(np.uint8)
        self._line.points = np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)
        self._line.colors = np.stack([colors[:-1], colors[1:]], axis=1)
        self._line.visible = True
