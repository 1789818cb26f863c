"""Checkpoints of the whole (vmapped) TrainState, and a non-finite check for training output.

A checkpoint holds every leaf of the state -- policy/value params, optimizer states, the observation
normaliser, estimator states, env states and RNG keys -- plus a JSON `meta` dict (the run's config,
the iteration, and the leaf paths). It is written with orbax's `CheckpointManager`, which writes
each step into a temporary directory and renames it when complete, so a half-written step is never
listed or restored; the last `max_to_keep` steps are kept. An older step is removed by renaming it
into `.deleted/` (atomic) and only then deleting it, so a process killed at any moment -- SIGKILL
included -- leaves only complete steps listed (orbax's own removal is an rmtree in place: a kill in
the middle would leave a listed step with files missing).

The state is stored flat (leaf i under the key "%05d" % i) and rebuilt on restore from a *template*
state with the same structure, e.g. `jax.eval_shape` of the trainer's `init` under the same config:

    template = jax.eval_shape(jax.vmap(trainer.init, in_axes=(0, None, None)), keys, hp, expert)
    with CheckpointStore(directory) as store:
        store.save(iteration, states, meta={"config": ...})
        states, meta = store.restore(template)          # latest step

Typed PRNG keys (`jax.random.key`) are stored as their key data and re-wrapped with the template's
key implementation; raw uint32 keys (what `train.py` uses today) are plain arrays.
"""
from __future__ import annotations

import contextlib
import logging
import os
import shutil

import jax
import numpy as np
import orbax.checkpoint as ocp


def _is_typed_key(x) -> bool:
    return hasattr(x, "dtype") and jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def leaf_paths(tree) -> list[str]:
    return [jax.tree_util.keystr(p) for p, _ in jax.tree_util.tree_leaves_with_path(tree)]


def _to_numpy(x) -> np.ndarray:
    if _is_typed_key(x):
        x = jax.random.key_data(x)
    return np.asarray(jax.device_get(x))


@contextlib.contextmanager
def _quiet_orbax():
    """Mutes orbax's absl log while it lists the steps: it logs an ERROR for every step whose metadata
    file it cannot parse, each time it lists them, where the store reports a damaged step itself, once
    (`restore_last_good`)."""
    logger = logging.getLogger("absl")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        logger.setLevel(level)


# Steps past max_to_keep are renamed into this subdirectory (atomic), then deleted.
TRASH_DIR = ".deleted"


class CheckpointStore:
    """Save/restore a TrainState pytree (and a JSON meta dict) under `directory`, keeping the last `max_to_keep`."""

    def __init__(self, directory: str, max_to_keep: int = 3, create: bool = True):
        self.directory = os.path.abspath(directory)
        options = ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, enable_async_checkpointing=False,
                                               create=create, todelete_subdir=TRASH_DIR)
        with _quiet_orbax():
            self.manager = ocp.CheckpointManager(self.directory, options=options)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        self.manager.close()

    def steps(self) -> list[int]:
        with _quiet_orbax():
            return sorted(self.manager.all_steps())

    def latest_step(self) -> int | None:
        with _quiet_orbax():
            return self.manager.latest_step()

    def save(self, step: int, state, meta: dict | None = None) -> None:
        """Writes `state` (all leaves copied to host) as step `step`; synchronous and atomic."""
        leaves = jax.tree_util.tree_leaves(state)
        # Zero-size leaves (e.g. mjx.Data's empty contact/mocap arrays) carry no data and orbax
        # refuses them; restore rebuilds them from the template.
        flat = {f"{i:05d}": _to_numpy(x) for i, x in enumerate(leaves) if np.size(x) > 0}
        meta = {**(meta or {}), "step": int(step), "leaf_paths": leaf_paths(state)}
        self._empty_trash()  # left over if a process was killed between the rename and the delete
        self.manager.save(int(step), args=ocp.args.Composite(state=ocp.args.StandardSave(flat),
                                                             meta=ocp.args.JsonSave(meta)))
        self.manager.wait_until_finished()
        self._empty_trash()

    def _empty_trash(self) -> None:
        shutil.rmtree(os.path.join(self.directory, TRASH_DIR), ignore_errors=True)

    def read_meta(self, step: int | None = None) -> dict:
        step = self._step(step)
        with _quiet_orbax():
            return self.manager.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore())).meta

    def restore(self, template, step: int | None = None):
        """(state shaped like `template`, meta) from `step` (default: the latest complete one).

        `template` is a pytree of arrays or jax.ShapeDtypeStruct with the saved structure; a checkpoint
        of another structure, shape or dtype raises CheckpointMismatch (a ValueError) naming the first
        differing leaf.
        """
        step = self._step(step)
        t_leaves, treedef = jax.tree_util.tree_flatten(template)
        paths = leaf_paths(template)
        meta = self.read_meta(step)
        if meta.get("leaf_paths") != paths:
            saved = meta.get("leaf_paths") or []
            diff = next((f"{a} vs {b}" for a, b in zip(saved, paths) if a != b),
                        f"{len(saved)} saved leaves vs {len(paths)} expected")
            raise CheckpointMismatch(f"checkpoint {self.directory}/{step} has another state structure: {diff}")
        target = {}
        for i, t in enumerate(t_leaves):
            if _is_typed_key(t):
                shape, dtype = jax.eval_shape(jax.random.key_data, t).shape, np.uint32
            else:
                shape, dtype = t.shape, t.dtype
            target[f"{i:05d}"] = np.zeros(shape, dtype)
        empty = {k: v for k, v in target.items() if v.size == 0}
        stored = {k: v for k, v in target.items() if v.size > 0}
        with _quiet_orbax():
            flat = self.manager.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(stored))).state
        flat = {**dict(flat), **empty}
        leaves = []
        for i, (t, path) in enumerate(zip(t_leaves, paths)):
            x = np.asarray(flat[f"{i:05d}"])
            want = target[f"{i:05d}"]
            if x.shape != want.shape or x.dtype != want.dtype:
                raise CheckpointMismatch(f"checkpoint leaf {path}: saved {x.dtype}{list(x.shape)}, "
                                 f"expected {want.dtype}{list(want.shape)}")
            x = jax.numpy.asarray(x)
            if _is_typed_key(t):
                x = jax.random.wrap_key_data(x, impl=t.dtype._impl)  # works for arrays and ShapeDtypeStructs
            leaves.append(x)
        return jax.tree_util.tree_unflatten(treedef, leaves), meta

    def restore_last_good(self, template):
        """(state, meta, step, skipped): the newest step that can be read, trying older ones when a
        newer one cannot (a corrupt or truncated file); `skipped` lists (step, one-line reason) of
        those passed over, newest first. A step of another state structure raises CheckpointMismatch
        at once (it belongs to another run: no fallback). CheckpointError when no step can be read."""
        skipped = []
        for step in reversed(self.steps()):
            try:
                self.check_readable(step)
                state, meta = self.restore(template, step)
                return state, meta, step, skipped
            except CheckpointMismatch:
                raise
            except Exception as e:  # orbax / tensorstore / JSON errors: a damaged step
                skipped.append((step, short_error(e)))
        if not skipped:
            raise CheckpointError(f"no complete checkpoint in {self.directory}")
        raise CheckpointError(f"no checkpoint in {self.directory} can be read: " +
                              "; ".join(f"step {s}: {why}" for s, why in skipped))

    def check_readable(self, step: int) -> None:
        """Reads every stored value of `step`'s state synchronously (tensorstore's key-value API), raising
        on the first that cannot be read. Run before orbax's restore of a step that may be damaged:
        orbax reads the values concurrently under asyncio, and where one read fails the others' callbacks
        find the event loop closed and print a traceback each ("Event loop is closed"), tens of them."""
        import tensorstore as ts

        state_dir = os.path.join(self.directory, str(step), "state")
        if not os.path.exists(os.path.join(state_dir, "manifest.ocdbt")):
            return  # not an OCDBT store: orbax's own restore checks it
        try:
            kv = ts.KvStore.open({"driver": "ocdbt", "base": f"file://{state_dir}/"}).result()
            keys = kv.list().result()
        except Exception as e:
            raise ValueError(f"the index of the stored values cannot be read ({short_error(e)})") from None
        for key in keys:
            try:
                kv.read(key).result()
            except Exception as e:
                raise ValueError(f"stored value {key.decode(errors='replace')!r} cannot be read ({short_error(e)})") from None

    def discard_after(self, step: int) -> list[int]:
        """Removes every step after `step` (e.g. unreadable ones), atomically each; returns them."""
        removed = [s for s in self.steps() if s > step]
        trash = os.path.join(self.directory, TRASH_DIR)
        for s in removed:
            os.makedirs(trash, exist_ok=True)
            os.rename(os.path.join(self.directory, str(s)), os.path.join(trash, str(s)))
        self._empty_trash()
        with _quiet_orbax():
            self.manager.reload()
        return removed

    def _step(self, step):
        step = self.latest_step() if step is None else step
        if step is None:
            raise FileNotFoundError(f"no complete checkpoint in {self.directory}")
        return step


class CheckpointMismatch(ValueError):
    """A checkpoint of another state structure, shape or dtype than the template's (another config)."""


class CheckpointError(Exception):
    """No checkpoint step can be restored; the message says which were tried and why, one line each."""


def short_error(e: BaseException, limit: int = 160) -> str:
    """`Type: first line of the message`, cut to `limit` characters (orbax and tensorstore errors
    carry whole JSON specs and tracebacks)."""
    text = str(e).strip().splitlines()
    line = text[0] if text else ""
    line = line if len(line) <= limit else line[:limit] + "..."
    return f"{type(e).__name__}: {line}" if line else type(e).__name__


# Metrics that are NaN by design when no episode ended in the rollout (see train.py).
EPISODE_METRICS = ("episode_length", "episode_return")


def find_nonfinite(metrics: dict, state=None, first_iteration: int = 0) -> str | None:
    """A message naming the first non-finite quantity, or None if everything is finite.

    metrics: dict of [S, n] arrays for iterations first_iteration+1 .. first_iteration+n. A NaN in
    an episode_* metric is allowed where `episodes` is 0. `state` (e.g. the TrainState after the
    chunk) is checked leaf by leaf; its message names the leaf path.
    """
    metrics = {k: np.asarray(v) for k, v in metrics.items()}
    episodes = metrics.get("episodes")
    worst = None  # (iteration, name, seed)
    for name in sorted(metrics):
        v = metrics[name]
        if not np.issubdtype(v.dtype, np.inexact):
            continue
        bad = ~np.isfinite(v)
        if name in EPISODE_METRICS and episodes is not None:
            bad &= ~(np.isnan(v) & (episodes == 0))
        if bad.any():
            bad = bad.reshape(-1, bad.shape[-1]) if bad.ndim else bad.reshape(1, 1)  # [S, n]
            i = int(np.argmax(bad.any(axis=0)))
            cand = (first_iteration + i + 1, name, int(np.argmax(bad[:, i])))
            worst = cand if worst is None or cand[0] < worst[0] else worst
    if worst is not None:
        it, name, seed = worst
        return f"non-finite value in metric {name!r} at iteration {it} (seed {seed})"
    if state is not None:
        last = first_iteration + (next(iter(metrics.values())).shape[-1] if metrics else 0)
        floats = [(path, x) for path, x in jax.tree_util.tree_leaves_with_path(state)
                  if not _is_typed_key(x) and np.issubdtype(np.dtype(x.dtype), np.inexact)]
        if floats:
            # Reduced where the state lives: one small bool vector comes back, not the whole state.
            finite = np.asarray(_leaves_finite([x for _, x in floats]))
            if not finite.all():
                path = floats[int(np.argmin(finite))][0]
                return f"non-finite value in state leaf {jax.tree_util.keystr(path)} after iteration {last}"
    return None


@jax.jit
def _leaves_finite(leaves):
    return jax.numpy.stack([jax.numpy.all(jax.numpy.isfinite(x)) for x in leaves])
