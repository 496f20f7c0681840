"""Progress of a run: a tqdm bar on a terminal, plain lines in a log, one result line per task.

Progress (the bar, per-task detail of long tasks) goes to ``stream``
(stderr); the result of each task, formatted by ``format_result``, goes to
``out`` (stdout), so that ``pyjam jam ... > results.txt`` keeps the results
and drops the bar. When ``stream`` is not a terminal there are no carriage
returns or escape codes: one line per finished task (with rate and ETA) and
at most one detail line per task every ``detail_every`` seconds.
"""
from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


def _isatty(stream):
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _hms(seconds):
    if seconds != seconds or seconds == float("inf"):
        return "?"
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    """Progress reporter for :func:`pyjam.ensemble.run`.

    Parameters
    ----------
    label : str
        Shown in front of the bar.
    format_result : callable, optional
        ``format_result(task, result) -> str or None``: the line printed to
        ``out`` when a task finishes.
    quiet : bool
        No progress output at all (result lines still go to ``out``).
    stream, out : file-like
        Progress (default stderr) and results (default stdout).
    tty : bool, optional
        Force the terminal (a tqdm bar, if tqdm is installed) or the plain mode;
        default: ``stream.isatty()``.
    detail_every : float
        Seconds between two plain detail lines of one running task.
    """

    def __init__(self, label="tasks", *, format_result=None, quiet=False, stream=None, out=None, tty=None,
                 detail_every=30.0):
        self.label = label
        self.format_result = format_result
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.out = out if out is not None else sys.stdout
        self.tty = _isatty(self.stream) if tty is None else bool(tty)
        self.detail_every = float(detail_every)
        self._bar = None
        self._last_detail = {}
        self.total = self.done = self.already = 0
        self.failures = []

    def start(self, total, already):
        """Begin: ``total`` tasks, ``already`` of them in the store."""
        self.total, self.already, self.done = total, already, 0
        self.t0 = time.perf_counter()
        todo = total - already
        if self.quiet:
            return
        tqdm = None
        if self.tty:
            try:
                from tqdm import tqdm
            except ImportError:            # optional: without it, plain lines on a terminal too
                tqdm = None
        if tqdm is not None:
            self._bar = tqdm(total=todo, desc=self.label, file=self.stream, unit="task", dynamic_ncols=True,
                             smoothing=0.1)
            if already:
                self._bar.write(f"{self.label}: {already} of {total} task(s) already in the store, {todo} to run",
                                file=self.stream)
        else:
            self._line(f"{self.label}: {total} task(s), {already} already in the store, {todo} to run")

    def _line(self, text):
        self.stream.write(text + "\n")
        self.stream.flush()

    def detail(self, task, text):
        """Show a running task's progress line (at most every ``detail_every`` seconds per task)."""
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.set_postfix_str(f"{task.label()}: {text}", refresh=True)
            return
        now = time.perf_counter()
        if now - self._last_detail.get(task.key, self.t0) >= self.detail_every:
            self._last_detail[task.key] = now
            self._line(f"  ... {task.label()}: {text}")

    def task_done(self, task, result):
        """Count a finished task; print its result line and the rate and ETA."""
        self.done += 1
        self._last_detail.pop(task.key, None)
        if not result.ok:
            self.failures.append((task, result.outcome.message))
        line = self.format_result(task, result) if self.format_result else None
        if line:
            if self._bar is not None and _isatty(self.out):
                self._bar.write(line, file=self.out)
            else:
                self.out.write(line + "\n")
                self.out.flush()
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.update(1)
            return
        todo = self.total - self.already
        el = time.perf_counter() - self.t0
        rate = self.done / el if el > 0 else float("nan")
        eta = (todo - self.done) / rate if rate > 0 else float("nan")
        status = "ok" if result.ok else "FAILED"
        wt = result.provenance.get("wall_time")
        self._line(f"[{self.done}/{todo}] {task.label()}: {status}"
                   + (f" {wt:.1f}s" if isinstance(wt, float) else "")
                   + f"  ({rate * 60:.3g} tasks/min, elapsed {_hms(el)}, ETA {_hms(eta)})")

    def close(self, summary):
        """End the bar or the lines."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
