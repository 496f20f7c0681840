"""pyjam.figures.tables: CSV and markdown output."""

import numpy as np
import pytest

from pyjam import figures as F


def test_thin_and_csv(tmp_path):
    a, b = F.thin(np.arange(12), np.arange(12.0) / 2, every=5)
    assert a.tolist() == [0, 5, 10] and b.tolist() == [0.0, 2.5, 5.0]
    path = F.write_csv(tmp_path / "x.csv", ["shape", "v", "k"], [("disk", 1 / 3, 2), {"shape": "dimer", "v": 2.0}])
    assert path.read_text().splitlines() == ["shape,v,k", "disk,0.333333,2", "dimer,2,"]


def test_pm_and_markdown_cells():
    assert F.pm(0.123456, 0.00123) == "0.123 ± 0.0012"
    assert F.pm(0.8382, 0.0005, decimals=4) == "0.8382 ± 0.0005"
    assert F.pm(1.5, float("nan")) == "1.5" and F.pm(float("nan"), 1.0) == "-" and F.pm(None, None) == "-"
    assert F.markdown_table(["a", "b"], [[1, "x"]]) == "| a | b |\n|---|---|\n| 1 | x |\n"


def test_onset_table_against_a_reference(tmp_path):
    ref = tmp_path / "ref.csv"
    ref.write_text("shape,alpha,phi_J_mean,phi_J_sem,z_J\ndisk,1,0.84,0.001,4.0\n")
    reference = F.read_onset_reference(ref)
    assert reference[("disk", 1.0)]["phi_J"] == 0.84 and np.isnan(reference[("disk", 1.0)]["z_J_sem"])
    rows = [{"shape": "disk", "alpha": 1.0, "n": 48, "count": 4, "failed": 0, "phi_J_mean": 0.842,
             "phi_J_sem": 0.001, "z_J_mean": 4.01, "z_J_sem": 0.02}]
    md = F.onset_markdown(rows, reference, "ref")
    assert "| disk | 1 | 48 | 4 | 0 | 0.84200 ± 0.00100 | 4.0100 ± 0.0200 | 0.84000 ± 0.00100 | +1.4 |" in md
    assert md.rstrip().endswith("| 4.0000 | +0.5 |")                 # no reference error: ours alone
    bad = tmp_path / "bad.csv"
    bad.write_text("shape,phi_J\ndisk,0.8\n")
    with pytest.raises(ValueError, match="needs shape and alpha"):
        F.read_onset_reference(bad)


def test_response_outputs_are_written_with_the_tag(tmp_path, capsys):
    rows = [{"shape": "ellipse", "alpha": 1.5, "n": 48, "seed": s, "dphi": d, "G": (1 + 0.1 * s) * d, "dz": d,
             "valid": True} for s in range(3) for d in (1e-3, 3e-3, 1e-2)]
    fits, means, slopes, paths = F.write_response_outputs(rows, None, "G", (1e-3, 1e-2), str(tmp_path), "fig5", "t",
                                                          n_boot=20)
    assert sorted(paths) == ["fits", "means", "slopes"]
    assert [p.split("/")[-1] for p in paths.values()] == ["fig5_fits_t.csv", "fig5_means_t.csv", "fig5_slopes_t.csv"]
    assert fits[0]["beta"] == pytest.approx(1.0, abs=1e-12) and len(means) == 3 and len(slopes) == 2
    F.print_fit_table(fits, "Shear modulus", "G0")
    out = capsys.readouterr().out
    assert "ellipse  1.500   48     3   3" in out and "G0(paper beta)" in out
    assert F.fit_markdown([], "G0") == "(nothing to fit)\n" and "| ellipse | 1.5 | 48 | 3 | 3 |" in \
        F.fit_markdown(fits, "G0")
    assert F.tagged("out", "fig5", "png") == "out/fig5.png" and F.tagged("out", "fig5", "png", "N480") == \
        "out/fig5_N480.png"
