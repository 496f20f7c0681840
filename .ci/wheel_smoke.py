"""Smoke test of an installed pyjam wheel (run by .ci/run in a fresh venv, from a scratch directory, with -P).

Checks that the package comes from the venv (not from a source tree), that its compiled core loaded the
libgfortran and libquadmath bundled in the wheel (``pyjam.libs/``, from auditwheel) and no system copy,
that a jam of 48 ellipses converges, and that the ``pyjam`` command answers ``--help``.
Exits non-zero with a message on the first failure.
"""
import os
import subprocess
import sys
import sysconfig


def fail(msg):
    sys.exit(f"wheel smoke test FAILED: {msg}")


site = os.path.realpath(sysconfig.get_paths()["purelib"])

import pyjam  # noqa: E402
import pyjam._core  # noqa: E402

pkg = os.path.realpath(os.path.dirname(pyjam.__file__))
if os.path.dirname(pkg) != site:
    fail(f"pyjam imported from {pkg}, not from the venv's site-packages {site}")
core = os.path.realpath(pyjam._core.__file__)
if os.path.dirname(core) != pkg or not core.endswith(".so"):
    fail(f"pyjam._core is {core}, not the compiled extension inside {pkg}")

# The shared objects this process actually mapped (what the dynamic loader chose, not what ldd predicts).
with open("/proc/self/maps") as fh:
    mapped = {line.split()[-1] for line in fh if "/" in line.split()[-1]}
libs_dir = os.path.join(site, "pyjam.libs")
for name in ("libgfortran", "libquadmath"):
    hits = sorted(p for p in mapped if os.path.basename(p).startswith(name))
    ours = [p for p in hits if os.path.dirname(os.path.realpath(p)) == libs_dir]
    if not ours:
        fail(f"{name} from {libs_dir} is not loaded (mapped: {hits})")
    # numpy and scipy bundle their own copies in site-packages/<pkg>.libs; a system copy means a broken repair
    system = [p for p in hits if not os.path.realpath(p).startswith(site + os.sep)]
    if system:
        fail(f"{name} loaded from the system: {system}")
    print(f"{name}: {', '.join(ours)} (bundled in the wheel)")

p = pyjam.jam("ellipse", 1.5, 48, seed=0)
r = p.jam_result
if not r.converged:
    fail(f"jam of 48 ellipses did not converge: {r}")
if not (0.7 < r.phi_J < 0.92):
    fail(f"jam of 48 ellipses gave phi_J = {r.phi_J}, outside (0.7, 0.92)")
print(f"pyjam {pyjam.__version__}: 48 ellipses, alpha 1.5, seed 0: phi_J = {r.phi_J:.4f}, z_J = {r.z_J:.3f}, "
      f"converged")

exe = os.path.join(os.path.dirname(sys.executable), "pyjam")
out = subprocess.run([exe, "--help"], capture_output=True, text=True)
if out.returncode != 0 or "jam" not in out.stdout:
    fail(f"`pyjam --help` exited {out.returncode}: {out.stdout}{out.stderr}")
print("pyjam --help: ok")
