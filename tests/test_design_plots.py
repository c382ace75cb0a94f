"""Design figures (issue 17 item 4): loaded designs plot, the loop sign comes from the problem, the step
horizon from the slowest closed-loop pole.

Plant: the mass–spring–damper of Gu, Petkov & Konstantinov, *Robust Control Design with MATLAB* (2nd ed.,
2013), Ch. 3 (m = 3 ± 40 %, c = 1 ± 20 %, k = 2 ± 30 %, Wp = 0.95(s² + 1.8s + 10)/(s² + 8s + 0.01),
Wu = 0.01), with output feedback y = G u + Wn n: the measurement is +G u, not r − G u. Closed forms: a pole
at −a settles to 0.2 % at ln(500)/a; 1/(s − b) grows by e⁵ at 5/b.
"""

import dataclasses

import control
import numpy as np
import pytest

import mu_opt
from mu_opt import ModelError, UncertainReal, UncertainSystem, connect
from mu_opt.blocks import Block, BlockStructure
from mu_opt.design_plots import (
    measurement_sign,
    nominal_plant,
    plot_controller_bode,
    plot_dscale_fits,
    plot_mu_iterations,
    plot_step_responses,
    reference_to_output,
    step_time_span,
    write_design_figures,
)

pytest.importorskip("matplotlib")


def _msd_problem(sign=1):
    m = UncertainReal("m", 3.0, percent=40)
    c = UncertainReal("c", 1.0, percent=20)
    k = UncertainReal("k", 2.0, percent=30)
    G = UncertainSystem.from_matrices([[0, 1], [-k / m, -c / m]], [[0], [1 / m]], [[1, 0]], [[0]])
    G = G.named("u_G", "y_G", name="G")
    Wp = control.tf(0.95 * np.array([1, 1.8, 10]), [1, 8, 0.01], inputs="y_G", outputs="z_p", name="Wp")
    Wu = control.tf(0.01, 1, inputs="u", outputs="z_u", name="Wu")
    Wn = control.tf([0.1, 0.1], [0.01, 1], inputs="n", outputs="y_n", name="Wn")
    sums = [control.summing_junction(["u", "d"], "u_G", name="input"),
            control.summing_junction(["y_G", "y_n"], "y", name="measurement")]
    P = connect([G, Wp, Wu, Wn, *sums], inputs=["d", "n", "u"], outputs=["z_p", "z_u", "y" if sign > 0 else "-y"])
    plant, blocks, _names = P.to_lft()
    structure = BlockStructure(tuple(blocks) + (Block.full(2, 2),))
    return mu_opt.Problem("msd", plant, 1, 1, structure, "Gu, Petkov & Konstantinov 2013, Ch. 3",
                          metadata={"nominal_plant": G})


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    problem = _msd_problem()
    result = mu_opt.musyn(problem.plant, 1, 1, problem.blocks,
                          mu_opt.MusynOptions(omega_points=15, max_iterations=2, final_analysis=False))
    folder = tmp_path_factory.mktemp("msd_design")
    mu_opt.save_design(result, folder)
    return problem, result, mu_opt.load_design(folder)


def test_the_measurement_sign_comes_from_the_problem(design):
    problem, result, loaded = design
    assert measurement_sign(result, problem) == measurement_sign(loaded, problem) == 1
    flipped = _msd_problem(sign=-1)
    assert measurement_sign(dataclasses.replace(loaded, plant=flipped.plant), flipped) == -1
    stated = mu_opt.Problem("msd", problem.plant, 1, 1, problem.blocks, "", metadata={"measurement_sign": -1})
    assert measurement_sign(result, stated) == -1
    assert measurement_sign(result) == -1  # no plant given: the closed loop does not depend on it
    with pytest.raises(ModelError, match="must be -1 or \\+1"):
        measurement_sign(result, mu_opt.Problem("msd", problem.plant, 1, 1, problem.blocks, "",
                                                metadata={"measurement_sign": 2}))


def test_the_step_closed_loop_is_the_designed_loop(design):
    problem, result, _loaded = design
    G, K = nominal_plant(result, problem), result.controller
    T = reference_to_output(G, K, measurement_sign(result, problem))
    # u = K y with y = G u − r: y_G = −GK(I − GK)⁻¹ r, the loop the controller was designed for (stable)
    expected = -control.feedback(G * K, 1, sign=1)
    omega = np.logspace(-2, 2, 30)
    np.testing.assert_allclose(mu_opt.frequency_response(T, omega), mu_opt.frequency_response(expected, omega),
                               rtol=1e-8, atol=1e-12)
    assert np.all(T.poles().real < 0)
    # with no plant given (G taken as −P22, sign −1) the plot's closed loop is the same loop
    T_default = reference_to_output(nominal_plant(result), K, measurement_sign(result))
    np.testing.assert_allclose(mu_opt.frequency_response(T_default, omega), mu_opt.frequency_response(T, omega),
                               rtol=1e-8, atol=1e-12)


def test_step_time_span_follows_the_slowest_significant_pole():
    assert step_time_span(control.tf(1, [1, 0.5])) == pytest.approx(np.log(500) / 0.5)
    assert step_time_span(control.tf(1, [1, 0.4, 4])) == pytest.approx(np.log(500) / 0.2)
    nearly_cancelled = control.tf([1, 0.0100001], [1, 0.01]) * control.tf(1, [1, 2])
    assert step_time_span(nearly_cancelled) == pytest.approx(np.log(500) / 2, rel=1e-6)
    assert step_time_span(control.tf(1, [1, -2])) == pytest.approx(2.5)


def test_step_plot_spans_the_closed_loop_settling(design):
    problem, result, _loaded = design
    T = reference_to_output(nominal_plant(result, problem), result.controller, 1)
    lines = plot_step_responses(result, problem)
    assert lines[-1].get_xdata()[-1] == pytest.approx(step_time_span(T))
    assert step_time_span(T) == pytest.approx(np.log(500) / np.min(-T.poles().real), rel=1e-6)
    assert lines[0].get_xdata()[-1] == pytest.approx(step_time_span(nominal_plant(result, problem)))


def test_plots_work_on_a_loaded_design(design, tmp_path):
    problem, result, loaded = design
    drawn = plot_mu_iterations(loaded)
    assert len(drawn) == len(plot_mu_iterations(result)) == len(result.history) + 2
    for original, again in zip(plot_mu_iterations(result), drawn):
        np.testing.assert_allclose(again.get_ydata(), original.get_ydata(), rtol=1e-12)
    assert plot_dscale_fits(loaded) and plot_controller_bode(loaded)
    assert plot_step_responses(loaded, problem)
    written = write_design_figures(loaded, tmp_path, problem=problem)
    assert [p.name for p in written] == ["mu_iterations.png", "dscale_fits.png", "step_responses.png",
                                         "controller_bode.png"]
    assert all(p.stat().st_size > 0 for p in written)
