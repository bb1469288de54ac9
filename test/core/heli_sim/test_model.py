"""Eqs (13)-(14), trim and linearisation against eq (15) (docs/paper-errata.md §2-3)."""

from __future__ import annotations

import numpy as np
import pytest

from heli_contract import paper
from heli_sim import (
    HeliParams,
    HeliPlant,
    LinearModel,
    dynamics,
    jacobians,
    linearize,
    parameter_set,
    trim,
)

EQ15_B = np.array(paper.EQ15_NUM)
EQ15_A = np.array(paper.EQ15_POLE)


def _finite_difference(f, z: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Central-difference Jacobian of ``f`` at ``z``."""
    cols = []
    for i in range(len(z)):
        dz = np.zeros_like(z)
        dz[i] = eps
        cols.append((f(z + dz) - f(z - dz)) / (2 * eps))
    return np.column_stack(cols)


# -- dynamics --------------------------------------------------------------------------


def test_dynamics_is_pure_and_returns_new_array(params: HeliParams) -> None:
    x, v, tau = np.array([0.2, 0.1, 0.3, -0.4]), np.array([10.0, 2.0]), np.array([0.0, 0.1])
    copies = x.copy(), v.copy(), tau.copy()
    xdot = dynamics(x, v, tau, params)
    assert xdot.shape == (4,)
    assert np.array_equal(xdot[:2], x[2:])
    for a, b in zip((x, v, tau), copies, strict=True):
        assert np.array_equal(a, b)
    assert np.array_equal(dynamics(x, v, tau, params), xdot)


def test_gravity_and_torques_enter_as_in_eq13_eq14(params: HeliParams) -> None:
    p = params
    rest = np.zeros(4)
    # No voltage at rest, level: only gravity, −m g l / J_pitch.
    xdot = dynamics(rest, [0.0, 0.0], [0.0, 0.0], p)
    assert xdot[2] == pytest.approx(-p.m_heli * p.g * p.l_cm / p.J_pitch)
    assert xdot[3] == 0.0
    # A disturbance torque adds τ/J on its own axis only.
    d = dynamics(rest, [0.0, 0.0], [0.2, -0.3], p) - xdot
    assert d[2] == pytest.approx(0.2 / p.J_pitch)
    assert d[3] == pytest.approx(-0.3 / p.J_yaw(0.0))
    # Pitch vertical (θ = π/2): gravity has no moment, yaw inertia is J_eqy alone.
    up = dynamics([np.pi / 2, 0, 0, 0], [0.0, 1.0], [0.0, 0.0], p)
    assert up[2] == pytest.approx(p.K_py / p.J_pitch, abs=1e-12)
    assert up[3] == pytest.approx(p.K_yy / p.J_eqy)


def test_energy_and_yaw_momentum_conserved_without_damping_and_inputs() -> None:
    # With B = 0, v = 0, tau = 0, eqs (13)-(14) are the Euler-Lagrange equations of
    # T = ½ J_p θ̇² + ½ J_y(θ) ψ̇² and V = m g l sinθ: energy and the yaw momentum
    # J_y(θ) ψ̇ are conserved. This checks the signs of the Coriolis/centrifugal terms.
    p = parameter_set("table_i", B_p=0.0, B_y=0.0)
    plant = HeliPlant(p, x0=[0.3, 0.0, 1.0, 2.0])

    def energy(x: np.ndarray) -> float:
        return (0.5 * p.J_pitch * x[2] ** 2 + 0.5 * p.J_yaw(x[0]) * x[3] ** 2
                + p.m_heli * p.g * p.l_cm * np.sin(x[0]))

    def momentum(x: np.ndarray) -> float:
        return p.J_yaw(x[0]) * x[3]

    e0, h0 = energy(plant.state), momentum(plant.state)
    pitch = []
    for _ in range(500):
        plant.step([0.0, 0.0])
        pitch.append(plant.state[0])
        assert plant.applied.tolist() == [0.0, 0.0]
    assert np.ptp(pitch) > 1.0  # it swings: the coupling terms are exercised
    assert energy(plant.state) == pytest.approx(e0, rel=1e-7)
    assert momentum(plant.state) == pytest.approx(h0, rel=1e-7)


def test_jacobians_match_finite_differences_anywhere(params: HeliParams) -> None:
    rng = np.random.default_rng(4)
    for _ in range(5):
        x = rng.uniform([-1.2, -3, -2, -2], [1.2, 3, 2, 2])
        v = rng.uniform([0, -10], [20, 10])
        tau = rng.normal(0, 0.1, 2)
        a, b, e = jacobians(x, v, tau, params)

        def f_x(z, v=v, tau=tau):
            return dynamics(z, v, tau, params)

        def f_v(z, x=x, tau=tau):
            return dynamics(x, z, tau, params)

        def f_tau(z, x=x, v=v):
            return dynamics(x, v, z, params)

        np.testing.assert_allclose(a, _finite_difference(f_x, x), rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(b, _finite_difference(f_v, v), rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(e, _finite_difference(f_tau, tau), rtol=1e-6, atol=1e-8)


# -- trim ------------------------------------------------------------------------------


def test_trim_identified_is_eq15_operating_point() -> None:
    # docs/paper-errata.md §3: (18.04, −7.49) V, next to the paper's (18.05, −7.5) V.
    v = trim(parameter_set("identified"))
    assert v == pytest.approx([18.04, -7.49], abs=0.006)
    assert v == pytest.approx(paper.OPERATING_POINT_U, abs=0.02)


def test_trim_table_i() -> None:
    v = trim(parameter_set("table_i"))
    assert v == pytest.approx([12.53, -3.81], abs=0.006)
    # …far from the paper's operating point: Table I is not the plant of eq (15).
    assert abs(v[0] - paper.OPERATING_POINT_U[0]) > 5.0


def test_paper_operating_point_balances_only_the_identified_set() -> None:
    # Notes §3: (18.05, −7.5) V nearly balances gravity with the identified gains.
    rest = np.zeros(4)
    ident = dynamics(rest, paper.OPERATING_POINT_U, [0, 0], parameter_set("identified"))
    table = dynamics(rest, paper.OPERATING_POINT_U, [0, 0], parameter_set("table_i"))
    assert abs(ident[2]) < 0.05 and abs(ident[3]) < 0.01
    assert table[2] > 10.0  # rad/s²: Table I's pitch would shoot up


@pytest.mark.parametrize("theta", [-0.6, -0.2, 0.0, 0.35, 0.8])
def test_trim_at_any_pitch_holds_the_plant_at_rest(params: HeliParams, theta: float) -> None:
    v = trim(params, theta, psi=0.4)
    xdot = dynamics([theta, 0.4, 0.0, 0.0], v, [0, 0], params)
    np.testing.assert_allclose(xdot, 0.0, atol=1e-12)
    plant = HeliPlant(params, x0=[theta, 0.4, 0.0, 0.0])
    for _ in range(200):
        plant.step(v)
    np.testing.assert_allclose(plant.state, [theta, 0.4, 0.0, 0.0], atol=1e-10)
    # Less thrust is needed as the arm tilts (gravity's moment ∝ cos θ).
    assert v[0] <= trim(params, 0.0)[0] + 1e-12


def test_trim_refuses_singular_gains_and_bad_angles() -> None:
    singular = parameter_set("table_i", K_pp=0.1, K_py=0.2, K_yp=0.05, K_yy=0.1)
    with pytest.raises(ValueError, match=r"singular"):
        trim(singular)
    with pytest.raises(ValueError, match=r"^theta"):
        trim(parameter_set("table_i"), theta=float("nan"))


# -- linearisation ---------------------------------------------------------------------


def test_linearize_identified_reproduces_eq15() -> None:
    lin = linearize(parameter_set("identified"))
    b, a = lin.eq15_coefficients()
    np.testing.assert_allclose(b, EQ15_B, rtol=0.01)
    np.testing.assert_allclose(a, EQ15_A, rtol=0.01)
    # It is exact by construction, not just within 1 %.
    np.testing.assert_allclose(b, EQ15_B, rtol=1e-12)
    np.testing.assert_allclose(a, EQ15_A, rtol=1e-12)
    np.testing.assert_allclose(lin.v_op, trim(parameter_set("identified")))


def test_linearize_table_i_matches_poles_and_cross_gains_not_direct_gains() -> None:
    b, a = linearize(parameter_set("table_i")).eq15_coefficients()
    ratio_b, ratio_a = b / EQ15_B, a / EQ15_A
    # Poles: 9.26 vs 9.275 and 3.487 vs 3.496 (docs/paper-errata.md §2).
    np.testing.assert_allclose(ratio_a, 1.0, atol=0.003)
    # Cross gains: 0.0787 vs 0.07898 (−0.3 %) and 0.240 vs 0.2542 (−5.5 %).
    assert abs(ratio_b[0, 1] - 1.0) < 0.005
    assert abs(ratio_b[1, 0] - 1.0) < 0.06
    # Direct gains: 2.361 vs 1.657 (+42.5 %) and 0.790 vs 0.6121 (+29 %).
    assert ratio_b[0, 0] > 1.2 and ratio_b[1, 1] > 1.2
    assert ratio_b[0, 0] == pytest.approx(2.361 / 1.657, rel=1e-3)
    assert ratio_b[1, 1] == pytest.approx(0.790 / 0.6121, rel=1e-3)


def test_linearize_about_eq15_operating_point_equals_trim_at_level(params: HeliParams) -> None:
    # At θ = 0 and rest, A and B do not depend on the voltages.
    at_trim = linearize(params)
    at_paper = linearize(params, v_op=paper.OPERATING_POINT_U)
    np.testing.assert_array_equal(at_trim.A, at_paper.A)
    np.testing.assert_array_equal(at_trim.B, at_paper.B)
    assert at_paper.v_op.tolist() == list(paper.OPERATING_POINT_U)


@pytest.mark.parametrize("v_op", [None, (15.0, -5.0)])
def test_linearize_at_nonzero_pitch_matches_finite_differences(
    params: HeliParams, v_op: tuple[float, float] | None
) -> None:
    theta, psi = 0.4, -0.3
    lin = linearize(params, theta, psi, v_op)
    x_op, v = lin.x_op, lin.v_op
    assert x_op.tolist() == [theta, psi, 0.0, 0.0]
    fd_a = _finite_difference(lambda z: dynamics(z, v, [0, 0], params), x_op)
    fd_b = _finite_difference(lambda z: dynamics(x_op, z, [0, 0], params), v)
    np.testing.assert_allclose(lin.A, fd_a, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(lin.B, fd_b, rtol=1e-6, atol=1e-8)
    # Gravity stiffens pitch away from level: A[2, 0] = m g l sinθ / J_pitch.
    p = params
    assert lin.A[2, 0] == pytest.approx(p.m_heli * p.g * p.l_cm * np.sin(theta) / p.J_pitch)
    assert lin.C.tolist() == [[1, 0, 0, 0], [0, 1, 0, 0]]
    assert not lin.D.any()


def _frequency_response(lin: LinearModel, s: complex) -> np.ndarray:
    return lin.C @ np.linalg.solve(s * np.eye(4) - lin.A, lin.B) + lin.D


@pytest.mark.parametrize(
    ("theta", "v_op", "decoupled"),
    [(0.0, None, True), (0.4, None, True), (0.4, (15.0, -5.0), False)],
)
def test_transfer_coefficients_reproduce_the_state_space(
    params: HeliParams, theta: float, v_op: tuple[float, float] | None, decoupled: bool
) -> None:
    lin = linearize(params, theta, 0.0, v_op)
    tf = lin.transfer()
    assert tf.decoupled is decoupled
    for s in (0.7j, 1.0 + 3.0j, -0.5 + 20.0j):
        g = _frequency_response(lin, s)
        for i in range(2):
            for j in range(2):
                value = np.polyval(tf.num[i][j], s) / np.polyval(tf.den[i][j], s)
                assert value == pytest.approx(g[i, j], rel=1e-9)


def test_eq15_coefficients_refuse_a_model_not_of_eq15_shape() -> None:
    p = parameter_set("identified")
    with pytest.raises(ValueError, match=r"pitch row has a stiffness term"):
        linearize(p, theta=0.4).eq15_coefficients()
    with pytest.raises(ValueError, match=r"coupled"):
        linearize(p, theta=0.4, v_op=(15.0, -5.0)).eq15_coefficients()
    tf = linearize(p, theta=0.4).transfer()
    assert tf.den[0][0][2] == pytest.approx(-p.m_heli * p.g * p.l_cm * np.sin(0.4) / p.J_pitch)


def test_linearize_refuses_bad_operating_point() -> None:
    p = parameter_set("identified")
    with pytest.raises(ValueError, match=r"^v_op"):
        linearize(p, v_op=(1.0, float("nan")))
    with pytest.raises(ValueError, match=r"^v_op: expected shape"):
        linearize(p, v_op=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match=r"^psi"):
        linearize(p, psi=float("inf"))
