"""Fixed-structure H∞ synthesis (``mu_opt.hinfstruct``) on COMPleib problems (issue 12, part 1).

Cases: static output feedback (``Gain``) on AC15, HE4, AC4, NN2, HE1 against the published hinfstruct / HIFOO
values; ``StateSpace`` of order 1 and 2 (γ must not increase with the order); full order against
``mu_opt.hinfsyn``. Every γ is the exact closed-loop norm reported by hinfstruct and is cross-checked with
SLICOT AB13DD (``control.linfnorm``) on the state-space closed loop. Writes
``benchmarks/results/fixed_order.{json,md}`` and prints the table.

    python benchmarks/fixed_order.py [--quick] [--processes 2]

Seconds are wall-clock on a shared 2-core machine with the cases run two at a time: read them as an order of
magnitude.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import platform
import time
import warnings
from pathlib import Path

import control

import mu_opt
from mu_opt import tunable
from problems.compleib import compleib_plant

RESULTS = Path(__file__).parent / "results"

PUBLISHED_STATIC = {"AC15": (15.2, 15.29), "HE4": (22.8, 22.84)}
"""(hinfstruct, HIFOO) static output-feedback γ: Apkarian & Noll, IEEE TAC 51(1), 2006; Burke, Henrion, Lewis,
Overton, IFAC ROCOND 2006 (HIFOO)."""

RECALLED_STATIC = {"AC4": 0.9355, "NN2": 2.2216, "HE1": 0.1539}
"""Static values of the COMPleib tables of the same literature as recalled, not re-checked against a paper."""

CASES = [("HE4", "gain"), ("AC15", "gain"), ("AC4", "gain"), ("NN2", "gain"), ("HE1", "gain"),
         ("AC4", 1), ("AC4", 2), ("NN2", 1), ("NN2", 2), ("HE1", 1), ("AC4", "full"), ("NN2", "full")]
QUICK = [("AC4", "gain"), ("NN2", "gain"), ("AC4", 1), ("AC4", "full")]


def _structure(kind, P, n_meas, n_con):
    if kind == "gain":
        return tunable.Gain(n_con, n_meas)
    order = P.nstates if kind == "full" else int(kind)
    return tunable.StateSpace(order, n_con, n_meas)


def run_case(name: str, kind) -> dict:
    P, n_meas, n_con = compleib_plant(name)
    began = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = mu_opt.hinfstruct(P, n_meas, n_con, _structure(kind, P, n_meas, n_con))
    seconds = time.perf_counter() - began
    row = {"problem": name, "structure": str(kind), "gamma": result.gamma, "gamma_grid": result.gamma_grid,
           "status": str(result.status), "seconds": seconds,
           "starts": [{"kind": s.kind, "gamma": s.gamma, "iterations": s.iterations, "rounds": s.rounds,
                       "converged": s.converged, "seconds": s.time, "message": s.message} for s in result.starts]}
    if result.controller is not None:
        closed = mu_opt.lower_lft(P, result.controller, n_meas, n_con)
        row["gamma_ab13dd"] = float(control.linfnorm(closed)[0])
    if kind == "full":
        row["gamma_hinfsyn"] = float(mu_opt.hinfsyn(P, n_meas, n_con).gamma)
    if kind == "gain" and name in PUBLISHED_STATIC:
        row["published_hinfstruct"], row["published_hifoo"] = PUBLISHED_STATIC[name]
    if kind == "gain" and name in RECALLED_STATIC:
        row["recalled_static"] = RECALLED_STATIC[name]
    return row


def _run(case) -> dict:
    return run_case(*case)


def _markdown(rows) -> str:
    lines = ["| problem | structure | γ (exact) | γ AB13DD | grid value | reference | status | s | time per start (s) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        ref = (f"{r['published_hinfstruct']} / {r['published_hifoo']} (hinfstruct / HIFOO)"
               if "published_hinfstruct" in r and r["problem"] in PUBLISHED_STATIC else
               f"{RECALLED_STATIC[r['problem']]} (recalled, unverified)"
               if r["structure"] == "gain" and r["problem"] in RECALLED_STATIC else
               f"{r['gamma_hinfsyn']:.5g} (hinfsyn)" if "gamma_hinfsyn" in r else "")
        per = ", ".join(f"{s['kind']} {s['seconds']:.1f}" for s in r["starts"])
        lines.append(f"| {r['problem']} | {r['structure']} | {r['gamma']:.5g} | {r.get('gamma_ab13dd', float('nan')):.5g} "
                     f"| {r['gamma_grid']:.5g} | {ref} | {r['status']} | {r['seconds']:.1f} | {per} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="four small cases only")
    parser.add_argument("--processes", type=int, default=2, help="cases run in parallel (default 2)")
    parser.add_argument("--render", action="store_true", help="only rewrite the .md table from the .json")
    args = parser.parse_args()
    if args.render:
        rows = json.loads((RESULTS / "fixed_order.json").read_text())["rows"]
        _write_markdown(rows)
        return
    rows = []
    with multiprocessing.Pool(args.processes) as pool:
        for row in pool.imap(_run, QUICK if args.quick else CASES):
            rows.append(row)
            print(f"{row['problem']:5s} {row['structure']:5s} γ = {row['gamma']:.5g} ({row['status']}, "
                  f"{row['seconds']:.1f} s)", flush=True)
    RESULTS.mkdir(exist_ok=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(), "casadi": __import__("casadi").__version__}
    (RESULTS / "fixed_order.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1, default=float))
    _write_markdown(rows)


def _write_markdown(rows) -> None:
    for row in rows:
        if row["problem"] in RECALLED_STATIC:
            row.pop("published_hinfstruct", None)
            row.pop("published_hifoo", None)
    table = _markdown(rows)
    (RESULTS / "fixed_order.md").write_text("# Fixed-structure H∞ on COMPleib (benchmarks/fixed_order.py)\n\n" + table)
    print(table)


if __name__ == "__main__":
    main()
