"""Control primitives of Table I: Manipulate, Grasp Select, Finger Move (ours and the paper's).

API used by the executor (issue #6)::

    from gaitopt.primitives import (HandState, manipulate, GRASP_SELECT, FINGER_MOVE)

    res = manipulate(hand, shape, state, fingers=(i, j), phi_dot=0.5,
                     phi_stop=None, sector_bounds=None)      # -> ManipulateResult
    gs = GRASP_SELECT.get("ours")(hand, shape, mu_deg)         # or "paper"
    choice = gs.select(state, stay, aux, direction)            # -> GraspChoice | GraspFailure
    fm = FINGER_MOVE.get("ours")(hand, shape)                  # or "paper"
    traj = fm.place(state, aux, choice.u, choice.elbow)        # -> Trajectory | MoveFailure
    traj = fm.lift(state, release)                             # -> Trajectory | MoveFailure
"""

from gaitopt.primitives import grasp_select as _grasp_select  # noqa: F401  (registers "ours")
from gaitopt.primitives import lookahead as _lookahead  # noqa: F401  (registers "ours_lookahead")
from gaitopt.primitives import paper as _paper  # noqa: F401  (registers "paper")
from gaitopt.primitives import viable as _viable  # noqa: F401  (registers "ours_viable")
from gaitopt.primitives.finger_move import OursFingerMove
from gaitopt.primitives.grasp_select import OursGraspSelect, UncertaintyModel
from gaitopt.primitives.manipulate import finger_limited, manipulate
from gaitopt.primitives.paper import PaperFingerMove, PaperGraspSelect, paper_stay
from gaitopt.primitives.registry import FINGER_MOVE, GRASP_SELECT
from gaitopt.primitives.state import (
    GraspChoice,
    GraspFailure,
    HandState,
    ManipulateResult,
    MoveFailure,
    Trajectory,
)

__all__ = [
    "FINGER_MOVE",
    "GRASP_SELECT",
    "GraspChoice",
    "GraspFailure",
    "HandState",
    "ManipulateResult",
    "MoveFailure",
    "OursFingerMove",
    "OursGraspSelect",
    "PaperFingerMove",
    "PaperGraspSelect",
    "Trajectory",
    "UncertaintyModel",
    "finger_limited",
    "manipulate",
    "paper_stay",
]
