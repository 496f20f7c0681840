"""What the figure scripts (``examples/fig*.py``) share, one room per role:

- :mod:`~pyjam.figures.study`: the studies' grids (:class:`ShearSpec`, :class:`ResponseSpec`) and the
  read-only queries of a result store (:func:`jam_table`, :func:`ladder_rows`, :func:`shear_runs`);
- :mod:`~pyjam.figures.stats`: means and standard errors over seeds, mean curves, power-law fits with
  bootstrap errors (:func:`scipy.stats.bootstrap`, :func:`numpy.polyfit`), local slopes;
- :mod:`~pyjam.figures.tables`: CSV and markdown output;
- :mod:`~pyjam.figures.plotting`: colours, markers and the shared panels (matplotlib);
- :mod:`~pyjam.figures.scripts`: the scripts' command line and running a grid into its store.

A script imports the package (``from pyjam import figures as F``) and uses the names below.
"""
from .stats import (PAPER_RESPONSE, REL_FLOOR, SCALING_WINDOW, amplitude_law, column_stats, ensemble_yield_stress,
                    in_sigma, local_slopes, mean_curve, mean_sem, power_fit, response_fit_table, rung_means, run_cost,
                    seed_matrix, series_of, slope_rows, weighted_line)
from .study import (RESPONSE_FULL, RESPONSE_QUICK, SHEAR_FULL, SHEAR_QUICK, ResponseSpec, ShearSpec, by_alpha,
                    contact_change, jam_table, labels_of, ladder_rows, records_by_key, resolved, response_grid, series,
                    shear_runs, shear_study, sheared_onset)
from .tables import (CSV_EVERY, fit_markdown, markdown_table, onset_markdown, pm, print_fit_table, read_onset_reference,
                     tagged, thin, write_csv, write_response_outputs)
from .plotting import ALPHA_COLORS, MARKERS, color, legend_or_note, plot_local_slopes, plot_response, slope_guides
from .scripts import (add_response_args, add_shear_args, figure_parser, finish_args, out_path, response_data,
                      response_main, response_spec, run_into, shear_spec)

__all__ = ["ShearSpec", "SHEAR_QUICK", "SHEAR_FULL", "shear_study", "ResponseSpec", "RESPONSE_QUICK", "RESPONSE_FULL",
           "series", "response_grid", "records_by_key", "resolved", "labels_of", "jam_table", "contact_change",
           "ladder_rows", "shear_runs", "by_alpha", "sheared_onset",
           "mean_sem", "column_stats", "seed_matrix", "series_of", "mean_curve", "ensemble_yield_stress", "run_cost",
           "weighted_line", "REL_FLOOR", "power_fit", "local_slopes", "in_sigma", "PAPER_RESPONSE", "SCALING_WINDOW",
           "rung_means", "slope_rows", "response_fit_table", "amplitude_law",
           "CSV_EVERY", "thin", "write_csv", "tagged", "pm", "markdown_table", "fit_markdown", "onset_markdown",
           "read_onset_reference", "print_fit_table", "write_response_outputs",
           "ALPHA_COLORS", "color", "MARKERS", "legend_or_note", "plot_response", "plot_local_slopes", "slope_guides",
           "figure_parser", "out_path", "finish_args", "run_into", "add_response_args", "response_spec",
           "response_data", "response_main", "add_shear_args", "shear_spec"]
