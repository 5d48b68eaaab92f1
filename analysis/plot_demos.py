"""Draw a planned sequence over the workspace, like the paper's Fig. 2.

    python -m analysis.plot_demos --robot robot_a --condition belief --out belief_a.png [--T 4]

One panel per step: the true reachable region, the belief model's estimate after that step,
the trajectories seen so far (the newest bold) and their targets.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from analysis._cli import add_config_dir_argument, chosen_config_dir, run_cli
from app.core.belief import estimate
from app.core.planning.cache import SequenceCache
from app.core.planning.demonstration import CONDITIONS
from app.core.planning.provenance import resolve_planner_params
from app.core.planning.sequence import belief_model
from app.core.robots.model import load_robot
from app.core.robots.truth import reachability
from app.settings import Settings


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", required=True)
    parser.add_argument("--condition", required=True, choices=CONDITIONS)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--T", type=int, default=4, help="number of trajectories (default 4)")
    parser.add_argument("--seed", type=int, default=0)
    add_config_dir_argument(parser)
    args = parser.parse_args()
    if args.T < 1:
        parser.error("--T must be at least 1")
    robot = load_robot(args.robot, chosen_config_dir(args))
    params = resolve_planner_params([robot]).params(robot.id)
    seq = SequenceCache(Settings().cache_dir).get(robot, args.condition, args.T, args.seed, params)
    truth = reachability(robot).reachable
    beliefs = belief_model(params).trajectory(robot.grid, [d.ee_path for d in seq.demos])
    g = robot.grid
    fig, axes = plt.subplots(
        1, args.T, figsize=(3.2 * args.T, 3.4 * g.shape[0] / g.shape[1] + 0.8), squeeze=False
    )
    for t, ax in enumerate(axes[0]):
        est = estimate(beliefs[t])
        # 0 neither, 1 reachable only (missed), 2 believed only (overestimate), 3 both
        code = truth.astype(int) + 2 * est.astype(int)
        ax.imshow(
            code,
            origin="lower",
            extent=g.extent,
            interpolation="nearest",
            vmin=0,
            vmax=3,
            cmap=ListedColormap(["#f4f4f4", "#cfe8d0", "#f3c6c0", "#7fb3d9"]),
        )
        for k, d in enumerate(seq.demos[: t + 1]):
            newest = k == t
            ax.plot(
                d.ee_path[:, 0],
                d.ee_path[:, 1],
                color="#1f2d3d" if newest else "#6b7785",
                lw=2.0 if newest else 1.0,
            )
            ax.plot(*d.target, marker="*", ms=10 if newest else 6, color="#d35400")
            ax.plot(*d.ee_path[0], marker="o", ms=4, color="#1f2d3d")
        ax.set_title(f"step {t + 1}: IoU {seq.iou[t]:.2f}", fontsize=10)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.legend(
        handles=[
            Patch(color="#7fb3d9", label="believed and reachable"),
            Patch(color="#cfe8d0", label="reachable, not believed"),
            Patch(color="#f3c6c0", label="believed, not reachable"),
        ],
        loc="lower center",
        ncol=3,
        fontsize=8,
        frameon=False,
    )
    fig.suptitle(f"{robot.config.name}, {args.condition} demonstrations (seed {args.seed})")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    plt.close(fig)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    run_cli(main)
