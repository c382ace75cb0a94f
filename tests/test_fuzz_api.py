"""Random bad inputs against the public entry points and the CLI (issue 14): every case gives a ``MuOptError``
with a message or a valid result — no builtin exception from inside, no invalid input accepted, no hang.

The harness is ``benchmarks/fuzz_api.py`` (a larger budget: ``python benchmarks/fuzz_api.py --cases 1500``,
results in ``benchmarks/results/fuzz_api.json``).
"""

import importlib.util
import sys
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("fuzz_api", Path(__file__).parents[1] / "benchmarks" / "fuzz_api.py")
fuzz_api = sys.modules.setdefault("fuzz_api", importlib.util.module_from_spec(_spec))
_spec.loader.exec_module(fuzz_api)


@pytest.mark.parametrize("seed", [1, 2])
def test_random_bad_inputs_give_named_errors_or_valid_results(seed):
    records, counts = fuzz_api.run(150, seed=seed, time_limit=60)
    bad = [r for r in records if r["outcome"] not in ("ok", "error")]
    assert not bad, bad[:5]
    assert counts["error"] > 100                       # most mutations are invalid by construction
    assert {r["entry"] for r in records} == set(fuzz_api.ENTRIES) | set(fuzz_api.ENTRIES_WITH_FILES)


def test_the_harness_flags_an_accepted_invalid_input_and_a_raw_exception():
    def accepts():
        return 1

    def raises():
        raise KeyError("deep inside")

    silent = fuzz_api.classify(fuzz_api.Mutation("x", "accepts", True, accepts))
    raw = fuzz_api.classify(fuzz_api.Mutation("x", "raises", True, raises))
    hang = fuzz_api.classify(fuzz_api.Mutation("x", "sleeps", True, lambda: __import__("time").sleep(5)),
                             time_limit=0.2)
    assert (silent["outcome"], raw["outcome"], hang["outcome"]) == ("silent", "raw", "hang")
