"""Which table points the participant sees: the robot at rest covers the cells under its arm."""

from __future__ import annotations

import itertools

import numpy as np

from app.core.recordings.visibility import TableView
from app.core.robots.model import load_robot
from app.core.robots.outline import arm_outline


def _distance_to_arm(points: np.ndarray, joints: np.ndarray) -> np.ndarray:
    a, b = joints[:-1], joints[1:]
    ab = b - a
    t = np.clip(((points[:, None] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0, 1)
    nearest = a + t[..., None] * ab
    out: np.ndarray = np.linalg.norm(points[:, None] - nearest, axis=-1).min(axis=1)
    return out


def test_the_arm_at_rest_hides_the_cells_under_it_and_no_others() -> None:
    robot = load_robot("robot_a")
    view = TableView.of(robot)
    joints = np.array(arm_outline(robot))
    cells = robot.grid.centres().reshape(-1, 2)
    hidden = view.hidden(cells)
    # The links cover cells along the whole arm (seen a little from the side, the covered
    # cells lie beside the links' outline from above), and nothing far from it.
    near = _distance_to_arm(cells, joints)
    assert hidden.sum() >= 20
    assert near[hidden].max() < 0.03
    for a, b in itertools.pairwise(joints):
        mid = (a + b) / 2
        assert np.linalg.norm(cells[hidden] - mid, axis=1).min() < 0.02
    # Every cell of the grid is on the table and in the camera's view; far points are not.
    assert view.on_table(cells).all() and view.in_view(cells).all()
    assert not view.on_table(np.array([[5.0, 5.0]])).any()
    assert not view.in_view(np.array([[50.0, 50.0]])).any()
    # An object's size: more cells are partly covered than wholly.
    assert view.hidden(cells, radius=0.01).sum() > hidden.sum()
