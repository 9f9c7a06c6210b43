"""Eqs. (1) and (2): closed form against Pinocchio, round trips, Jacobian, bad input."""

import numpy as np
import pytest

from ppm_pin import forward_kinematics, in_workspace, inverse_kinematics, jacobian
from ppm_pin.errors import (
    ActuatorRangeError,
    AssemblyError,
    InputShapeError,
    NonFiniteInputError,
    UnreachablePointError,
)
from ppm_pin.paper.experiment import PAPER_EXPERIMENT

from .states import box_corners_and_centre, box_states

ROUND_TRIP_ATOL = 1e-12  # [m]
PINOCCHIO_ATOL = 1e-12  # [m]
PAPER_POINT_ATOL = 1e-6  # [m]: the paper prints G to 1 um


def test_experiment_points_map_to_round_actuator_positions(params):
    q0 = inverse_kinematics(np.array(PAPER_EXPERIMENT.start_xy), params)
    q1 = inverse_kinematics(np.array(PAPER_EXPERIMENT.goal_xy), params)
    np.testing.assert_allclose(q0, [0.0795, 0.1395], atol=PAPER_POINT_ATOL)
    np.testing.assert_allclose(q1, [0.0895, 0.1445], atol=PAPER_POINT_ATOL)


def test_ik_of_fk_round_trips_over_the_workspace(params):
    q, _ = box_states(2000, seed=1, params=params)
    q = np.vstack([q, box_corners_and_centre(params)])
    np.testing.assert_allclose(
        inverse_kinematics(forward_kinematics(q, params), params), q, atol=ROUND_TRIP_ATOL
    )


def test_fk_matches_the_pinocchio_frame_of_G(ref, params):
    q, _ = box_states(50, seed=2, params=params)
    np.testing.assert_allclose(ref.end_effector(q), forward_kinematics(q, params), atol=PINOCCHIO_ATOL)


def test_jacobian_against_central_differences(params):
    q, _ = box_states(20, seed=3, params=params, margin=1e-4)
    step = 1e-7
    J = jacobian(q, params)
    for k in range(2):
        dq = np.zeros(2)
        dq[k] = step
        fd = (forward_kinematics(q + dq, params) - forward_kinematics(q - dq, params)) / (2 * step)
        np.testing.assert_allclose(J[..., :, k], fd, rtol=1e-7, atol=1e-9)


def test_vectorised_over_leading_dimensions(params):
    q, _ = box_states(12, seed=4, params=params)
    grid = q.reshape(3, 4, 2)
    assert forward_kinematics(grid, params).shape == (3, 4, 2)
    assert jacobian(grid, params).shape == (3, 4, 2, 2)
    np.testing.assert_allclose(forward_kinematics(grid, params).reshape(12, 2), forward_kinematics(q, params))
    assert in_workspace(grid, params).shape == (3, 4)


def test_workspace_membership(params):
    assert in_workspace([0.0795, 0.1395], params)
    assert not in_workspace([0.05, 0.1395], params)
    assert list(in_workspace([[0.0795, 0.1395], [0.0795, 0.17]], params)) == [True, False]


def test_unreachable_points_raise(params):
    with pytest.raises(UnreachablePointError, match=r"unreachable: need dy < y < dy \+ l"):
        inverse_kinematics([0.11, 0.09], params)
    with pytest.raises(UnreachablePointError):
        inverse_kinematics([0.11, 0.005], params)


def test_out_of_range_actuators_raise(params):
    # Reachable by the linkage but outside the actuator ranges of Table I.
    with pytest.raises(ActuatorRangeError, match=r"outside the actuator ranges d1 in \[0.0595, 0.0995\] m"):
        inverse_kinematics([0.05, 0.07], params)
    q = inverse_kinematics([0.05, 0.07], params, check_range=False)
    np.testing.assert_allclose(forward_kinematics(q, params), [0.05, 0.07], atol=ROUND_TRIP_ATOL)
    with pytest.raises(ActuatorRangeError):
        forward_kinematics([0.03, 0.1395], params, check_range=True)


def test_unassemblable_q_raises(params):
    with pytest.raises(AssemblyError, match="cannot assemble: need 0 < d3 - d1 < 2 l"):
        forward_kinematics([0.01, 0.2], params)
    with pytest.raises(AssemblyError):
        forward_kinematics([0.1, 0.09], params)


@pytest.mark.parametrize("bad", [[0.1], [[0.1, 0.2, 0.3]], 0.1, "abc"])
def test_wrong_shapes_raise(bad, params):
    with pytest.raises(InputShapeError, match="must have shape|must be a numeric array"):
        forward_kinematics(bad, params)


@pytest.mark.parametrize("bad", [[np.nan, 0.14], [0.08, np.inf]])
def test_non_finite_input_raises(bad, params):
    with pytest.raises(NonFiniteInputError, match="must be finite"):
        inverse_kinematics(bad, params)
    with pytest.raises(NonFiniteInputError):
        forward_kinematics(bad, params)
