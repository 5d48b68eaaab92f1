"""Write the study's results offline: the dashboard's figures and statistics, from its code.

python -m analysis.report --db DATABASE_URL [--study ID] --out DIR [--include-pilots]
                          [--include-excluded] [--include-rule-excluded]
                          [--prediction SIMULATION_DIR]

Reads the database only (never changes it) and writes to DIR:
  results.png / .svg           every measure by condition, per robot and all robots (mean ± SE, n)
  iou_vs_reward.png / .svg     estimate IoU against team reward, with Pearson r
  drawings_<robot>.png / .svg  the share of participants marking each cell or point reachable
  statistics.csv               one row per reported number (docs/exports.md)
  statistics.md                the same as tables to read (with the IoU after each demonstration
                               when a condition estimates between demonstrations)
when a condition estimates between demonstrations (adaptive; a pre-study's trials), also:
  iou_curve.png / .svg         the IoU after each demonstration per robot x condition (mean ± SE,
                               n); with --prediction, the simulation's at every k, dashed
  iou_curve.csv                one row per robot x condition x k (docs/exports.md)
when a robot is adaptive, also:
  adaptive_plans_by_robot.csv  per robot: plans ready / fallback / failed, planning seconds and
                               latency p50 / p95 (every participant of the pools shown;
                               docs/exports.md)
with `--prediction SIMULATION_DIR` (an `analysis.simulate --out` folder), also:
  prediction.png / .svg        predicted vs observed IoU and reward per robot x condition (n)
  prediction.csv               one row per robot x condition x measure, both sides' mean/SE/n
  prediction.md                the same as tables, and whether the prediction planned with the
                               planner file the participants' demonstrations were planned with

`--study` takes a study's row id or its config id (default: the study started most recently).
Like the dashboard, the results count completed live participants whom neither an experimenter
nor the study's exclusion rules (`[exclusion]`) exclude.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sqlalchemy.orm import Session

from analysis._cli import (
    add_config_dir_argument,
    add_inclusion_arguments,
    chosen_config_dir,
    inclusion_from,
    run_cli,
)
from app.core.robots.robot_file import DEFAULT_CONFIG_DIR
from app.results.access import open_results_database
from app.results.compute import compute_heatmaps, compute_results
from app.results.curves import compute_curves
from app.results.design import robot_maps
from app.results.figures import curve_figure, figure_bytes, heatmap_figure, result_figures
from app.results.plans import compute_plans
from app.results.prediction import (
    compare,
    comparison_csv,
    comparison_figure,
    comparison_markdown,
    load_prediction,
    predicted_curves,
)
from app.results.records import Inclusion, find_study, load_study
from app.results.tables import (
    curve_csv,
    curve_markdown,
    plan_csv,
    plan_markdown,
    statistics_csv,
    statistics_markdown,
)


def write_report(
    url: str,
    out: Path,
    *,
    study: str | None = None,
    inclusion: Inclusion | None = None,
    config_dir: Path = DEFAULT_CONFIG_DIR,
    prediction: Path | None = None,
) -> list[Path]:
    """Write every figure and table of one study to `out`; returns the files written.

    Raises:
        DatabaseError: the database is missing or not migrated.
        StudyNotFoundError: no such study.
        ConfigError: `prediction` is not a simulation output folder covering the study's T.
    """
    inclusion = inclusion or Inclusion()
    predicted = load_prediction(prediction) if prediction is not None else None
    engine = open_results_database(url)
    try:
        with Session(engine) as s, s.begin():
            row = find_study(s, study)
            data = load_study(s, row.id, config_dir=config_dir)
    finally:
        engine.dispose()
    maps = robot_maps(data.design, config_dir)
    results = compute_results(data, inclusion, {k: m.name for k, m in maps.items()})
    figures = dict(result_figures(results))
    heat = compute_heatmaps(data, inclusion, maps)
    for rid, rmap in maps.items():
        mine = [h for h in heat if h.robot_id == rid]
        figures[f"drawings_{rid}"] = heatmap_figure(mine, rmap, data.design.conditions)
    curves = compute_curves(data, inclusion, {k: m.name for k, m in maps.items()})
    markdown = statistics_markdown(results)
    texts = [("statistics.csv", statistics_csv(results))]
    if any(c.collects for c in curves.curves):
        expected = predicted_curves(predicted, data.design.demonstrations) if predicted else None
        figures["iou_curve"] = curve_figure(curves, expected, predicted.users if predicted else 0)
        texts.append(("iou_curve.csv", curve_csv(curves)))
        markdown += "\n" + "\n".join(curve_markdown(curves)) + "\n"
    plans = compute_plans(data, inclusion, {k: m.name for k, m in maps.items()})
    if plans.robots:
        texts.append(("adaptive_plans_by_robot.csv", plan_csv(plans)))
        markdown += "\n" + "\n".join(plan_markdown(plans)) + "\n"
    texts.append(("statistics.md", markdown))
    if predicted is not None:
        comparison = compare(predicted, results, data, inclusion)
        figures["prediction"] = comparison_figure(comparison, results.conditions)
        texts += [
            ("prediction.csv", comparison_csv(comparison)),
            ("prediction.md", comparison_markdown(comparison)),
        ]
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for stem, fig in figures.items():
        for fmt in ("png", "svg"):
            path = out / f"{stem}.{fmt}"
            path.write_bytes(figure_bytes(fig, fmt))
            written.append(path)
    for name, text in texts:
        path = out / name
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written


def main() -> int:
    parser = argparse.ArgumentParser(
        prog="python -m analysis.report", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--db", required=True, help="database URL, e.g. sqlite:///calibrate.db")
    parser.add_argument("--study", help="study row id or config id (default: the newest)")
    parser.add_argument("--out", required=True, type=Path, help="folder to write to")
    add_inclusion_arguments(parser, "count")
    add_config_dir_argument(parser)
    parser.add_argument(
        "--prediction",
        type=Path,
        help="an analysis.simulate output folder to compare with what participants did",
    )
    args = parser.parse_args()
    inclusion = inclusion_from(args)
    written = write_report(
        args.db,
        args.out,
        study=args.study,
        inclusion=inclusion,
        config_dir=chosen_config_dir(args),
        prediction=args.prediction,
    )
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    run_cli(main)
