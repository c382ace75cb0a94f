"""``mu_opt.connect``: interconnection of certain and uncertain blocks by signal names (issue 17 item 3).

Reference model: the mass–spring–damper of Gu, Petkov & Konstantinov, *Robust Control Design with MATLAB*
(2nd ed., 2013), Ch. 3: G = 1/(m s² + c s + k), m = 3 ± 40 %, c = 1 ± 20 %, k = 2 ± 30 %, with the
performance weight Wp = 0.95(s² + 1.8s + 10)/(s² + 8s + 0.01) and Wu = 0.01; the noise weight here is a
first-order Wn (one state). Expected values are the closed forms of the hand-written interconnection.
"""

import control
import numpy as np
import pytest

import mu_opt
from mu_opt import DimensionError, ModelError, UncertainReal, UncertainSystem, connect
from mu_opt.uncertain import block_diag, hstack, vstack

OMEGA = np.logspace(-2, 2, 9)


def _msd():
    m = UncertainReal("m", 3.0, percent=40)
    c = UncertainReal("c", 1.0, percent=20)
    k = UncertainReal("k", 2.0, percent=30)
    G = UncertainSystem.from_matrices([[0, 1], [-k / m, -c / m]], [[0], [1 / m]], [[1, 0]], [[0]])
    return G.named(inputs="u_G", outputs="y_G", name="G")


def _weights():
    Wp = control.tf(0.95 * np.array([1, 1.8, 10]), [1, 8, 0.01], inputs="e", outputs="z_p", name="Wp")
    Wu = control.tf(0.01, 1, inputs="u", outputs="z_u", name="Wu")
    Wn = control.tf([0.1, 0.1], [0.01, 1], inputs="n", outputs="y_n", name="Wn")
    return Wp, Wu, Wn


def _msd_plant():
    Wp, Wu, Wn = _weights()
    junctions = [control.summing_junction(inputs=["u", "d"], output="u_G", name="input"),
                 control.summing_junction(inputs=["r", "-y_G"], output="e", name="error"),
                 control.summing_junction(inputs=["y_G", "y_n"], output="y", name="measurement")]
    return connect([_msd(), Wp, Wu, Wn, *junctions], inputs=["r", "d", "n", "u"], outputs=["z_p", "z_u", "y"])


def test_msd_plant_has_the_blocks_states_and_each_parameter_once():
    P = _msd_plant()
    assert isinstance(P, UncertainSystem)
    assert P.n_states == 2 + 2 + 1  # G, Wp, Wn: nothing duplicated
    assert P.repetitions == {"m": 1, "k": 1, "c": 1}
    assert P.input_labels == ["r", "d", "n", "u"] and P.output_labels == ["z_p", "z_u", "y"]
    _P, blocks, names = P.to_lft()
    assert names == ("m", "k", "c") and blocks.matrix_shape == (3, 3)


@pytest.mark.parametrize("values", [{}, {"m": 1.8, "c": 1.2, "k": 1.4}, {"m": 4.2, "c": 0.8, "k": 2.6}])
def test_msd_plant_matches_the_hand_written_interconnection(values):
    m, c, k = (values.get(n, v) for n, v in (("m", 3.0), ("c", 1.0), ("k", 2.0)))
    s = 1j * OMEGA
    g = 1 / (m * s**2 + c * s + k)
    wp = 0.95 * (s**2 + 1.8 * s + 10) / (s**2 + 8 * s + 0.01)
    wn = (0.1 * s + 0.1) / (0.01 * s + 1)
    zero, one = np.zeros_like(s), np.ones_like(s)
    expected = np.stack([np.stack([wp, -wp * g, zero, -wp * g], -1),
                         np.stack([zero, zero, zero, 0.01 * one], -1),
                         np.stack([zero, g, wn, g], -1)], -2)
    H = mu_opt.frequency_response(_msd_plant().evaluate(values), OMEGA)
    np.testing.assert_allclose(H, expected, rtol=1e-10, atol=1e-12)


def test_a_parameter_used_by_two_blocks_becomes_one_repeated_block():
    a = UncertainReal("a", 2.0, percent=25)
    first = (a * control.tf(1, [1, 1])).named("u", "v", name="first")
    second = ((1 / a) * control.tf(1, [1, 3])).named("v", "y", name="second")
    H = connect([first, second], inputs="u", outputs=["v", "y"])
    assert H.n_states == 2
    assert list(H.repetitions) == ["a"] and H.repetitions["a"] <= 2
    s = 1j * OMEGA
    for value in (1.5, 2.0, 2.5):
        response = H.frequency_response(OMEGA, {"a": value})
        np.testing.assert_allclose(response[:, 0, 0], value / (s + 1), rtol=1e-12)
        np.testing.assert_allclose(response[:, 1, 0], 1 / ((s + 1) * (s + 3)), rtol=1e-12)


def test_certain_blocks_give_the_python_control_interconnection():
    G = control.tf(1, [1, 2, 1], inputs="u", outputs="y", name="G")
    K = control.tf([2, 1], [1, 0], inputs="e", outputs="u", name="K")
    error = control.summing_junction(inputs=["r", "-y"], output="e", name="error")
    T = connect([G, K, error], inputs="r", outputs=["y", "u"])
    assert isinstance(T, control.StateSpace) and not isinstance(T, UncertainSystem)
    assert T.nstates == 3 and T.input_labels == ["r"] and T.output_labels == ["y", "u"]
    reference = control.feedback(control.tf(1, [1, 2, 1]) * control.tf([2, 1], [1, 0]))
    np.testing.assert_allclose(mu_opt.frequency_response(T, OMEGA)[:, 0, 0],
                               mu_opt.frequency_response(reference, OMEGA)[:, 0, 0], rtol=1e-10)


def test_vector_signals_and_negated_outputs():
    a = UncertainReal("a", 1.0, percent=10)
    G = block_diag(a * control.tf(1, [1, 1]), control.tf(2, [1, 2])).named("u", "y", name="G")
    P = connect([G], inputs="u", outputs=["y[1]", "-y[0]"])
    assert P.input_labels == ["u[0]", "u[1]"] and P.shape == (2, 2)
    H = P.frequency_response(OMEGA, {"a": 1.05})
    s = 1j * OMEGA
    np.testing.assert_allclose(H[:, 0, 1], 2 / (s + 2), rtol=1e-12)
    np.testing.assert_allclose(H[:, 1, 0], -1.05 / (s + 1), rtol=1e-12)


def test_errors_name_the_problem():
    G = _msd()
    Wp, _Wu, _Wn = _weights()
    with pytest.raises(ModelError, match="unknown input signal 'q'"):
        connect([G], inputs="q", outputs="y_G")
    with pytest.raises(ModelError, match="it is an output of 'G'"):
        connect([G], inputs="y_G", outputs="y_G")
    with pytest.raises(ModelError, match="unknown output signal 'z'"):
        connect([G], inputs="u_G", outputs="z")
    twin = control.tf(1, [1, 1], inputs="e", outputs="y_G", name="twin")
    with pytest.raises(ModelError, match="'y_G' is produced by both 'G' and 'twin'"):
        connect([G, twin], inputs=["u_G", "e"], outputs="y_G")
    with pytest.raises(ModelError, match="'e' of 'Wp' are not driven"):
        connect([G, Wp], inputs="u_G", outputs=["z_p"])
    other_m = (UncertainReal("m", 1.0, percent=10) * control.tf(1, [1, 1])).named("e", "z", name="other")
    with pytest.raises(ModelError, match="two different uncertain elements share the name 'm'"):
        connect([G, other_m], inputs=["u_G", "e"], outputs=["y_G", "z"])
    with pytest.raises(DimensionError, match="expected 1 names, found 2"):
        G.named(inputs=["a", "b"])
    with pytest.raises(ModelError, match="non-empty list"):
        connect([], inputs="u", outputs="y")
    with pytest.raises(ModelError, match="discrete-time"):
        connect([control.tf(1, [1, 0.5], 0.1, inputs="u", outputs="y")], inputs="u", outputs="y")


def test_stacking_takes_separate_arguments_or_one_list():
    a = UncertainReal("a", 2.0, percent=10)
    X = a * np.ones((1, 1))
    for stack in (hstack, vstack, block_diag):
        separate, listed = stack(X, 2 * X, 3.0), stack([X, 2 * X, 3.0])
        assert separate.shape == listed.shape
        np.testing.assert_allclose(separate.evaluate({"a": 2.1}), listed.evaluate({"a": 2.1}))
    np.testing.assert_allclose(hstack(X, 2 * X).evaluate({"a": 2.1}), [[2.1, 4.2]])
    np.testing.assert_allclose(vstack(X, 2 * X).evaluate({"a": 2.1}), [[2.1], [4.2]])
    with pytest.raises(DimensionError, match="at least one part"):
        hstack()
    with pytest.raises(DimensionError, match="vstack needs equal input counts"):
        vstack(X, np.ones((1, 2)))
