"""Property-based tests (hypothesis): validation accepts exactly the physical inertias; the derived thesis arm
keeps its structural properties at any state."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopsym import ArmDescription, Inertia, Joint, Link, ModelError
from coopsym.codegen import numeric

moments = st.floats(0.0, 10.0, allow_nan=False)
angles = st.floats(-np.pi, np.pi, allow_nan=False)


def _rotation(a, b, c):
    from coopsym.symbolic.kinematics import rpy_matrix

    return rpy_matrix((a, b, c))


def _tensor_link(tensor):
    return Link("l", Joint("j"), 1.0, inertia=Inertia(tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1],
                                                      tensor[0, 2], tensor[1, 2]))


@settings(max_examples=60, deadline=None)
@given(moments, moments, moments, angles, angles, angles)
def test_inertia_accepted_iff_physical(i1, i2, i3, a, b, c):
    R = _rotation(a, b, c)
    tensor = R @ np.diag([i1, i2, i3]) @ R.T
    s = sorted([i1, i2, i3])
    physical = s[0] + s[1] >= s[2] * (1 + 1e-6) + 1e-9  # clear of the boundary, where round-off decides
    violating = s[0] + s[1] < s[2] * (1 - 1e-6) - 1e-9
    if physical:
        ArmDescription("a", (_tensor_link(tensor),))
    elif violating:
        with pytest.raises(ModelError, match="triangle inequality"):
            ArmDescription("a", (_tensor_link(tensor),))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=9, max_size=9))
def test_thesis_arm_properties_at_any_state(thesis_model, values):
    q, qd, x = np.array(values[:3]), np.array(values[3:6]), np.array(values[6:])
    M = numeric(thesis_model.function("mass_matrix"), backend="vm")(q)
    Md = numeric(thesis_model.function("mass_matrix_dot"), backend="vm")(q, qd)
    C = numeric(thesis_model.function("coriolis"), backend="vm")(q, qd)
    assert np.linalg.eigvalsh(M)[0] > 0
    scale = (np.abs(Md).max() + 2 * np.abs(C).max() + 1.0) * (x @ x + 1.0)
    assert abs(x @ (Md - 2 * C) @ x) <= 1e-12 * scale
