"""Draw (or print as JSON) a robot's grid, true reachable cells, query points and neutral pose.

python -m analysis.workspace --robot robot_a --out robot_a.png
python -m analysis.workspace --robot pr2 --json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap

from analysis._cli import add_config_dir_argument, chosen_config_dir, run_cli
from app.core.robots.model import Robot, load_robot
from app.core.robots.truth import query_points, reachability


def workspace_summary(robot: Robot) -> dict[str, Any]:
    """The JSON object of `--json`."""
    truth = reachability(robot)
    g = robot.grid
    return {
        "robot": robot.id,
        "cell_size": g.cell_size,
        "origin": list(g.origin),
        "shape": list(g.shape),
        "reachable": truth.reachable.astype(int).tolist(),
        "n_reachable": truth.n_reachable,
        "query_points": [
            {"id": p.id, "x": p.x, "y": p.y, "reachable": p.reachable} for p in query_points(robot)
        ],
    }


def draw_arm(ax: Axes, robot: Robot, q: np.ndarray, **style: Any) -> None:
    """The moving chain at `q` projected on the study plane: joints as dots, links as lines."""
    joints, ee = robot.chain.joint_frames(q[None])
    pts = np.concatenate([joints[0, :, :3, 3], ee[:, :3, 3]])
    xy = robot.to_plane(pts)[:, :2]
    ax.plot(xy[:, 0], xy[:, 1], "-o", lw=style.pop("lw", 3), ms=5, **style)


def draw_workspace(ax: Axes, robot: Robot, *, show_points: bool = True) -> None:
    """Grid, reachable cells, query points and the arm at its neutral pose."""
    truth = reachability(robot)
    g = robot.grid
    ax.imshow(
        truth.reachable.astype(float),
        origin="lower",
        extent=g.extent,
        cmap=ListedColormap(["#f4f4f4", "#9fd4a3"]),
        vmin=0,
        vmax=1,
        interpolation="nearest",
    )
    x0, x1, y0, y1 = g.extent
    step = max(1, round(min(g.shape) / 12))
    for c in range(0, g.shape[1] + 1, step):
        ax.axvline(x0 + c * g.cell_size, color="#d0d0d0", lw=0.4, zorder=0.5)
    for r in range(0, g.shape[0] + 1, step):
        ax.axhline(y0 + r * g.cell_size, color="#d0d0d0", lw=0.4, zorder=0.5)
    if show_points:
        pts = query_points(robot)
        for reach, marker, colour, label in [
            (True, "o", "#1b7f2a", "query point, reachable"),
            (False, "x", "#c0392b", "query point, unreachable"),
        ]:
            sel = [p for p in pts if p.reachable == reach]
            ax.scatter(
                [p.x for p in sel],
                [p.y for p in sel],
                marker=marker,
                c=colour,
                s=36,
                label=label,
                zorder=3,
            )
    draw_arm(ax, robot, robot.neutral, color="#2c3e50", label="neutral pose", zorder=4)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x on the study plane (m)")
    ax.set_ylabel("y on the study plane (m)")


def write_picture(robot: Robot, out: Path) -> None:
    """The workspace picture of `robot` as a PNG file `out`."""
    rows, cols = robot.grid.shape
    fig, ax = plt.subplots(figsize=(7, float(np.clip(7 * rows / cols, 3.5, 11))))
    draw_workspace(ax, robot)
    truth = reachability(robot)
    ax.set_title(
        f"{robot.config.name}: {truth.n_reachable} of {robot.grid.n_cells} cells "
        f"reachable ({robot.grid.cell_size * 100:g} cm cells)"
    )
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3, fontsize=8)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", required=True, help="robot id, e.g. robot_a, robot_b, pr2")
    parser.add_argument("--out", type=Path, help="PNG file to write")
    parser.add_argument("--json", action="store_true", help="print the map as one JSON object")
    add_config_dir_argument(parser)
    args = parser.parse_args()
    if not args.json and args.out is None:
        parser.error("give --out FILE.png or --json")
    robot = load_robot(args.robot, chosen_config_dir(args))
    if args.json:
        print(json.dumps(workspace_summary(robot)))
    if args.out is not None:
        write_picture(robot, args.out)
        if not args.json:
            print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    run_cli(main)
