"""μ-synthesis designs of the registered problems: peak μ (upper and lower), controller order, wall time.

Designs (issue 6 §4):

* ``three_rrr_paper`` per axis (axis1 = axis2, axis3) and as the 3×3 MIMO problem, against the derived optimum
  μ* = |w1(j∞)| = 1/3 (see docs/musyn.md) and the paper's controller orders 8, 8, 10; plus a run with D-scale
  orders up to 8 to check that higher orders do not go below 1/3;
* ``skogestad_distillation``: robust performance, analysed by the final mixed-μ sweep on ≥ 400 points;
* ``three_rrr_physical`` (D-K with the real blocks complexified; the final analysis uses mixed μ), its design
  function ``tracking_design`` as ``mu-opt solve`` runs it, and D-K against D-G-K on its x axis;
* the real-gain example of docs/musyn.md (D-K against D-G-K).

Each entry records the time per step (mean over iterations) and per iteration. Run:
``.venv/bin/python benchmarks/musyn.py [--only NAME ...]`` (writes benchmarks/results/musyn.json).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results" / "musyn.json"


def _case(problem, options, note=""):
    import mu_opt

    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = mu_opt.musyn_problem(problem, options)
    wall = time.perf_counter() - t0
    steps = {k: float(np.mean([r.times.get(k, np.nan) for r in result.history])) for k in ("kstep", "dstep", "fit",
                                                                                            "total")}
    return {
        "problem": problem.name, "note": note, "status": str(result.status),
        "peak_mu_upper": result.peak_mu_upper, "peak_mu_lower": result.peak_mu_lower,
        "peak_mu_certified": result.peak_mu_certified,
        "peak_frequency": result.peak_frequency, "final_grid_points": int(result.omega.size),
        "synthesis_grid_points": int(result.best.omega.size),
        "controller_order": result.controller_order, "iterations": len(result.history),
        "best_iteration": result.best_iteration + 1, "fit_orders": list(result.best.fit_orders),
        "wall_time": wall, "mean_step_times": steps, "timings": dict(result.timings),
        "reduction": dict(result.reduction),
        "history": [r.summary() for r in result.history],
        "warnings": sorted({str(w.message)[:160] for w in caught})[:10],
        "options": {k: v for k, v in options.to_dict().items() if k not in ("omega", "callback")},
    }


def _design_case(problem, note=""):
    """A problem's own design function (``mu-opt solve`` without ``--plain-musyn``)."""
    import mu_opt

    t0 = time.perf_counter()
    result = mu_opt.run_design_function(problem)
    design = dict(result.diagnostics["design"])
    return {
        "problem": result.problem_name, "note": note, "status": str(result.status),
        "peak_mu_upper": result.peak_mu_upper, "peak_mu_lower": result.peak_mu_lower,
        "peak_mu_certified": result.peak_mu_certified,
        "peak_frequency": result.peak_frequency, "final_grid_points": int(result.omega.size),
        "controller_order": result.controller_order, "wall_time": time.perf_counter() - t0,
        "timings": dict(result.timings), "design": {k: v for k, v in design.items() if k != "components"},
        "components": {k: {f: v[f] for f in ("problem", "peak_mu_upper", "controller_order")}
                       for k, v in design["components"].items()},
    }


def _real_gain_example():
    """2/(s² + 0.5 s + 1) with a real gain uncertainty (weight 0.8) and a performance block: the D-G-K example
    of docs/musyn.md."""
    import control

    import mu_opt

    loop = mu_opt.FeedbackLoop(control.tf([2.0], [1.0, 0.5, 1.0]), uncertainty_weight=0.8)
    P = loop.generalized_plant(control.tf([0.5, 0.5], [1.0, 0.01]))
    return mu_opt.Problem(name="real_gain_example", plant=P, n_meas=1, n_con=1, blocks=[[-1, 0], [1, 1]],
                          source="docs/musyn.md, D-G-K (mu_opt.FeedbackLoop example)")


def cases():
    import mu_opt

    real_gain = _real_gain_example()
    for mixed in (False, True):
        yield f"real_gain_example.{'dgk' if mixed else 'dk'}", lambda mixed=mixed: _case(
            real_gain, mu_opt.MusynOptions(omega_points=30, max_iterations=5, max_fit_order=2, mixed=mixed),
            "D-G-K before/after comparison of docs/musyn.md")
    x_axis = mu_opt.get_problem("three_rrr_physical").variants["x"]
    for mixed in (False, True):
        yield f"three_rrr_physical.x_{'dgk' if mixed else 'dk'}", lambda mixed=mixed: _case(
            x_axis, mu_opt.MusynOptions(omega_points=40, max_iterations=5, mixed=mixed, final_omega_points=100),
            "D-G-K before/after comparison of docs/musyn.md")
    yield "three_rrr_physical.tracking_design", lambda: _design_case(
        mu_opt.get_problem("three_rrr_physical"), "mu-opt solve three_rrr_physical: tracking_design, saved on "
        "per_axis_performance")

    paper = mu_opt.get_problem("three_rrr_paper")
    quick = {"omega_points": 40, "max_iterations": 4}
    yield "three_rrr_paper.axis1", lambda: _case(paper.variants["axis1"], mu_opt.MusynOptions(**quick),
                                                 "axis1 = axis2 (same plant G11 = G22)")
    yield "three_rrr_paper.axis3", lambda: _case(paper.variants["axis3"], mu_opt.MusynOptions(**quick))
    yield "three_rrr_paper.axis1_reduced", lambda: _case(
        paper.variants["axis1"], mu_opt.MusynOptions(**quick, reduce=True), "balanced truncation, μ re-checked")
    yield "three_rrr_paper.axis3_reduced", lambda: _case(
        paper.variants["axis3"], mu_opt.MusynOptions(**quick, reduce=True), "balanced truncation, μ re-checked")
    yield "three_rrr_paper.axis3_order8", lambda: _case(
        paper.variants["axis3"], mu_opt.MusynOptions(omega_points=60, max_iterations=4, max_fit_order=8,
                                                     fit_tolerance=0.0, tolerance=0.0, no_progress_iterations=4),
        "fit tolerance 0: the order search runs up to 8 every iteration; still no design below μ* = 1/3")
    yield "three_rrr_paper", lambda: _case(paper, mu_opt.MusynOptions(omega_points=30, max_iterations=3),
                                           "3×3 MIMO, three 1×1 Δ_i and a 3×3 performance block")
    distillation = mu_opt.get_problem("skogestad_distillation")
    yield "skogestad_distillation", lambda: _case(
        distillation, mu_opt.MusynOptions(omega_points=61, max_iterations=150, tolerance=1e-4,
                                          no_progress_iterations=10, final_omega_points=400, max_fit_order=5,
                                          fit_tolerance=0.01),
        "61-point synthesis grid (the book's), D orders ≤ 5 within 1 %, up to 150 iterations, final mixed μ on "
        "400 points + refinement")
    yield "skogestad_distillation_order4", lambda: _case(
        distillation, mu_opt.MusynOptions(omega_points=61, max_iterations=150, tolerance=1e-4,
                                          no_progress_iterations=10, final_omega_points=400),
        "61-point synthesis grid (the book's), up to 150 iterations, final mixed μ on 400 points + refinement")
    yield "skogestad_distillation_fast", lambda: _case(
        distillation, mu_opt.MusynOptions(omega_points=61, max_iterations=4, final_omega_points=400),
        "dkpy-like budget: at most 4 iterations")
    physical = mu_opt.get_problem("three_rrr_physical")
    yield "three_rrr_physical", lambda: _case(
        physical, mu_opt.MusynOptions(omega_points=40, max_iterations=6, final_omega_points=400),
        "D-K with real C, I_p complexified; final analysis with mixed μ")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="case names to run (default: all)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    report = json.loads(args.out.read_text()) if args.out.exists() else {}
    report.setdefault("cases", {})
    for name, run in cases():
        if args.only and name not in args.only:
            continue
        print(f"running {name} ...", flush=True)
        try:
            report["cases"][name] = run()
        except Exception as exc:  # noqa: BLE001 - a benchmark records failures instead of stopping
            report["cases"][name] = {"error": f"{type(exc).__name__}: {exc}"}
        entry = report["cases"][name]
        print(json.dumps({k: entry.get(k) for k in ("peak_mu_upper", "peak_mu_lower", "peak_mu_certified",
                                                     "controller_order",
                                                     "iterations", "wall_time", "status", "error")}), flush=True)
    report["machine"] = {"python": sys.version.split()[0]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
