"""HandState and result types: validation at the boundary, immutability."""

import numpy as np
import pytest

from gaitopt.errors import InputError, UnknownNameError
from gaitopt.primitives import FINGER_MOVE, GRASP_SELECT, GraspFailure, HandState, MoveFailure


def test_handstate_validates_and_freezes():
    st = HandState(np.zeros((3, 2)), np.array([1, 1, 0]), (0.0, 0.0, 0.3),
                   np.array([0.1, 2.0, np.nan]))
    assert st.M == 3 and st.phi == 0.3 and st.p.dtype == bool
    with pytest.raises(ValueError):
        st.theta[0, 0] = 1.0  # read-only
    with pytest.raises(InputError, match="theta"):
        HandState(np.zeros((3, 3)), np.array([1, 1, 0]), (0, 0, 0))
    with pytest.raises(InputError, match="p="):
        HandState(np.zeros((3, 2)), np.array([1, 1]), (0, 0, 0))
    with pytest.raises(InputError, match="pose"):
        HandState(np.zeros((3, 2)), np.array([1, 1, 0]), (0, 0, np.nan))
    with pytest.raises(InputError, match="u="):
        HandState(np.zeros((3, 2)), np.array([1, 1, 0]), (0, 0, 0), np.array([0.1, np.nan, 0.0]))
    with pytest.raises(InputError, match="p="):
        HandState(np.zeros((3, 2)), np.array([2, 1, 0]), (0, 0, 0))


def test_registries_pick_by_name_and_list_valid_names():
    assert GRASP_SELECT.names() == ["ours", "ours_lookahead", "ours_myopic", "ours_viable",
                                    "paper"]
    assert FINGER_MOVE.names() == ["ours", "paper"]
    with pytest.raises(UnknownNameError,
                       match="valid: ours, ours_lookahead, ours_myopic, ours_viable, paper"):
        GRASP_SELECT.get("best")
    with pytest.raises(UnknownNameError, match="finger move"):
        FINGER_MOVE.get("rrt")


def test_failures_are_falsy():
    assert not GraspFailure("none_reachable", "x")
    assert not MoveFailure("collides", "x")
