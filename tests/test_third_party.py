"""The generic closed-chain class on example-robot-data models.

Without closures it must reproduce ``pin.crba``, ``pin.nonLinearEffects`` and
``pin.aba``; with a closure (an arm's tip pinned to a point in space) its
reduced dynamics must agree with ``pin.constraintDynamics``.
"""

import numpy as np
import pinocchio as pin
import pytest

from ppm_pin.description import LoopClosure
from ppm_pin.description.example_robots import _robots_dir, example_robot_urdf
from ppm_pin.errors import AssemblyError, DescriptionError
from ppm_pin.models import ClosedChainModel

RTOL = 1e-10


def test_robots_folder_is_found_through_the_distribution():
    assert (_robots_dir() / "ur_description").is_dir()
    with pytest.raises(DescriptionError, match="unknown example robot 'atlas'; known:"):
        example_robot_urdf("atlas")


@pytest.mark.parametrize("name", ["double_pendulum", "double_pendulum_continuous"])
def test_open_chain_reproduces_crba_nle_and_aba(name):
    path = example_robot_urdf(name)
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    chain = ClosedChainModel.from_urdf(path, actuated_joints=["joint1", "joint2"])
    rng = np.random.default_rng(21)
    for _ in range(10):
        angles, rates, tau = rng.uniform(-2, 2, (3, 2))
        q = np.concatenate([[np.cos(a), np.sin(a)] for a in angles]) if model.nq == 4 else angles
        np.testing.assert_allclose(chain.mass_matrix(angles), pin.crba(model, data, q), rtol=RTOL)
        np.testing.assert_allclose(
            chain.bias(angles, rates), pin.nonLinearEffects(model, data, q, rates), rtol=RTOL
        )
        np.testing.assert_allclose(
            chain.forward_dynamics(angles, rates, tau), pin.aba(model, data, q, rates, tau), rtol=RTOL
        )
        np.testing.assert_allclose(
            chain.inverse_dynamics(angles, rates, tau), pin.rnea(model, data, q, rates, tau), rtol=RTOL
        )


@pytest.fixture(scope="module")
def pinned_ur5():
    """UR5 with tool0 pinned where it is at q_star; the wrist joints are the independent ones."""
    path = example_robot_urdf("ur5")
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    q_star = np.array([0.3, -1.0, 1.4, -0.6, 1.2, 0.4])
    pin.framesForwardKinematics(model, data, q_star)
    tip = data.oMf[model.getFrameId("tool0")].translation
    base = data.oMf[model.getFrameId("base_link")]
    closure = LoopClosure("tool0_pinned", "tool0", (0, 0, 0), "base_link", tuple(base.actInv(tip)))
    chain = ClosedChainModel(
        model, [closure], ["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"], q_reference=q_star
    )
    return chain, q_star


def test_pinned_arm_assembles_and_agrees_with_constraint_dynamics(pinned_ur5):
    chain, q_star = pinned_ur5
    rng = np.random.default_rng(22)
    for _ in range(8):
        qa = q_star[3:] + rng.uniform(-0.2, 0.2, 3)
        qda, F = rng.uniform(-1, 1, (2, 3))
        full = chain.assemble(qa)
        assert chain.closure_residual(full).max() < 1e-12
        M, C = chain.dynamics(qa, qda)
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        assert np.all(np.linalg.eigvalsh(M) > 0)
        qdd = chain.forward_dynamics(qa, qda, F)
        np.testing.assert_allclose(qdd, np.linalg.solve(M, F - C), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(chain.inverse_dynamics(qa, qda, qdd), F, rtol=1e-9, atol=1e-9)
        assert chain.solve_constrained(qa, qda, F).acceleration_residual < 1e-9


def test_too_few_closures_for_the_actuation_is_a_clear_error():
    path = example_robot_urdf("double_pendulum")
    with pytest.raises(DescriptionError, match=r"passive joints \['joint2'\] would be undetermined"):
        ClosedChainModel.from_urdf(path, actuated_joints=["joint1"])


def test_closure_that_leaves_a_passive_joint_free_is_a_clear_error():
    # Pin the elbow point of the double pendulum: joint2 stays free, so it cannot be passive.
    path = example_robot_urdf("double_pendulum")
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(2))
    elbow = data.oMi[model.getJointId("joint2")].translation
    link1 = data.oMf[model.getFrameId("link1")]
    closure = LoopClosure("elbow", "link1", tuple(link1.actInv(elbow)), "base_link", tuple(elbow))
    chain = ClosedChainModel(model, [closure], ["joint1"])
    with pytest.raises(
        AssemblyError, match=r"do not determine the passive joints \(rank 0 < 1 passive DoF\)"
    ):
        chain.mass_matrix([0.0])
