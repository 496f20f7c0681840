"""pyjam.ensemble.grid: seed and value specs, and the grids of tasks, every parameter checked before anything runs."""

import warnings

import pytest

from pyjam import ensemble as ens


@pytest.mark.parametrize("spec, seeds", [
    ("0-3", [0, 1, 2, 3]), ("5", [5]), ("0,3,7", [0, 3, 7]), (" 0-2 , 9 ", [0, 1, 2, 9]),
    ("7-7", [7]), (range(3), [0, 1, 2]), (4, [4]), ([2, 1], [2, 1]),
])
def test_parse_seeds(spec, seeds):
    assert ens.parse_seeds(spec) == seeds


@pytest.mark.parametrize("spec, match", [
    ("", "empty"), ("3-1", "reversed"), ("-1", "non-negative"), ("a", "'a'"), ("1,,2", "non-negative"),
    ("1.5", "non-negative"), ("0-3,2", "repeated"), ([-1], "non-negative"), ([1.5], "non-negative"), ([], "no seeds"),
])
def test_parse_seeds_errors(spec, match):
    with pytest.raises(ValueError, match=match):
        ens.parse_seeds(spec)


def test_jam_grid_checks_everything_before_running():
    assert len(ens.jam_tasks(["ellipse", "dimer"], [1.1, 2.0], 24, "0-2")) == 12
    with pytest.raises(ValueError, match="alpha must be 1 for disks"):
        ens.jam_tasks("disk", [1.5], 24, "0")
    with pytest.raises(ValueError, match="divisible by 3"):
        ens.jam_tasks("ellipse", [1.5], 25, "0")
    with pytest.raises(ValueError, match="alpha"):
        ens.jam_tasks("dimer", [2.5], 24, "0")
    with pytest.raises(ValueError, match="shape"):
        ens.jam_tasks("square", [1.5], 24, "0")


def test_shear_options_are_checked_before_running():
    jam = ens.jam_tasks("disk", [1.0], 24, "1")
    with pytest.raises(ValueError, match="unknown shear option"):
        ens.shear_tasks(jam, stress="love")
    with pytest.raises(ValueError, match="unknown minimize option"):
        ens.shear_tasks(jam, minimize_options={"rules": "energy"})
    with pytest.raises(ValueError, match="chunk_steps"):
        ens.shear_tasks(jam, chunk_steps=0)
    with pytest.raises(ValueError, match="dgamma"):
        ens.shear_tasks(jam, dgamma=0.0)
    with pytest.raises(ValueError, match="keep_packings"):
        ens.shear_tasks(ens.ladder_tasks(jam, [1e-3]))


def test_shear_study_grid():
    tasks = ens.shear_study_tasks(["ellipse", "dimer"], [1.0, 1.5], {"ellipse": 48, "dimer": 24}, "1-2",
                                  [1e-1, 1e-3], gamma_max=0.5)
    kinds = [t.kind for t in tasks]
    assert kinds.count("jam") == 6 and kinds.count("ladder") == 12 and kinds.count("shear") == 12   # disks once
    jams = {t.key: t for t in tasks if t.kind == "jam"}
    assert sorted({(t.params["shape"], t.params["n"]) for t in jams.values()}) == \
        [("dimer", 24), ("disk", 48), ("ellipse", 48)]
    ladders = {t.key: t for t in tasks if t.kind == "ladder"}
    for t in tasks:
        if t.kind == "shear":
            lad = ladders[t.source.split("/")[0]]   # love only when asked, as `pyjam shear --love`
            assert t.params.get("love", False) == (jams[lad.source].params["shape"] == "dimer")
    assert len({t.key for t in tasks}) == len(tasks)


def test_a_huge_seed_range_is_refused_before_it_is_expanded():
    """`pyjam jam --seeds 0-1000000000` grew to 11.5 GB before anything ran (parse_seeds("0-100000000") took
    over a minute: the list, then a quadratic duplicate check). Now a range is counted before it is expanded."""
    with pytest.raises(ValueError, match=r"1,000,000,001 seeds, more than MAX_SEEDS = 100,000"):
        ens.parse_seeds("0-1000000000")
    with pytest.raises(ValueError, match="more than MAX_SEEDS"):
        ens.parse_seeds("0-50000,60000-110000")
    with pytest.raises(ValueError, match="more than MAX_SEEDS"):
        ens.parse_seeds(range(10 ** 12))                        # a range is measured, not listed
    assert len(ens.parse_seeds(f"0-{ens.grid.MAX_SEEDS - 1}")) == ens.grid.MAX_SEEDS   # duplicates checked in O(n)
    with pytest.raises(ValueError, match=r"repeated seed\(s\) \[5, 6, 7\]"):
        ens.parse_seeds("0-7,5-9")
    with pytest.raises(ValueError, match=r"repeated seed\(s\) \[3\]"):
        ens.parse_seeds("3,0-2,3")
    assert ens.parse_seeds(f"{2 ** 64}-{2 ** 64 + 1}") == [2 ** 64, 2 ** 64 + 1]     # counted, not bounded in value


def test_a_huge_value_spec_is_refused_before_it_is_allocated():
    """`pyjam ladder --dphis 1e-7:1e-1:1000000000` was a MemoryError traceback (a 6e9-value logspace)."""
    with pytest.raises(ValueError, match=r"6,000,000,001 values, more than MAX_VALUES"):
        ens.parse_floats("1e-7:1e-1:1000000000", "--dphis")
    assert len(ens.parse_floats("1e-7:1e-1:4")) == 25
    with pytest.raises(ValueError, match="0 < LO < HI"):
        ens.parse_floats("1e-7:inf:4")


@pytest.mark.parametrize("kw, match", [
    ({"alphas": [1e9]}, r"n = 12 is too small for a periodic box.*need n >= 7\d{9}"),
    ({"alphas": [1e308]}, "alpha = 1e\\+308 is too large"),      # was stored as "cannot convert float NaN to integer"
    ({"n": 3}, "n = 3 is too small for a periodic box.*need n >= 12"),
    ({"vtol": 1.0}, "vtol must be in"),
    ({"max_protocol_steps": 0}, "max_protocol_steps"),
    ({"method": "bogus"}, "method must be one of"),
    ({"dphi": 2.0}, "dphi must be in"),
    ({"pw_tol": -1.0}, "pw_tol"),
    ({"bogus": 1}, "unknown jam option"),
    ({"sizes": [1.0]}, "cannot be a task parameter"),
])
def test_jam_parameters_that_failed_only_when_the_task_ran_are_refused_by_the_grid(kw, match):
    """These ran and were stored as failures (a rerun skipped them; the command line exited 1, not 2)."""
    kw = {"alphas": [1.5], "n": 12, **kw}
    with pytest.raises(ValueError, match=match):
        ens.jam_tasks("ellipse", kw.pop("alphas"), kw.pop("n"), "0", **kw)


@pytest.mark.parametrize("kw, match", [
    ({"ftol": 0.0}, "ftol must be positive"), ({"ftol": -1.0}, "ftol must be positive"),
    ({"dphis": [1e9]}, r"dphis must be in \(0, 1\)"), ({"dphis": [-1e-3]}, r"dphis must be in \(0, 1\)"),
    ({"dphis": [1e-3, 1e-3]}, "repeated"), ({"dphis": []}, "no values"),
    ({"max_ratio": 1.0}, "max_ratio must exceed 1"), ({"method": "bogus"}, "method must be one of"),
    ({"phi_j": 2.0}, "phi_j must be in"), ({"max_steps": 0}, "max_steps"),
    ({"shear_modulus": {"bogus": 1}}, "unknown shear_modulus option"), ({"bogus": 1}, "unknown ladder option"),
])
def test_ladder_parameters_are_checked_by_the_grid(kw, match):
    jam = ens.jam_tasks("disk", [1.0], 12, "0")
    kw = {"dphis": [1e-3], **kw}
    with pytest.raises(ValueError, match=match):
        ens.ladder_tasks(jam, kw.pop("dphis"), **kw)


def test_compress_and_shear_tasks_check_their_compressions():
    jam = ens.jam_tasks("disk", [1.0], 12, "0")
    with pytest.raises(ValueError, match=r"dphis must be in \(0, 1\)"):
        ens.compress_tasks(jam, [1e9])
    with pytest.raises(ValueError, match=r"dphis must be in \(0, 1\)"):
        ens.shear_tasks(jam, dphi=1e9)
    with pytest.raises(ValueError, match="dphi must be >= 0"):
        ens.shear_tasks(jam, dphi=-1e-3)
    with pytest.raises(ValueError, match="MAX_SHEAR_STEPS"):
        ens.shear_tasks(jam, gamma_max=1e9)
    with pytest.raises(ValueError, match="MAX_SHEAR_STEPS"):
        ens.shear_tasks(jam, dgamma=1e-12)
    with pytest.raises(ValueError, match="less than half a step"):
        ens.shear_tasks(jam, dgamma=0.5, gamma_max=0.1)
    with pytest.raises(ValueError, match="method must be one of"):
        ens.shear_tasks(jam, method="bogus")


def test_the_old_name_minimize_is_minimize_options():
    jam = ens.jam_tasks("dimer", [1.5], 12, "0")
    new = ens.shear_tasks(jam, method="cg", minimize_options={"rule": "energy"})
    with pytest.warns(DeprecationWarning, match="'minimize' is deprecated; use 'minimize_options'"):
        old = ens.shear_tasks(jam, method="cg", minimize={"rule": "energy"})
    assert [t.key for t in old] == [t.key for t in new] and new[0].params["minimize_options"] == {"rule": "energy"}
    assert "minimize" not in new[0].params
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ens.resolve_params("shear", {"minimize": {"rule": "energy"}, "method": "cg"}) == \
            ens.resolve_params("shear", {"minimize_options": {"rule": "energy"}, "method": "cg"})
    with pytest.raises(ValueError, match="give minimize_options only"):
        ens.resolve_params("shear", {"minimize": {}, "minimize_options": {}})
