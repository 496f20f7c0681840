"""pyjam.figures.plotting: the shared panels."""

import warnings

from pyjam import figures as F


def test_an_empty_panel_says_so_instead_of_an_empty_legend():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2)
    a.plot([0, 1], [0, 1], label="1.5")
    with warnings.catch_warnings():
        warnings.simplefilter("error")                     # matplotlib warns on a legend without labels
        assert isinstance(F.legend_or_note(a, title="alpha"), matplotlib.legend.Legend)
        note = F.legend_or_note(b)
    assert isinstance(note, matplotlib.text.Text) and note.get_text() == "no runs in the store"
    assert b.get_legend() is None
    plt.close(fig)


def _rows():
    return [{"shape": shape, "alpha": alpha, "n": 48, "seed": s, "dphi": d, "G": (alpha - 0.9) * d, "dz": d ** 0.5,
             "valid": True} for shape, alpha in (("disk", 1.0), ("ellipse", 1.5), ("dimer", 1.5))
            for s in range(2) for d in (1e-3, 1e-2, 1e-1)]


def test_response_panels_draw_one_curve_per_series():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b, c) = plt.subplots(1, 3)
    rows = _rows()
    fits = F.response_fit_table(rows, "G", (1e-3, 1e-1), n_boot=5)
    F.plot_response(a, rows, "G", fits=fits)
    assert sorted(a.get_legend_handles_labels()[1]) == ["dimer 1.5", "disks (alpha = 1)", "ellipse 1.5"]
    assert len(a.lines) >= 3 + 3 and a.get_xscale() == "log"              # curves and their fit lines
    F.plot_response(b, rows, "G", collapse=0.44)
    assert b.get_legend_handles_labels()[1] == ["ellipse 1.5"]           # the collapse: ellipses only
    F.plot_local_slopes(c, rows, "dz", window=(1e-3, 1e-2))
    assert len(c.get_legend_handles_labels()[1]) == 3
    plt.close(fig)


def test_the_papers_colours():
    assert F.color(1.1) == "green" and F.color(1.1000000001) == "green" and F.color(1.7) is None
    assert set(F.MARKERS) >= {1.0, 1.5, 2.0}
