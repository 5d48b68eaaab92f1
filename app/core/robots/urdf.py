"""Loading URDF files with yourdfpy, resolving `package://NAME/...` in installed packages.

The PR2 and UR descriptions ship inside the PyPI package `example-robot-data`, installed under
`site-packages/cmeel.prefix/share/`. Nothing is downloaded at run time.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

from app.core.errors import ConfigError

if TYPE_CHECKING:
    import yourdfpy

PACKAGE_PREFIX = "package://"


@cache
def example_robot_data_share() -> Path:
    """The installed `share/` folder that holds `example-robot-data/robots/...`."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise ConfigError(
            "the PR2 model needs the Python package 'example-robot-data' (pip install "
            "example-robot-data)"
        ) from exc
    share = Path(str(dist.locate_file("cmeel.prefix/share")))
    if not (share / "example-robot-data").is_dir():
        raise ConfigError(f"example-robot-data is installed but {share} holds no robots")
    return share


def package_share(name: str) -> Path:
    """The folder a `package://NAME/...` URI points into, from the installed Python packages.

    ROS packages shipped on PyPI through cmeel (example-robot-data, ...) install their files
    under `site-packages/cmeel.prefix/share/NAME`; a plain Python package `NAME` (dashes read
    as underscores) is its own folder.
    """
    if name == "example-robot-data":
        return example_robot_data_share() / name
    for dist_name in dict.fromkeys([name, name.replace("_", "-"), name.replace("-", "_")]):
        try:
            dist = importlib.metadata.distribution(dist_name)
        except importlib.metadata.PackageNotFoundError:
            continue
        share = Path(str(dist.locate_file(f"cmeel.prefix/share/{name}")))
        if share.is_dir():
            return share
        plain = Path(str(dist.locate_file(name.replace("-", "_"))))
        if plain.is_dir():
            return plain
    raise ConfigError(
        f"cannot resolve 'package://{name}/': no installed Python package '{name}' holds a "
        f"folder '{name}' (looked in its cmeel.prefix/share/ and its own folder)"
    )


def resolve_uri(uri: str, relative_to: Path) -> Path:
    """A file path for a `package://NAME/...` URI or a path relative to `relative_to`."""
    if uri.startswith(PACKAGE_PREFIX):
        name, _, rest = uri[len(PACKAGE_PREFIX) :].partition("/")
        if not name or not rest:
            raise ConfigError(f"cannot resolve '{uri}': write package://NAME/path/inside")
        return package_share(name) / rest
    path = Path(uri)
    return path if path.is_absolute() else (relative_to / path)


def _filename_handler(urdf_dir: Path) -> Callable[[str], str]:
    def handle(fname: str) -> str:
        return str(resolve_uri(fname, urdf_dir))

    return handle


def load_urdf(path: Path, *, load_meshes: bool = False) -> yourdfpy.URDF:
    """Load a URDF; meshes are loaded only when asked (the viewer needs them, FK does not)."""
    if not path.is_file():
        raise ConfigError(f"URDF file not found: {path}")
    # Imported on use: yourdfpy brings trimesh, scipy and networkx (docs/benchmarks.md), which
    # a process that loads no robot (a command-line tool's error, the report process) skips.
    import yourdfpy

    try:
        return yourdfpy.URDF.load(
            str(path),
            filename_handler=_filename_handler(path.parent),
            load_meshes=load_meshes,
            build_scene_graph=True,
        )
    except Exception as exc:  # yourdfpy raises bare ValueErrors and XML errors alike
        raise ConfigError(f"cannot load URDF {path}: {exc}") from exc
