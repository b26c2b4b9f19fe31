"""SE(2) transforms and the planar adjoint, checked against matrix identities."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gaitopt.core import se2
from gaitopt.errors import InputError

coord = st.floats(-1.0, 1.0)
angle = st.floats(-4.0, 4.0)


@given(coord, coord, angle, coord, coord, st.floats(-3, 3))
def test_adjoint_is_conjugation(x, y, th, vx, vy, w):
    G = se2.g(x, y, th)
    xi = np.array([vx, vy, w])
    np.testing.assert_allclose(se2.hat(se2.Ad(G) @ xi), G @ se2.hat(xi) @ se2.g_inv(G), atol=1e-12)


@given(coord, coord, angle, coord, coord, angle)
def test_inverse_composition_and_adjoint_homomorphism(x1, y1, t1, x2, y2, t2):
    A, B = se2.g(x1, y1, t1), se2.g(x2, y2, t2)
    np.testing.assert_allclose(se2.g_inv(A) @ A, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(se2.Ad(A @ B), se2.Ad(A) @ se2.Ad(B), atol=1e-12)
    np.testing.assert_allclose(se2.Ad_inv(A), np.linalg.inv(se2.Ad(A)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.inv(A), se2.g_inv(A), atol=1e-12)


def test_transform_point_and_pose_roundtrip():
    G = se2.g(1.0, 2.0, np.pi / 2)
    np.testing.assert_allclose(se2.transform(G, [1.0, 0.0]), [1.0, 3.0], atol=1e-15)
    pts = se2.transform(G, [[1.0, 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(pts, [[1, 3], [0, 2]], atol=1e-15)
    np.testing.assert_allclose(se2.transform_vector(G, [1.0, 0.0]), [0.0, 1.0], atol=1e-15)
    assert se2.pose_of(G) == pytest.approx((1.0, 2.0, np.pi / 2))
    np.testing.assert_allclose(se2.vee(se2.hat([1, 2, 3])), [1, 2, 3])


def test_wrench_transform_preserves_power():
    # F_b = Ad(g_ab)^T F_a keeps the pairing <F, V> frame-independent
    rng = np.random.default_rng(3)
    G = se2.g(0.3, -0.1, 1.1)
    Vb, Fa = rng.normal(size=3), rng.normal(size=3)
    Va = se2.Ad(G) @ Vb
    Fb = se2.Ad(G).T @ Fa
    assert Fa @ Va == pytest.approx(Fb @ Vb)


def test_non_finite_pose_is_input_error():
    with pytest.raises(InputError, match="theta"):
        se2.g(0.0, 0.0, float("nan"))


def test_core_imports_no_simulator_plotting_solver_or_cli():
    """House rule: the math layer never pulls in pybullet, matplotlib, cvxpy, casadi or the CLI
    (checked in a fresh interpreter, so other tests' imports do not hide a violation)."""
    import subprocess
    import sys

    code = (
        "import sys, gaitopt.core.se2, gaitopt.core.shapes, gaitopt.core.hand, "
        "gaitopt.core.grasp, gaitopt.core.fc, gaitopt.core.database, gaitopt.core.feasible\n"
        "bad = [m for m in ('pybullet', 'matplotlib', 'cvxpy', 'casadi', 'gaitopt.cli', "
        "'gaitopt.commands') if m in sys.modules]\n"
        "print(','.join(bad))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""
