"""Plan T = 1..6 demonstrations per robot and condition; report speed, accuracy and IoU.

    python -m analysis.bench_planner [--quick] [--robots ...] [--json FILE]

belief and static are greedy sequences (the first T of a 6-sequence is the T-sequence), so one
6-sequence per robot gives every T; random is averaged over several seeds. Solve times are
those of the trajectories that were kept. Targets (2-core machine, issue 15): 2-link median
<= 30 ms, PR2 <= 150 ms per trajectory; end-point error <= 1 mm (2-link), <= 5 mm (PR2); no
limit violations; at T = 4, belief's IoU >= 1.2x static's. The machine's load average is
printed before and after, since other work on the cores moves every time.
"""

from __future__ import annotations

import os

# One BLAS thread: the optimiser's many tiny dense steps only lose when OpenBLAS spreads them
# over cores that other work needs (set before numpy loads).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from analysis._cli import add_config_dir_argument, chosen_config_dir, run_cli, write_json
from app.core.planning.demonstration import CONDITIONS, Condition, Demonstration
from app.core.planning.params import PlannerParams
from app.core.planning.provenance import resolve_planner_params
from app.core.planning.sequence import DemonstrationSequence, plan_sequence
from app.core.robots.model import Robot, load_robot, robot_ids

T_MAX = 6


def bench(
    robot: Robot,
    params: PlannerParams,
    condition: Condition,
    random_seeds: int,
    n_candidates: int | None,
    belief: DemonstrationSequence | None = None,
) -> tuple[dict[str, Any], DemonstrationSequence]:
    """One row of the report, and the (last) sequence planned."""
    if n_candidates is not None:
        params = params.model_copy(update={"n_candidates": n_candidates})
    seeds = range(random_seeds) if condition == "random" else range(1)
    demos: list[Demonstration] = []
    ious = []
    t0 = time.perf_counter()
    for seed in seeds:
        seq = plan_sequence(
            robot, condition, T_MAX, seed=seed, params=params, belief_sequence=belief
        )
        demos.extend(seq.demos)
        ious.append(seq.iou)
    wall = time.perf_counter() - t0
    solve_ms = np.array([d.solve_seconds * 1000 for d in demos])
    violations = sum(
        int(((d.q < robot.chain.lower - 1e-9) | (d.q > robot.chain.upper + 1e-9)).any(axis=1).sum())
        for d in demos
    )
    return {
        "robot": robot.id,
        "condition": condition,
        "solve_ms_median": float(np.median(solve_ms)),
        "solve_ms_max": float(solve_ms.max()),
        "endpoint_error_max_m": float(max(d.endpoint_error for d in demos)),
        "plane_error_max_m": float(max(d.max_plane_error for d in demos)),
        "limit_violations": violations,
        "constraints_ok": all(d.constraints_ok for d in demos),
        "iou_by_T": [float(v) for v in np.mean(np.array(ious), axis=0)],
        "n_trajectories": len(demos),
        "sequence_seconds": wall / len(seeds),
    }, seq


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer candidates and random seeds")
    parser.add_argument("--robots", nargs="+", default=None, help="robot ids (default: all)")
    parser.add_argument("--json", type=Path, help="write the rows as a JSON list here")
    add_config_dir_argument(parser)
    args = parser.parse_args()
    folder = chosen_config_dir(args)
    robots = [load_robot(rid, folder) for rid in args.robots or robot_ids(folder)]
    planner = resolve_planner_params(robots)
    rows = []
    header = (
        f"{'robot':<9} {'condition':<9} {'median ms':>10} {'max ms':>9} {'end err mm':>11} "
        f"{'limit viol':>10}  IoU after T = 1..{T_MAX}"
    )
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print(header)
    for robot in robots:
        rid, belief = robot.id, None
        for cond in CONDITIONS:
            seeds, candidates = (3, T_MAX) if args.quick else (10, None)
            row, seq = bench(robot, planner.params(rid), cond, seeds, candidates, belief)
            if cond == "belief":
                belief = seq
            rows.append(row)
            print(
                f"{rid:<9} {cond:<9} {row['solve_ms_median']:>10.1f} {row['solve_ms_max']:>9.1f} "
                f"{row['endpoint_error_max_m'] * 1000:>11.4f} {row['limit_violations']:>10d}  "
                + " ".join(f"{v:.3f}" for v in row["iou_by_T"]),
                flush=True,
            )
    print()
    for rid in (r.id for r in robots):
        by = {r["condition"]: r for r in rows if r["robot"] == rid}
        at4 = {c: by[c]["iou_by_T"][3] for c in CONDITIONS}
        ratio = at4["belief"] / max(at4["static"], 1e-12)
        print(
            f"{rid}: IoU at T = 4, belief / static = {ratio:.2f} (target >= 1.2), "
            f"belief / random = {at4['belief'] / max(at4['random'], 1e-12):.2f}"
        )
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    if args.json:
        write_json(args.json, rows)
    return 0


if __name__ == "__main__":
    run_cli(main)
