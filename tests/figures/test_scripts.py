"""pyjam.figures.scripts: the figure scripts' command line and running a grid into its store."""

import os

import pytest

from pyjam import figures as F


def _parse(argv, default_store="shear", shear=True):
    ap = F.figure_parser("Fig. 7 of the paper.\n\nmore text", default_store)
    (F.add_shear_args if shear else F.add_response_args)(ap)
    return ap.parse_args(argv)


def test_every_script_takes_the_same_options(tmp_path):
    args = _parse([])
    assert (args.full, args.plot_only, args.serial, args.workers, args.dask, args.quiet, args.tag) == \
        (False, False, False, 2, None, False, "")
    args = _parse(["--out", str(tmp_path / "o"), "--full"])
    F.finish_args(args)
    assert args.store == os.path.join("examples", "out", "shear_full.h5") and (tmp_path / "o").is_dir()
    args = F.finish_args(_parse(["--out", str(tmp_path / "o"), "--store", str(tmp_path / "d" / "s.h5"), "--tag",
                                 "N480"]))
    assert (tmp_path / "d").is_dir() and F.out_path(args, "fig7", "png") == str(tmp_path / "o" / "fig7_N480.png")


def test_the_grid_options_replace_the_spec():
    spec = F.shear_spec(_parse(["--seeds", "2", "--alphas", "1,1.5", "--gamma-max", "0.04"]))
    assert (spec.seeds, spec.alphas, spec.gamma_max, spec.n_ellipse) == ((1, 2), (1.0, 1.5), 0.04, 48)
    assert F.shear_spec(_parse(["--full"]), gamma_max=0.3).gamma_max == 0.3
    r = F.response_spec(_parse(["--seeds", "3", "--alphas-ellipse", "1.5", "--fit", "1e-4,1e-2"], "response", False))
    assert (r.seeds, r.alphas_ellipse, r.fit) == (3, (1.5,), (1e-4, 1e-2)) and r.dphis()[0] == pytest.approx(1e-5)
    with pytest.raises(SystemExit, match="--fit needs lo,hi"):
        F.response_spec(_parse(["--fit", "1e-3"], "response", False))


def test_plot_only_computes_nothing_and_needs_its_store(tmp_path, capsys):
    args = F.finish_args(_parse(["--plot-only", "--store", str(tmp_path / "none.h5"), "--out", str(tmp_path)]))
    with pytest.raises(SystemExit, match="no such store"):
        F.run_into(F.shear_study(F.shear_spec(args)), args, "fig7")
    (tmp_path / "none.h5").write_bytes(b"")
    assert F.run_into(["not even a task"], args, "fig7") is None
    assert "--plot-only: nothing computed" in capsys.readouterr().out
