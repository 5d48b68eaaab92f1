"""Choose each robot's game table for the study's second hypothesis, and write a study file.

    python -m analysis.choose_tables --study study_config/study.toml --out chosen.toml
        [--users 30] [--seed 0] [--burn-in N] [--min-distance-cells 3] [--jobs N]
        [--cache-dir DIR] [--json FILE]

For every robot of the study it simulates the study's own demonstrations (its T, its
conditions other than adaptive, its planner parameters, through the planner cache the server
uses) watched by `--users` simulated people per condition, and then picks the table of the
study's number of objects (exactly half reachable; each on the table, in the demonstrations'
camera, not covered by the robot at rest; all `--min-distance-cells` grid cells apart) on
which the belief condition's predicted team reward most exceeds every other condition's
(`app.core.game.tables`). The game stays winnable: a team that knows the robot's reach scores
its best, and the belief condition's team is predicted to score more than nothing.

The new study file is the old one with each robot's `collaboration.objects` replaced (comments
and everything else kept); it is loaded and checked as the server would before it is written.
The report gives, per robot, the study's current table and the chosen one: predicted reward per
condition (mean and sd across simulated people of their expected reward, without the game's own
chance, which a participant's single game adds), the gaps, and a standardised gap (Cohen's d),
all predicted for a fresh draw of simulated people: on the people a table was chosen on, its gap
is biased upwards by the choice (the JSON has that figure too). `--figure FILE` draws each
robot's map: where belief's people and the others disagree, the cells an object may stand on,
and the current and the chosen objects.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

from analysis._cli import add_config_dir_argument, config_dir_of_study, run_cli
from analysis.simulate import (
    STUDY_SEED,
    Settings,
    _rng,
    distances_by_condition,
    human_params,
    plan_all,
    run_params,
    study_layouts,
    unary_after,
)
from app.core.errors import ConfigError
from app.core.game.params import GameParams
from app.core.game.tables import TableChoiceError, TablePrediction, choose_table, predict
from app.core.planning.provenance import resolve_planner_params, resolve_study_path
from app.core.recordings.visibility import TableView
from app.core.robots.model import Robot, load_robot
from app.core.robots.truth import reachability
from app.core.simulated_human.estimate import DEFAULT_BURN_IN, SimulatedHuman
from app.preparation.prepare import checked_view
from app.settings import Settings as AppSettings
from app.study.study_file import StudyConfig, load_study_config

FAVOURED = "belief"


def eligible_cells(robot: Robot, view: TableView) -> np.ndarray:
    """Cells an object may stand on (rows, cols): on the table, in view, not covered by the
    robot at rest (an object is about a cell across)."""
    xy = robot.grid.centres().reshape(-1, 2)
    ok = view.on_table(xy) & view.in_view(xy) & ~view.hidden(xy, radius=robot.grid.cell_size / 2)
    return ok.reshape(robot.grid.shape)


def simulated_estimates(
    robots: list[Robot], config: StudyConfig, args: argparse.Namespace
) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, dict[str, np.ndarray]]]:
    """Per robot and condition, each simulated person's estimate after the study's T: of the
    people the tables are chosen on, and of as many others (a fresh draw) who check them."""
    conditions = tuple(c for c in config.design.conditions if c != "adaptive")
    if FAVOURED not in conditions or len(conditions) < 2:
        raise ConfigError(
            f"{config.source_path}: field 'design.conditions': choosing tables needs belief and "
            "at least one other condition"
        )
    named = config.design.planner_params
    planner_file = resolve_study_path(named, config.source_path) if named else None
    T = config.design.demonstrations
    settings = Settings(
        robots=tuple(r.id for r in robots),
        max_t=T,
        users=args.users,
        games=1,
        burn_in=args.burn_in,
        seed=args.seed,
        quick=False,
        jobs=args.jobs,
        cache_dir=args.cache_dir or AppSettings().cache_dir,
        planner_params=planner_file,
        conditions=conditions,
        config_dir=config_dir_of_study(args, config.source_path),
    )
    setting = f"{config.source_path}: field 'design.planner_params'"
    params = run_params(resolve_planner_params(robots, planner_file, setting=setting), None)
    with tqdm(total=0, desc="planning", unit="sequence", disable=args.quiet) as progress:
        results = plan_all(settings, params, progress)
    chosen_on: dict[str, dict[str, np.ndarray]] = {}
    held_out: dict[str, dict[str, np.ndarray]] = {}
    for ri, robot in enumerate(robots):
        human = SimulatedHuman(robot.grid, human_params(robot, settings))
        distances = distances_by_condition(robot, results, [], conditions)
        for out, purpose in ((chosen_on, 31), (held_out, 32)):
            out[robot.id] = {}
            for ci, condition in enumerate(conditions):
                unary = unary_after(human, distances[condition], T)
                out[robot.id][condition] = human.estimates(
                    unary,
                    rng=_rng(args.seed, ri, ci, T, purpose),
                    n_users=args.users if unary.ndim == 2 else None,
                    burn_in=args.burn_in,
                )
    return chosen_on, held_out


def draw(
    path: Path,
    panels: list[tuple[Robot, np.ndarray, dict[str, np.ndarray], TablePrediction, np.ndarray]],
) -> None:
    """Each robot's map: belief's believed-reachable rate minus the others' (the colour, where
    an object may stand), the true reach's edge, the current (hollow) and chosen objects."""
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.8), squeeze=False)
    for ax, (robot, eligible, estimates, best, current) in zip(axes[0], panels, strict=True):
        rate = {c: e.mean(axis=0) for c, e in estimates.items()}
        others = np.max([r for c, r in rate.items() if c != FAVOURED], axis=0)
        lead = np.where(eligible, rate[FAVOURED] - others, np.nan)
        x0, x1, y0, y1 = robot.grid.extent
        im = ax.imshow(
            lead, origin="lower", extent=(x0, x1, y0, y1), cmap="coolwarm", vmin=-1, vmax=1
        )
        truth = reachability(robot).reachable
        ax.contour(
            robot.grid.centres()[..., 0],
            robot.grid.centres()[..., 1],
            truth,
            [0.5],
            colors="k",
            linewidths=1,
        )
        centres = robot.grid.centres().reshape(-1, 2)
        flat = truth.ravel()
        for cells, style in ((current, dict(facecolors="none")), (np.array(best.cells), {})):
            for reach, marker in ((True, "o"), (False, "s")):
                pick = cells[flat[cells] == reach]
                ax.scatter(
                    centres[pick, 0],
                    centres[pick, 1],
                    marker=marker,
                    s=70,
                    edgecolors="k",
                    c="gold" if not style else None,
                    **style,
                )
        ax.set_title(f"{robot.config.name}: gap vs others {best.objective:+.2f}")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    fig.colorbar(
        im,
        ax=axes[0].tolist(),
        shrink=0.8,
        label="believed reachable: belief minus the others (eligible cells)",
    )
    fig.suptitle("Game tables: chosen (filled) and current (hollow); circle reachable, square not")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _record(robot: Robot, p: TablePrediction) -> dict[str, Any]:
    rows, cols = np.unravel_index(np.array(p.cells), robot.grid.shape)
    centres = robot.grid.centres()
    truth = reachability(robot).reachable
    d = {}
    for other, gap in p.gaps.items():
        pooled = np.sqrt((p.reward_sd[FAVOURED] ** 2 + p.reward_sd[other] ** 2) / 2)
        # None where the simulated people hardly differ: no spread to standardise by
        d[other] = float(gap / pooled) if pooled > 1e-6 else None
    return {
        "objects": [
            {
                "x": round(float(centres[r, c, 0]), 4),
                "y": round(float(centres[r, c, 1]), 4),
                "reachable": bool(truth[r, c]),
            }
            for r, c in zip(rows, cols, strict=True)
        ],
        "reward": p.reward,
        "reward_sd": p.reward_sd,
        "gaps": p.gaps,
        "cohens_d": d,
        "best_possible": p.best,
    }


def _array_end(text: str, start: int) -> int:
    """The index just past the `]` that closes the array whose `[` is at `start` (comments
    skipped; a study file's object arrays hold only numbers and inline tables)."""
    depth, i = 0, start
    while i < len(text):
        ch = text[i]
        if ch == "#":
            i = text.find("\n", i)
            if i < 0:
                break
            continue
        if ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
            if depth == 0:
                return i + 1
        i += 1
    raise ConfigError("a collaboration `objects` array is not closed")


def replace_tables(text: str, tables: dict[int, list[dict[str, Any]]]) -> str:
    """The study file's text with robot k's collaboration `objects` array replaced by
    `tables[k]` (keys: the indices of the robots that have a table, in order); an array
    written on one line is replaced by one line, else by one object per line."""
    found = [m for m in re.finditer(r"(?m)(?<![\w.\"'])objects[ \t]*=[ \t]*\[", text)]
    found = [m for m in found if "#" not in text[text.rfind("\n", 0, m.start()) + 1 : m.start()]]
    if len(found) != len(tables):
        raise ConfigError(
            f"the study file has {len(found)} `objects = [...]` arrays for {len(tables)} robots "
            "with a collaboration table; write each robot's table once, as the default study does"
        )
    out, last = [], 0
    for m, objects in zip(found, tables.values(), strict=True):
        end = _array_end(text, m.end() - 1)
        one_line = "\n" not in text[m.start() : end]
        items = []
        for o in objects:
            item = f"{{ x = {o['x']:.4f}, y = {o['y']:.4f} }}"
            note = "reachable" if o["reachable"] else "not reachable"
            items.append(item if one_line else f"  {item},   # {note}")
        body = "[" + ", ".join(items) + "]" if one_line else "[\n" + "\n".join(items) + "\n]"
        out += [text[last : m.start()], "objects = " + body]
        last = end
    out.append(text[last:])
    return "".join(out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=Path, required=True, help="the study file to start from")
    parser.add_argument("--out", type=Path, required=True, help="the study file to write")
    parser.add_argument("--users", type=int, default=30, help="simulated people per condition")
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulated estimates")
    parser.add_argument(
        "--burn-in", type=int, default=DEFAULT_BURN_IN, help="Gibbs sweeps per estimate"
    )
    parser.add_argument(
        "--min-distance-cells",
        type=float,
        default=3.0,
        help="smallest distance between two objects, in grid cells (default 3)",
    )
    parser.add_argument("--jobs", type=int, default=1, help="processes that plan in parallel")
    parser.add_argument("--cache-dir", type=Path, help="planned-sequence cache")
    parser.add_argument("--json", type=Path, help="also write the report as JSON here")
    parser.add_argument("--figure", type=Path, help="draw the robots' tables into this PNG")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_config_dir_argument(parser)
    args = parser.parse_args()
    if args.users < 2:
        raise ConfigError("--users must be at least 2")
    if args.min_distance_cells < 0:
        raise ConfigError("--min-distance-cells must be >= 0")
    if args.out.resolve() == args.study.resolve():
        raise ConfigError("--out must not be the --study file itself: write a new file")
    config = load_study_config(args.study)
    config_dir = config_dir_of_study(args, args.study)
    robots = [load_robot(r.id, config_dir) for r in config.robots]
    # refused as the server refuses it; each view (its meshes) loaded once
    views = {r.id: checked_view(r) for r in robots}
    with_table = [k for k, r in enumerate(config.robots) if r.collaboration is not None]
    if not with_table:
        raise ConfigError(f"{args.study}: no robot has a collaboration table to choose")
    n_objects = {len(config.robots[k].collaboration.objects) for k in with_table}  # type: ignore[union-attr]
    estimates, held_out = simulated_estimates([robots[k] for k in with_table], config, args)
    current = study_layouts([robots[k] for k in with_table], args.study)
    report: dict[str, Any] = {"study": str(args.study), "out": str(args.out), "robots": {}}
    chosen: dict[int, list[dict[str, Any]]] = {}
    panels = []
    for k in with_table:
        robot = robots[k]
        n = len(config.robots[k].collaboration.objects)  # type: ignore[union-attr]
        game = GameParams(n_objects=n)
        truth = reachability(robot).reachable
        eligible = eligible_cells(robot, views[robot.id])
        try:
            best = choose_table(
                truth,
                estimates[robot.id],
                eligible,
                robot.grid.centres(),
                game,
                min_distance=args.min_distance_cells * robot.grid.cell_size,
                favoured=FAVOURED,
            )
        except TableChoiceError as exc:
            raise ConfigError(f"robots.{k} ({robot.id}): {exc}") from exc
        if best.best <= 0 or best.reward[FAVOURED] <= 0:
            raise ConfigError(
                f"robots.{k} ({robot.id}): no winnable table (best possible {best.best:.2f}, "
                f"belief predicted {best.reward[FAVOURED]:.2f}); check the game's parameters"
            )
        fresh = held_out[robot.id]
        report["robots"][robot.id] = {
            "current": _record(robot, predict(current[robot.id], truth, fresh, game, FAVOURED)),
            "chosen": _record(robot, predict(best.cells, truth, fresh, game, FAVOURED)),
            "chosen_on_its_own_people": _record(robot, best),
        }
        chosen[k] = report["robots"][robot.id]["chosen"]["objects"]
        panels.append((robot, eligible, estimates[robot.id], best, current[robot.id]))
    report["n_objects"] = sorted(n_objects)
    report["settings"] = {
        "users": args.users,
        "seed": args.seed,
        "burn_in": args.burn_in,
        "min_distance_cells": args.min_distance_cells,
        "T": config.design.demonstrations,
        "planner_seed": STUDY_SEED,
    }
    text = replace_tables(args.study.read_text(), chosen)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp")
    tmp.write_text(text)
    try:
        check = load_study_config(tmp)
        # every table on its robot's grid, half of it reachable, as the server checks
        study_layouts([robots[k] for k in with_table], tmp)
    except ConfigError:
        tmp.unlink()
        raise
    if check.model_dump(exclude={"source_path", "robots"}) != config.model_dump(
        exclude={"source_path", "robots"}
    ):
        tmp.unlink()
        raise ConfigError("writing the tables changed more of the study than its tables")
    tmp.replace(args.out)
    for rid, r in report["robots"].items():
        print(rid)
        for which in ("current", "chosen"):
            rec = r[which]
            rewards = "  ".join(
                f"{c} {v:+.3f} (sd {rec['reward_sd'][c]:.2f})" for c, v in rec["reward"].items()
            )
            gaps = "  ".join(f"vs {c} {g:+.3f}" for c, g in rec["gaps"].items())
            print(f"  {which:8s} {rewards}   gap {gaps}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))
    if args.figure:
        draw(args.figure, panels)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    run_cli(main)
