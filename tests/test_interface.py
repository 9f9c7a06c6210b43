"""The ClosedFormModel base: batching, checks and both dynamics directions."""

import numpy as np
import pytest

from ppm_pin.errors import ActuatorRangeError, ModelEvaluationError
from ppm_pin.paper.models import ClosedFormModel

from .states import box_states


class Diagonal(ClosedFormModel):
    """M = diag(a, b) (constant), C = (d1dot^2, -d3dot^2)."""

    name = "diagonal"

    def __init__(self, a=1.0, b=2.0, **kw):
        super().__init__(**kw)
        self.a, self.b = a, b

    def _mass_matrix_kernel(self, d1, d3):
        return self.a, 0.0, 0.0, self.b

    def _bias_kernel(self, d1, d3, d1dot, d3dot):
        return d1dot**2, -(d3dot**2)


def test_forward_and_inverse_dynamics_of_a_known_model(params):
    q, qd = box_states(7, seed=31, params=params)
    F = np.random.default_rng(32).uniform(-3, 3, q.shape)
    model = Diagonal()
    qdd = model.forward_dynamics(q, qd, F)
    np.testing.assert_allclose(qdd[:, 0], (F[:, 0] - qd[:, 0] ** 2) / 1.0, rtol=1e-15)
    np.testing.assert_allclose(qdd[:, 1], (F[:, 1] + qd[:, 1] ** 2) / 2.0, rtol=1e-15)
    np.testing.assert_allclose(model.inverse_dynamics(q, qd, qdd), F, rtol=1e-14, atol=1e-15)
    assert model.forward_dynamics(q[0], qd[0], F[0]).shape == (2,)
    M, C = model.dynamics(q.reshape(7, 1, 2), qd.reshape(7, 1, 2))
    assert M.shape == (7, 1, 2, 2) and C.shape == (7, 1, 2)


def test_singular_mass_matrix_is_an_error_not_a_nan():
    with pytest.raises(ModelEvaluationError, match=r"diagonal: M\(q\) is singular at q = \[0.08, 0.14\]"):
        Diagonal(a=0.0).forward_dynamics([0.08, 0.14], [0.1, 0.1], [1.0, 1.0])


def test_range_checks_can_be_lifted():
    with pytest.raises(ActuatorRangeError):
        Diagonal().mass_matrix([0.01, 0.14])
    assert Diagonal(check_range=False).mass_matrix([0.01, 0.14]).shape == (2, 2)
