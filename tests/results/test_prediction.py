"""The prediction report's consistency checks: nothing observed is not a match."""

from __future__ import annotations

from app.results.prediction import Comparison, LayoutCheck, PlannerCheck, comparison_markdown

TABLE = ((1, 2), (3, 4))


def _comparison(planner: PlannerCheck, layout: LayoutCheck) -> Comparison:
    return Comparison(T=4, users=10, folder="sim", rows=(), planner=(planner,), layouts=(layout,))


def test_no_participant_yet_is_neither_a_match_nor_a_mismatch() -> None:
    planner = PlannerCheck("robot_a", predicted="ab" * 32, file="fit.json", observed=())
    layout = LayoutCheck("robot_a", source="study", predicted=TABLE, file="s.toml", observed=())
    assert not planner.matches and not layout.matches
    rows = [line for line in comparison_markdown(_comparison(planner, layout)).splitlines()]
    robot_rows = [r for r in rows if r.startswith("| robot_a |")]
    assert len(robot_rows) == 2
    assert all(r.endswith("| none yet | - |") for r in robot_rows)


def test_same_and_different_tables_and_planner_files() -> None:
    same = LayoutCheck("robot_a", source="study", predicted=TABLE, file="s.toml", observed=(TABLE,))
    other = LayoutCheck("robot_a", "study", TABLE, "s.toml", observed=(TABLE, ((0, 0), (1, 1))))
    assert same.matches and not other.matches
    sha = "ab" * 32
    assert PlannerCheck("robot_a", sha, "fit.json", observed=(sha,)).matches
    assert not PlannerCheck("robot_a", sha, "fit.json", observed=(sha, None)).matches
