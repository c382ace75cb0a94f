"""Benchmark: mu_opt's H∞ K-step on COMPleib, every method and SDP solver, against SLICOT SB10AD.

Problems: every COMPleib problem with a performance channel of its own (``hinf_defined``) up to
``--max-states`` states (F. Leibfritz, COMPleib, Tech. report, Univ. Trier, 2004; ``problems.compleib``).

Methods (``METHODS``): ``mu_opt.hinfsyn`` with ``method="lmi"`` on the full LMI form with Clarabel, SCS and
CVXOPT through cvxpy, the structured elimination form (its γ minimization on CVXOPT ``conelp`` with its own KKT
solver, whatever ``solver`` says, see ``resolve_lmi_form``; fallback and probes on Clarabel), ``"riccati"``, ``"auto"``, and SB10AD through python-control's
``control.hinfsyn``. Each case runs in a worker process (``OMP_NUM_THREADS=1``, one case at a time) that is
killed after ``2·time_limit + 30`` s (SB10AD: ``--sb10ad-timeout``, as it returns in well under a second when
it returns at all), so a hang (SB10AD on a plant violating its assumptions) or a crash loses that case only;
``time_limit`` is also passed to ``HinfOptions``.

Recorded per case: status, the γ the solver certified (``gamma_solver``; SB10AD's own γ), its γ_opt estimate,
the closed-loop stability and ‖F_l(P, K)‖∞ by ``mu_opt.verify_controller`` (``gamma_verified``) and, for a
stable loop, by SLICOT AB13DD (``gamma_ab13dd``), wall time of the synthesis call, and the error message.
A failure (exception, time-out, crash) is a row with that status, never a crash of the benchmark.

Outputs in ``benchmarks/results/``: ``compleib_hinf.json`` (rewritten after every case, so ``--resume`` can
continue an interrupted run), ``compleib_hinf.csv``, ``compleib_hinf.md`` (summary, full table, errors) and
``compleib_hinf_profile.png``: Dolan–Moré performance profiles (E. D. Dolan and J. J. Moré, "Benchmarking
optimization software with performance profiles", Math. Program. 91 (2002) 201–213) of the verified γ and of
the wall time; for the time profile a case counts as solved when its verified γ is within
``--profile-tolerance`` of the best verified γ on that problem.

Run: ``.venv/bin/python benchmarks/compleib_hinf.py [--max-states 40] [--names AC1 HE1] [--methods riccati
lmi_clarabel ...] [--time-limit 300] [--sb10ad-timeout 30] [--resume]``; ``--report-from FILE`` rewrites the reports of a results file.
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing
import os
import platform
import signal
import sys
import time
import warnings
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results" / "compleib_hinf.json"
METHODS = {
    "lmi_clarabel": {"method": "lmi", "solver": "CLARABEL", "lmi_form": "full"},
    "lmi_scs": {"method": "lmi", "solver": "SCS", "lmi_form": "full"},
    "lmi_cvxopt": {"method": "lmi", "solver": "CVXOPT", "lmi_form": "full"},
    "lmi_structured": {"method": "lmi", "solver": "CLARABEL", "lmi_form": "structured"},
    "riccati": {"method": "riccati"},
    "auto": {"method": "auto"},
    "sb10ad": {"method": "sb10ad"},
}
LINESTYLES = ("-", "--", "-.", ":")
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
FIELDS = ("problem", "nx", "nw", "nu", "nz", "ny", "method", "solver", "lmi_form", "method_used", "status",
          "gamma_solver", "gamma_optimal", "gamma_reported", "gamma_verified", "gamma_ab13dd", "stable",
          "max_real_pole", "time", "verify_time", "controller_order", "error", "verify_error", "warnings")


def _number(x):
    """A finite float, or None (JSON has no inf/nan)."""
    if x is None:
        return None
    x = float(x)
    return x if np.isfinite(x) else None


def _synthesize_mu_opt(P, n_meas, n_con, spec: dict, time_limit: float):
    import mu_opt

    options = mu_opt.HinfOptions(time_limit=time_limit, **spec)
    result = mu_opt.hinfsyn(P, n_meas, n_con, options=options)
    d = result.diagnostics
    fields = {"status": str(result.status), "gamma_solver": _number(result.gamma_solver),
              "gamma_optimal": _number(result.gamma_optimal), "gamma_reported": _number(result.gamma),
              "method_used": d.get("method"), "solver": d.get("solver", spec.get("solver")),
              "lmi_form": d.get("lmi_form", spec.get("lmi_form"))}
    if not result.ok:
        fields["error"] = "; ".join(dict.fromkeys(d.get("warnings") or []))[:600] or None
    return result.controller, fields


def _synthesize_sb10ad(P, n_meas, n_con):
    import control

    K, _, gamma, _ = control.hinfsyn(P, n_meas, n_con)
    return K, {"status": "success", "solver": "SLICOT SB10AD (control.hinfsyn)", "gamma_solver": _number(gamma),
               "gamma_optimal": _number(gamma)}


def _ab13dd_norm(closed) -> float:
    """‖closed‖∞ by SLICOT AB13DD (Bruinsma–Steinbuch level sets), independent of mu_opt's norm code."""
    import slycot

    import mu_opt

    A, B, C, D = mu_opt.statespace_data(closed)
    n = A.shape[0]
    gpeak, _ = slycot.ab13dd("C", "I", "S", "D", n, B.shape[1], C.shape[0], A, np.eye(n), B, C, D)
    return float(gpeak)


def _verify(P, K, n_meas: int, n_con: int) -> dict:
    """Stability and ‖F_l(P, K)‖∞ recomputed twice: ``mu_opt.verify_controller`` and AB13DD."""
    import mu_opt

    t0 = time.perf_counter()
    fields = {"controller_order": int(K.nstates)}
    try:
        check = mu_opt.verify_controller(P, K, n_meas, n_con)
        fields.update(stable=bool(check.stable), max_real_pole=_number(check.max_real_pole),
                      gamma_verified=_number(check.norm) if check.stable else None)
        if check.stable:
            fields["gamma_ab13dd"] = _ab13dd_norm(mu_opt.lower_lft(P, K, n_meas, n_con))
    except Exception as exc:  # noqa: BLE001 - a failed check is recorded with its case
        fields["verify_error"] = f"{type(exc).__name__}: {exc}"
    fields["verify_time"] = time.perf_counter() - t0
    return fields


def run_case(problem: str, method: str, time_limit: float) -> dict:
    """One synthesis on one COMPleib problem, verified; every outcome is a row (see ``FIELDS``)."""
    from problems.compleib import compleib_info, compleib_plant

    info = compleib_info(problem)
    row = {"problem": problem, **{k: info[k] for k in ("nx", "nw", "nu", "nz", "ny")}, "method": method}
    P, n_meas, n_con = compleib_plant(problem)
    spec = METHODS[method]
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            if spec["method"] == "sb10ad":
                K, fields = _synthesize_sb10ad(P, n_meas, n_con)
            else:
                K, fields = _synthesize_mu_opt(P, n_meas, n_con, spec, time_limit)
        except Exception as exc:  # noqa: BLE001 - a failed method is a benchmark outcome
            K, fields = None, {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
        row.update(fields, time=time.perf_counter() - t0)
        if K is not None:
            row.update(_verify(P, K, n_meas, n_con))
    row["warnings"] = [str(w.message)[:300] for w in caught][:3]
    return row


def _worker(connection) -> None:
    import mu_opt  # noqa: F401 - imported once per worker, before the first case is timed

    connection.send("ready")
    for case in iter(connection.recv, None):
        connection.send(run_case(**case))


class CaseRunner:
    """Runs cases one at a time in a worker process; a case over its limit or a crash costs a worker restart."""

    def __init__(self) -> None:
        for name in THREAD_VARIABLES:
            os.environ[name] = "1"
        self._context = multiprocessing.get_context("spawn")
        self._start()

    def _start(self) -> None:
        self._connection, child = self._context.Pipe()
        self._process = self._context.Process(target=_worker, args=(child,), daemon=True)
        self._process.start()
        child.close()
        try:
            ready = self._connection.poll(300) and self._connection.recv() == "ready"
        except EOFError:
            ready = False
        if not ready:
            raise RuntimeError(f"benchmark worker did not start (exit code {self._process.exitcode})")

    def _restart(self) -> None:
        self._process.kill()
        self._process.join()
        self._start()

    def run(self, case: dict, timeout: float) -> dict:
        t0 = time.perf_counter()
        self._connection.send(case)
        if self._connection.poll(timeout):
            try:
                return self._connection.recv()
            except EOFError:
                self._process.join()
                outcome = {"status": "crash", "error": f"worker died (exit code {self._process.exitcode})"}
        else:
            outcome = {"status": "timeout", "error": f"killed after {timeout:.0f} s"}
        self._restart()
        return dict(case_row(case), **outcome, time=time.perf_counter() - t0)

    def close(self) -> None:
        self._connection.send(None)
        self._process.join(10)
        if self._process.is_alive():
            self._process.kill()


def case_row(case: dict) -> dict:
    from problems.compleib import compleib_info

    info = compleib_info(case["problem"])
    return {"problem": case["problem"], **{k: info[k] for k in ("nx", "nw", "nu", "nz", "ny")},
            "method": case["method"]}


def _header(time_limit: float, sb10ad_timeout: float) -> dict:
    return {"machine": platform.platform(), "processor": platform.processor(), "python": platform.python_version(),
            "cpu_count": os.cpu_count(), "started": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
            "time_limit": time_limit, "hard_timeout": _hard_timeout(time_limit), "sb10ad_timeout": sb10ad_timeout,
            "threads": {name: "1" for name in THREAD_VARIABLES}, "cases": []}


def _hard_timeout(time_limit: float) -> float:
    return 2.0 * time_limit + 30.0


def _write_json(data: dict, out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(out)


def _progress(row: dict) -> str:
    gamma = row.get("gamma_verified")
    value = f"γ = {gamma:.6g}" if gamma is not None else " ".join((row.get("error") or "").split())[:100]
    return f"{row['problem']:>10} ({row['nx']:>3}) {row['method']:<15} {row['status']:<13} {value} " \
           f"[{row.get('time', float('nan')):.2f} s]"


def benchmark(names: list[str], methods: list[str], time_limit: float, sb10ad_timeout: float, out: Path,
              resume: bool) -> dict:
    """Run every (problem, method) case not already in ``out`` (with ``resume``), saving after each."""
    data = json.loads(out.read_text()) if resume and out.exists() else _header(time_limit, sb10ad_timeout)
    done = {(row["problem"], row["method"]) for row in data["cases"]}
    runner = CaseRunner()
    try:
        for name in names:
            for method in methods:
                if (name, method) in done:
                    continue
                case = {"problem": name, "method": method, "time_limit": time_limit}
                row = runner.run(case, sb10ad_timeout if method == "sb10ad" else _hard_timeout(time_limit))
                data["cases"].append(row)
                data["finished"] = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
                data["load_average"] = list(os.getloadavg())
                _write_json(data, out)
                print(_progress(row), flush=True)
    finally:
        runner.close()
    return data


def _grid(data: dict) -> tuple[list[str], list[str], dict]:
    """Problems (in run order), methods (in ``METHODS`` order) and the rows keyed by (problem, method)."""
    rows = {(r["problem"], r["method"]): r for r in data["cases"]}
    problems = list(dict.fromkeys(r["problem"] for r in data["cases"]))
    methods = [m for m in METHODS if any(r["method"] == m for r in data["cases"])]
    return problems, methods, rows


def _gamma(row: dict | None) -> float:
    """Verified γ of a stable loop, ``inf`` for anything else."""
    value = (row or {}).get("gamma_verified")
    return float(value) if value is not None and (row or {}).get("stable") else np.inf


def profile_costs(data: dict, tolerance: float) -> tuple[dict, dict]:
    """Per method, the verified γ and the wall time per problem (``inf`` = not solved), for the profiles.

    A time counts only where the verified γ is within ``1 + tolerance`` of the best verified γ on the problem.
    """
    problems, methods, rows = _grid(data)
    gammas = {m: np.array([_gamma(rows.get((p, m))) for p in problems]) for m in methods}
    best = np.min(np.vstack(list(gammas.values())), axis=0) if methods else np.zeros(0)
    times = {}
    for m in methods:
        wall = np.array([float(rows.get((p, m), {}).get("time") or np.inf) for p in problems])
        times[m] = np.where(np.isfinite(gammas[m]) & (gammas[m] <= best * (1 + tolerance)), wall, np.inf)
    return gammas, times


def profile_ratios(costs: dict) -> dict:
    """Dolan–Moré ratios r_{p,s} = t_{p,s} / min_s t_{p,s} (``inf`` where unsolved or solved by none)."""
    stacked = np.vstack(list(costs.values()))
    best = np.min(stacked, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return {m: np.where(np.isfinite(c) & np.isfinite(best), c / np.maximum(best, 1e-300), np.inf)
                for m, c in costs.items()}


def profile_curve(ratios: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """ρ_s(τ): the fraction of problems with r_{p,s} ≤ τ, shape ``(len(taus),)``."""
    if ratios.size == 0:
        return np.zeros_like(taus)
    return np.mean(ratios[None, :] <= taus[:, None], axis=1)


def plot_profiles(data: dict, path: Path, tolerance: float) -> None:
    """Both performance profiles side by side (γ left, time right), one curve per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gammas, times = profile_costs(data, tolerance)
    if not gammas:
        return
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    panels = ((axes[0], gammas, 10.0, "τ (verified γ / best verified γ)"),
              (axes[1], times, 1e3, f"τ (time / fastest time, γ within {100 * tolerance:g} % of best)"))
    for ax, costs, tau_max, label in panels:
        taus = np.logspace(0, np.log10(tau_max), 400)
        for k, (method, ratios) in enumerate(profile_ratios(costs).items()):
            ax.step(taus, profile_curve(ratios, taus), where="post", label=method, linewidth=1.6,
                    linestyle=LINESTYLES[k % len(LINESTYLES)])
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylim(0, 1.02)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("fraction of problems")
    n = len(next(iter(gammas.values())))
    axes[0].set_title(f"COMPleib H∞: verified γ ({n} problems)")
    axes[1].set_title("COMPleib H∞: wall time")
    axes[1].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_csv(data: dict, path: Path) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=FIELDS, extrasaction="ignore")
        writer.writeheader()
        for row in data["cases"]:
            writer.writerow({**row, "warnings": " | ".join(row.get("warnings") or [])})


def _relative(a, b) -> float | None:
    if a is None or b is None:
        return None
    return abs(a - b) / max(abs(a), abs(b), 1e-300)


def _summary_lines(data: dict, tolerance: float) -> list[str]:
    problems, methods, rows = _grid(data)
    gammas, times = profile_costs(data, tolerance)
    best = np.min(np.vstack(list(gammas.values())), axis=0) if methods else np.zeros(0)
    lines = ["| method | cases | verified stable | within 1 % of best γ | within tol., fastest | errors | time-outs "
             "| crashes | median time (s) | claim exceeded | max rel. diff verify/AB13DD |", "|" + "---|" * 11]
    fastest = np.min(np.vstack(list(times.values())), axis=0) if methods else np.zeros(0)
    for m in methods:
        method_rows = [rows[(p, m)] for p in problems if (p, m) in rows]
        statuses = [r["status"] for r in method_rows]
        solved_times = [r["time"] for r in method_rows if _gamma(r) < np.inf]
        exceeded = sum(1 for r in method_rows if _gamma(r) < np.inf and r.get("gamma_solver") is not None
                       and r["gamma_verified"] > r["gamma_solver"] * 1.001)
        diffs = [d for r in method_rows if (d := _relative(r.get("gamma_verified"), r.get("gamma_ab13dd"))) is not None]
        lines.append("| " + " | ".join([
            m, str(len(method_rows)), str(int(np.sum(np.isfinite(gammas[m])))),
            str(int(np.sum(np.isfinite(gammas[m]) & (gammas[m] <= best * 1.01)))), str(int(np.sum(np.isfinite(times[m]) & (times[m] <= fastest)))),
            str(statuses.count("error")), str(statuses.count("timeout")), str(statuses.count("crash")),
            f"{np.median(solved_times):.3g}" if solved_times else "—", str(exceeded),
            f"{max(diffs):.1e}" if diffs else "—"]) + " |")
    return lines


def _cell(row: dict | None) -> str:
    if row is None:
        return "—"
    if _gamma(row) < np.inf:
        flag = "" if row["status"] == "success" else f" [{row['status']}]"
        return f"{row['gamma_verified']:.5g} / {row['time']:.2f} s{flag}"
    if row.get("stable") is False:
        return f"unstable [{row['status']}]"
    return row["status"]


def _table_lines(data: dict) -> list[str]:
    problems, methods, rows = _grid(data)
    lines = ["| problem | nx | " + " | ".join(methods) + " |", "|" + "---|" * (len(methods) + 2)]
    for p in problems:
        nx = next(r["nx"] for (q, _), r in rows.items() if q == p)
        lines.append(f"| {p} | {nx} | " + " | ".join(_cell(rows.get((p, m))) for m in methods) + " |")
    return lines


def _error_lines(data: dict) -> list[str]:
    lines = ["| problem | method | status | message |", "|---|---|---|---|"]
    for r in data["cases"]:
        message = r.get("error") or r.get("verify_error")
        if message:
            text = " ".join(message.split()).replace("|", "\\|")[:220]
            lines.append(f"| {r['problem']} | {r['method']} | {r['status']} | {text} |")
    return lines


def markdown(data: dict, tolerance: float) -> str:
    """Summary per method, γ / time per problem and method, and every error message."""
    head = [f"# COMPleib H∞ benchmark ({len(data['cases'])} cases)", "",
            f"Run {data.get('started')} – {data.get('finished')} on {data.get('machine')} "
            f"({data.get('cpu_count')} CPUs, one case at a time, threads = 1), time limit {data.get('time_limit')} s "
            f"per case (worker killed after {data.get('hard_timeout')} s, SB10AD after {data.get('sb10ad_timeout')} s). "
            "Generated by "
            "`benchmarks/compleib_hinf.py`; cells are verified γ (mu_opt.verify_controller) / wall time of the "
            "synthesis call. Profile: `compleib_hinf_profile.png`.", "", "## Summary", ""]
    return "\n".join(head + _summary_lines(data, tolerance) + ["", "## Per problem", ""] + _table_lines(data)
                     + ["", "## Errors", ""] + _error_lines(data)) + "\n"


def write_reports(data: dict, out: Path, tolerance: float) -> None:
    """CSV, Markdown and the profile figure next to the JSON file ``out``."""
    write_csv(data, out.with_suffix(".csv"))
    out.with_suffix(".md").write_text(markdown(data, tolerance))
    plot_profiles(data, out.with_name(out.stem + "_profile.png"), tolerance)


def _names(args) -> list[str]:
    from problems.compleib import compleib_info, compleib_names

    names = args.names or compleib_names(hinf_only=True, max_states=args.max_states)
    return sorted(names, key=lambda n: compleib_info(n)["nx"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-states", type=int, default=40, help="largest plant (states) to include")
    parser.add_argument("--names", nargs="+", help="COMPleib problems to run (default: all H∞-defined ones)")
    parser.add_argument("--methods", nargs="+", choices=list(METHODS), default=list(METHODS))
    parser.add_argument("--time-limit", type=float, default=300.0, help="seconds per case")
    parser.add_argument("--sb10ad-timeout", type=float, default=30.0, help="seconds before SB10AD counts as hung")
    parser.add_argument("--profile-tolerance", type=float, default=0.05,
                        help="relative γ slack for a case to count as solved in the time profile")
    parser.add_argument("--resume", action="store_true", help="keep the cases already in --out, run the rest")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--report-from", type=Path, help="rewrite the CSV/Markdown/figure of a results file")
    args = parser.parse_args()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    if args.report_from:
        data = json.loads(args.report_from.read_text())
        write_reports(data, args.report_from, args.profile_tolerance)
        return
    data = benchmark(_names(args), args.methods, args.time_limit, args.sb10ad_timeout, args.out, args.resume)
    write_reports(data, args.out, args.profile_tolerance)
    print("\n".join(_summary_lines(data, args.profile_tolerance)))
    print(f"\nwrote {args.out} (+ .csv, .md, _profile.png)")


if __name__ == "__main__":
    main()
