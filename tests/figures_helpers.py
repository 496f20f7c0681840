"""Helpers of the figure tests (tests/figures/): the example scripts loaded by path, their CSV output."""
import csv
import importlib.util
import pathlib

EXAMPLES = pathlib.Path(__file__).resolve().parent.parent / "examples"


SHEAR_ARGS = ["--n-ellipse", "12", "--n-dimer", "12", "--seeds", "2", "--alphas", "1,1.5", "--gamma-max", "0.04",
              "-q"]


RESP_ARGS = ["--n-ellipse", "12", "--n-dimer", "12", "--seeds", "3", "--alphas-ellipse", "1.5", "--alphas-dimer",
             "1.5", "--bootstrap", "20", "-q"]


def script(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def csv_rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def run_plot_only(name, store, out, *extra):
    return script(name).main(["--store", str(store), "--out", str(out), "--plot-only", *SHEAR_ARGS, *extra])
