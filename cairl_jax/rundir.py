"""A run directory while it is made, shared by every command that trains (a learner's run, an
expert's): where it lives, how a signal stops it, when it checkpoints, and what is kept
when it fails.

    with RunDirectory(final_dir, resume_hint) as rd:
        rd.open_store()
        ... multiseed.train_seeds(..., after_chunk=rd.after_chunk(...), cancelled=rd.cancelled)
        code = rd.stopped_early()   # a signal or a NaN: the checkpoint is kept, nothing evaluated
        if code is not None: return code
        rd.stop_at_once()    # evaluating and writing: a signal stops at once
        ... console.interruptibly(evaluate, ..., cancelled=rd.cancelled)
        rd.finish()          # <out>/.<name>.partial -> <out>/<name>
    if rd.exit_code is not None: return rd.exit_code

Until `finish()` the files are in `<out>/.<name>.partial`. SIGINT / SIGTERM stop after the current
chunk, with a checkpoint; while nothing has trained yet (demos, compilation), after training
(`stop_at_once`: evaluation, rendering, writing) or at a second signal they stop at once (`cancelled()`
is what `console.interruptibly` polls, and `finish` refuses to rename a cancelled run). Leaving with an exception
removes the directory if no checkpoint was saved, else keeps it and prints how to resume; a
KeyboardInterrupt leaves the `with` block with `exit_code` 128 + the signal's number.
"""
from __future__ import annotations

import os
import shutil
import signal
import sys
import time

NONFINITE_EXIT = 3  # a metric or the state became NaN/Inf
LOCK = ".lock"  # in the .partial directory: the pid of the process training in it


class RunInUse(RuntimeError):
    """The run directory is held by another live process."""


def lock_holder(work_dir: str) -> int | None:
    """The pid of another live process holding `work_dir`'s lock; None where there is no lock or
    its process has ended (a run killed without cleaning up leaves a stale one)."""
    try:
        with open(os.path.join(work_dir, LOCK)) as f:
            pid = int(f.read().strip())
    except (OSError, ValueError):
        return None
    if pid == os.getpid():
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return None
    except PermissionError:  # alive, another user's
        pass
    return pid


def partial_dir(final_dir: str) -> str:
    """<out>/.<name>.partial: where the run directory <out>/<name> is made."""
    return os.path.join(os.path.dirname(final_dir), f".{os.path.basename(final_dir)}.partial")


class RunDirectory:
    """Host-side control of one training run's directory (see the module docstring)."""

    def __init__(self, final_dir: str, resume_hint: str | None = None, resuming: bool = False):
        self.final_dir = final_dir
        self.work_dir = partial_dir(final_dir)
        self.ckpt_dir = os.path.join(self.work_dir, "checkpoints")
        self.resume_hint = resume_hint
        self.resuming = resuming
        self.started = time.perf_counter()  # --time-budget counts from here (demos and compilation included)
        self.store = None
        self.signal = None        # the first SIGINT / SIGTERM received
        self.abort = False        # stop at once (raised by `console.interruptibly`'s wait)
        self.trained = False      # a chunk has finished in this process: compilation is over
        self.at_once = False      # training is over: a signal stops at once
        self.saved = resuming     # a checkpoint exists that is worth keeping the directory for
        self.nonfinite = None     # what became NaN/Inf, and when
        self.done = 0             # iterations finished and accepted
        self.exit_code = None
        self._old_handlers = {}
        holder = lock_holder(self.work_dir)
        if holder is not None:
            raise RunInUse(f"{self.work_dir} is in use by process {holder}, another run training in it")
        if not resuming:
            shutil.rmtree(self.work_dir, ignore_errors=True)
            try:
                os.makedirs(self.work_dir)
            except FileExistsError:  # another run made it since
                raise RunInUse(f"{self.work_dir} was just made by another run") from None
        self._lock()

    def _lock(self) -> None:
        path = os.path.join(self.work_dir, LOCK)
        if os.path.exists(path):  # stale: lock_holder found its process gone
            os.remove(path)
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            raise RunInUse(f"{self.work_dir} was just taken by another run") from None
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))

    def _unlock(self) -> None:
        try:
            os.remove(os.path.join(self.work_dir, LOCK))
        except OSError:
            pass

    def cancelled(self) -> bool:
        return self.abort

    def _on_signal(self, signum, frame):
        if self.signal is not None or not self.trained or self.at_once:  # a second one, compiling or evaluating
            self.signal, self.abort = self.signal or signum, True
            print(f"\n{signal.Signals(signum).name}: stopping now", file=sys.stderr, flush=True)
            return
        self.signal = signum
        print(f"\n{signal.Signals(signum).name}: stopping after the current chunk (again to stop at once)",
              file=sys.stderr, flush=True)

    def __enter__(self):
        self._old_handlers = {sig: signal.signal(sig, self._on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
        return self

    def stop_at_once(self) -> None:
        """Training is over: from here on a signal stops the run at once (`cancelled()`), the directory
        and its last checkpoint kept; a resume trains no further and evaluates and writes again."""
        self.at_once = True

    def restore_signals(self) -> None:
        """The handlers from before the `with` block."""
        for sig, handler in self._old_handlers.items():
            signal.signal(sig, handler)
        self._old_handlers = {}

    def __exit__(self, kind, error, tb):
        self.restore_signals()
        if self.store is not None:
            self.store.close()
        self._unlock()
        if error is None:
            return False
        interrupted = isinstance(error, KeyboardInterrupt)
        if not self.saved:
            shutil.rmtree(self.work_dir, ignore_errors=True)  # nothing worth keeping yet
            if interrupted:
                print("interrupted before the first checkpoint: nothing was kept", file=sys.stderr)
        else:
            hint = f"; resume with: {self.resume_hint}" if self.resume_hint else ""
            print(f"{type(error).__name__}: run directory kept in {self.work_dir} (checkpoints in "
                  f"{self.ckpt_dir}){hint}", file=sys.stderr)
        if interrupted:
            self.exit_code = 128 + (self.signal or signal.SIGINT)
        return interrupted

    def open_store(self, create: bool = True):
        """The checkpoint store in <work dir>/checkpoints (kept open until the block ends)."""
        from cairl_jax.checkpoint import CheckpointStore  # orbax: only when a run checkpoints

        if self.store is None:
            self.store = CheckpointStore(self.ckpt_dir, create=create)
        return self.store

    def save(self, step: int, states, meta: dict) -> None:
        self.store.save(step, states, meta)
        self.saved = True

    def after_chunk(self, meta: dict, num_iterations: int, chunk: int, checkpoint_every: int,
                    time_budget: float | None, on_finite=None):
        """`multiseed.train_seeds`'s after_chunk: stops on a non-finite metric or state (that state is not
        saved: the last finite checkpoint stays), on a signal or past `time_budget` seconds; checkpoints
        every `checkpoint_every` chunks, at the end and whenever it stops. on_finite(done, states,
        metrics), if given, sees every accepted chunk first."""
        from cairl_jax.checkpoint import find_nonfinite  # orbax: only when a run trains

        def after_chunk(done, states, metrics):
            problem = find_nonfinite(metrics, states, done - next(iter(metrics.values())).shape[1])
            if problem is not None:
                self.nonfinite = problem
                return True
            self.done, self.trained = done, True
            if on_finite is not None:
                on_finite(done, states, metrics)
            out_of_time = time_budget is not None and time.perf_counter() - self.started > time_budget
            if (self.signal is not None or done == num_iterations or out_of_time
                    or (done // chunk) % checkpoint_every == 0):
                self.save(done, states, meta)
            if out_of_time and done < num_iterations:
                print(f"\n--time-budget {time_budget:g}s reached after iteration {done}", file=sys.stderr)
            return self.signal is not None or out_of_time

        return after_chunk

    def stopped_early(self) -> int | None:
        """The exit code of a run stopped by a non-finite value (3) or a signal (128 + its number),
        with the message saying what is kept (on a line of its own: the progress line before it is
        left unended when training stops early); None for a run that may go on to evaluation."""
        if self.nonfinite is not None:
            print(f"\nerror: {self.nonfinite}; training stopped. The last finite checkpoint (iteration "
                  f"{self.store.latest_step()}) is kept in {self.ckpt_dir}", file=sys.stderr)
            return NONFINITE_EXIT
        if self.signal is not None:
            hint = f".\nresume with: {self.resume_hint}" if self.resume_hint else ""
            print(f"\ninterrupted after iteration {self.store.latest_step()}; checkpoint in {self.ckpt_dir}{hint}",
                  file=sys.stderr)
            return 128 + self.signal
        return None

    def finish(self) -> None:
        """Closes the store and renames the directory to its final name (replacing an older one);
        KeyboardInterrupt instead where a signal came after `stop_at_once` (the run is kept, unfinished)."""
        if self.abort:
            raise KeyboardInterrupt
        self.restore_signals()
        if self.store is not None:
            self.store.close()
            self.store = None
        self._unlock()
        if os.path.exists(self.final_dir):
            shutil.rmtree(self.final_dir)
        os.replace(self.work_dir, self.final_dir)

    def path(self, name: str) -> str:
        return os.path.join(self.work_dir, name)

