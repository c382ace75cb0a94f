"""COMPleib in the problem registry: shapes against the catalog, known data, the plant's channel partition.

Reference values: the dimensions (nx, nu, ny) of Leibfritz's COMPleib table (Tech. report, Univ. Trier, 2004)
and the A matrices of AC1 and HE1 as printed in COMPleib.m.
"""

import json
from importlib.resources import files

import numpy as np
import pytest

import mu_opt
from problems.compleib import (
    UnknownProblemError,
    compleib_data,
    compleib_info,
    compleib_names,
    compleib_plant,
    compleib_problem,
)

CATALOG = json.loads(files("problems").joinpath("data", "compleib.json").read_text(encoding="utf-8"))
ALL = compleib_names(hinf_only=False)

AC1_A = [[0, 0, 1.132, 0, -1],
         [0, -0.0538, -0.1712, 0, 0.0705],
         [0, 0, 0, 1, 0],
         [0, 0.0485, 0, -0.8556, -1.013],
         [0, -0.2909, 0, 1.0532, -0.6859]]
HE1_A = [[-0.0366, 0.0271, 0.0188, -0.4555],
         [0.0482, -1.01, 0.0024, -4.0208],
         [0.1002, 0.3681, -0.707, 1.42],
         [0, 0, 1, 0]]
TABLE = {"AC1": (5, 3, 3), "AC4": (4, 1, 2), "HE1": (4, 2, 1), "NN2": (2, 1, 1), "DIS1": (8, 4, 4),
         "EB1": (10, 1, 1), "CM1": (20, 1, 2)}


def test_every_problem_matches_the_catalog_shapes():
    assert len(ALL) == len(CATALOG["problems"]) == 117
    for name in ALL:
        e = CATALOG["problems"][name]
        nx, nw, nu, nz, ny = (e[k] for k in ("nx", "nw", "nu", "nz", "ny"))
        m = compleib_data(name)
        expected = [(nx, nx), (nx, nw), (nx, nu), (nz, nx), (ny, nx), (nz, nw), (nz, nu), (ny, nw)]
        assert [a.shape for a in m] == expected, name
        assert all(np.all(np.isfinite(a)) for a in m), name


def test_known_values_from_compleib_m():
    np.testing.assert_array_equal(compleib_data("AC1").A, AC1_A)
    np.testing.assert_array_equal(compleib_data("HE1").A, HE1_A)
    for name, (nx, nu, ny) in TABLE.items():
        info = compleib_info(name)
        assert (info["nx"], info["nu"], info["ny"]) == (nx, nu, ny), name


def test_name_filters():
    hinf = compleib_names()
    assert set(hinf) == {n for n, e in CATALOG["problems"].items() if e["hinf_defined"]}
    assert "AC5" not in hinf and "AC5" in ALL
    small = compleib_names(max_states=6)
    assert small and all(compleib_info(n)["nx"] <= 6 for n in small)
    assert ALL.index("AC2") < ALL.index("AC10")


def test_plant_channel_partition():
    P, n_meas, n_con = compleib_plant("HE1")
    m = compleib_data("HE1")
    parts = mu_opt.partition_plant(P, n_meas, n_con)
    assert (parts.n_w, parts.n_u, parts.n_z, parts.n_y) == (2, 2, 2, 1)
    np.testing.assert_array_equal(P.B, np.hstack([m.B1, m.B2]))
    np.testing.assert_array_equal(P.C, np.vstack([m.C1, m.C2]))
    np.testing.assert_array_equal(P.D[:2, :2], m.D11)
    np.testing.assert_array_equal(P.D[:2, 2:], m.D12)
    np.testing.assert_array_equal(P.D[2:, :2], m.D21)
    np.testing.assert_array_equal(P.D[2:, 2:], 0.0)
    assert P.input_labels[-1] == "u[1]" and P.output_labels[-1] == "y[0]"


def test_problem_through_the_registry():
    problem = mu_opt.get_problem("compleib:AC1")
    assert problem.name == "compleib:AC1" and "Leibfritz" in problem.source
    assert (problem.n_states, problem.n_meas, problem.n_con) == (5, 3, 3)
    assert problem.blocks.matrix_shape == (2, 3)
    assert compleib_problem("ac1").plant.nstates == 5
    assert not any(name.startswith("compleib") for name in mu_opt.list_problems())


def test_unknown_name_lists_close_matches():
    with pytest.raises(UnknownProblemError, match="close matches: AC1") as info:
        compleib_data("AC1O")
    assert isinstance(info.value, mu_opt.MuOptError) and isinstance(info.value, KeyError)
    with pytest.raises(KeyError, match="HE1"):
        mu_opt.get_problem("compleib:HE")
