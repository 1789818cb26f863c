"""The console side of long runs: a progress line with elapsed time and ETA, and waits on long work
(a compilation, a chunk of training) that a Ctrl-C ends at once."""
from __future__ import annotations

import os
import signal
import sys
import threading
import time


class Progress:
    """A one-line progress bar with elapsed time and ETA on stderr. The first chunk's time includes
    compiling: until a second chunk has run, the ETA is the bound it gives ("ETA <= ...")."""

    def __init__(self, total: int, label: str = "", stream=None, width: int = 30, start: int = 0):
        # sys.stderr looked up now, not at import: it may have been replaced since (tests, redirects)
        self.total, self.label, self.width = total, label, width
        self.stream = sys.stderr if stream is None else stream
        self.start = time.perf_counter()
        self.start_n = start
        self.first_done_at = None
        self.first_done_n = 0

    def update(self, done: int, extra: str = "") -> None:
        now = time.perf_counter()
        if self.first_done_at is None:
            self.first_done_at, self.first_done_n = now, done
        rate_n = done - self.first_done_n
        if rate_n > 0:
            eta = (now - self.first_done_at) / rate_n * (self.total - done)
            eta_s = f"ETA {eta:6.1f}s"
        elif done < self.total:
            bound = (now - self.start) / max(done - self.start_n, 1) * (self.total - done)
            eta_s = f"ETA <= {bound:.1f}s"
        else:
            eta_s = ""
        filled = int(self.width * done / max(self.total, 1))
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {done}/{self.total} it  {now - self.start:6.1f}s  {eta_s}  {extra}   ")
        if done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


# The name of `interruptibly`'s worker threads: `exit_status` looks for ones still running.
WORKER_THREAD = "cairl-jax-worker"


STATUS_WIDTH = 100  # a status line is padded to cover the progress line it replaces


def interruptibly(fn, *args, cancelled=None, status: str | None = None, stream=None):
    """fn(*args), run in a worker thread while this thread waits in short joins, raising
    KeyboardInterrupt as soon as `cancelled()` (e.g. set by a signal handler) is true. Python runs
    signal handlers only in the main thread between bytecodes, so without this a Ctrl-C during a
    compilation of minutes waits for it to end; abandoned work ends with its daemon thread (see
    `exit_status`). status: what the work is, shown on stderr (`stream`) with the seconds it has
    taken, from its second second on (each second on a terminal, every 10 s into a file), and once
    more when it ends."""
    box = {}

    def target():
        try:
            box["out"] = fn(*args)
        except BaseException as e:  # handed to the caller's thread
            box["error"] = e

    stream = sys.stderr if stream is None else stream
    every = 1.0 if getattr(stream, "isatty", lambda: False)() else 10.0  # a log file gets a line per 10 s
    worker = threading.Thread(target=target, daemon=True, name=WORKER_THREAD)
    start = shown = time.perf_counter()
    worker.start()
    while worker.is_alive():
        worker.join(0.1)
        if cancelled is not None and cancelled():
            raise KeyboardInterrupt
        now = time.perf_counter()
        if status is not None and now - shown >= (1.0 if shown == start else every):
            stream.write(f"\r{status}: {now - start:.0f} s".ljust(STATUS_WIDTH))
            stream.flush()
            shown = now
    if status is not None and shown > start:  # the line was shown: end it
        stream.write(f"\r{status}: done in {time.perf_counter() - start:.1f} s".ljust(STATUS_WIDTH) + "\n")
        stream.flush()
    if "error" in box:
        raise box["error"]
    return box["out"]


def exit_status(code: int) -> int:
    """A command's exit status, for `sys.exit(exit_status(main()))`. A command stopped by a signal
    (130, 143), or one whose interrupted `interruptibly` worker still runs, leaves with `os._exit`
    (output flushed, further signals ignored): finalising the interpreter while XLA still compiles or
    runs aborts it (exit 134, not `code`), and a second Ctrl-C in JAX's exit handlers prints a traceback."""
    interrupted = code in (128 + signal.SIGINT, 128 + signal.SIGTERM)
    if interrupted or any(t.name == WORKER_THREAD and t.is_alive() for t in threading.enumerate()):
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def command_status(main, argv=None) -> int:
    """main(argv)'s exit status, for a command's `sys.exit(command_status(main))`: a SIGINT or SIGTERM
    stops it at once with 130 or 143 and one line saying so, no traceback, whether it comes while
    making demos, compiling, training or evaluating, once or twice. Commands that
    train inside `rundir.RunDirectory`, whose own handlers stop after a chunk with a checkpoint; this
    one covers what comes before it (the set-up's checks compile too) and after."""
    received = []

    def on_signal(signum, frame):
        received.append(signum)
        if len(received) == 1:  # a second one while the first unwinds is only noted
            raise KeyboardInterrupt

    old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        code = main(argv)
    except KeyboardInterrupt:
        signum = received[0] if received else signal.SIGINT
        print(f"\n{signal.Signals(signum).name}: stopped", file=sys.stderr, flush=True)
        code = 128 + int(signum)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    return exit_status(code)
