"""The demonstration viewer: demonstrations recorded as `.viser` animations of the real robot
model, played by the browser client that ships inside viser.

The web layer calls `render_demonstration` once per demonstration (the bytes are the file to
serve), serves `client_index_html()` as a static page, and opens it as
`index.html?playbackPath=<url of the recording>`.
"""

from app.viewer.client import client_index_html
from app.viewer.config import RobotViewerConfig, load_viewer_config, viewer_style
from app.viewer.orientation import screen_up
from app.viewer.recording import Recording, RecordingFormatError, read_recording
from app.viewer.render import recording_duration, render_demonstration

__all__ = [
    "Recording",
    "RecordingFormatError",
    "RobotViewerConfig",
    "client_index_html",
    "load_viewer_config",
    "read_recording",
    "recording_duration",
    "render_demonstration",
    "screen_up",
    "viewer_style",
]
