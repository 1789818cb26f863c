"""Scores aggregated across tasks as the field now reports them (Agarwal et al., 2021, "Deep RL at
the edge of the statistical precipice"): the interquartile mean (IQM) of normalised scores with 95%
stratified-bootstrap confidence intervals over seeds, and performance profiles (the fraction of
runs whose normalised score exceeds tau). The statistics are the `rliable` package's (the `eval`
extra, which `make install` installs); this module only arranges our results for it.

    scores = {"cairl_softplus": np.array([[0.98, 0.91], [1.01, 0.87]]), ...}   # [seeds, tasks]
    iqm_intervals(scores)            # {"cairl_softplus": (iqm, low, high), ...}
    plot_profiles(scores, "profile.png")
"""
from __future__ import annotations

import importlib

import numpy as np


def rliable_available() -> bool:
    try:
        importlib.import_module("rliable.library")  # imports arch and pandas, which must work together
    except Exception:
        return False
    return True


def score_matrices(per_seed: dict, tasks) -> tuple[dict, list]:
    """({algo: [seeds, tasks] array}, tasks used) from per_seed[algo][task] = [per-seed normalised
    score] (None or missing where a cell was not run or has no normaliser). Only tasks that every
    algo has, with one seed count, enter: an IQM over different task sets would not compare."""
    tasks = [t for t in tasks if all(per_seed[a].get(t) is not None for a in per_seed)]
    counts = {len(per_seed[a][t]) for a in per_seed for t in tasks}
    if not tasks or len(counts) != 1:
        return {}, []
    return {a: np.array([per_seed[a][t] for t in tasks], np.float64).T for a in per_seed}, tasks


class _seeded:
    """NumPy's global generator seeded inside the block, restored after: with arch 7 the stratified
    bootstrap draws some of its indices from it whatever random_state says, so a fixed seed there
    is what makes an interval the same twice."""

    def __init__(self, seed: int):
        self.seed = seed

    def __enter__(self):
        self.saved = np.random.get_state()
        np.random.seed(self.seed)
        return np.random.RandomState(self.seed)

    def __exit__(self, *exc):
        np.random.set_state(self.saved)
        return False


def iqm_intervals(scores: dict, reps: int = 2000, seed: int = 0) -> dict:
    """{algo: (IQM, low, high)}: the interquartile mean over all runs and tasks of `scores[algo]`
    ([seeds, tasks] normalised scores) and its 95% stratified-bootstrap interval (seeds resampled
    within each task, `reps` times)."""
    from rliable import library, metrics  # rliable: the optional eval extra

    with _seeded(seed) as random_state:
        point, interval = library.get_interval_estimates(
            scores, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=reps, random_state=random_state)
    return {a: (float(point[a][0]), float(interval[a][0, 0]), float(interval[a][1, 0])) for a in scores}


def performance_profiles(scores: dict, taus: np.ndarray, reps: int = 2000, seed: int = 0) -> tuple[dict, dict]:
    """({algo: [taus] fraction of runs with score > tau}, {algo: [2, taus] its 95% interval})."""
    from rliable import library  # rliable: the optional eval extra

    with _seeded(seed):
        return library.create_performance_profile(scores, taus, reps=reps)


def plot_profiles(scores: dict, path: str, title: str = "", reps: int = 2000) -> None:
    """The performance profiles of `scores` with their 95% bands, as a PNG."""
    import matplotlib  # matplotlib: only when a profile is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after matplotlib.use("Agg")
    from rliable import plot_utils  # rliable: the optional eval extra

    high = max(1.2, float(max(np.max(s) for s in scores.values())) * 1.05)
    taus = np.linspace(0.0, high, 61)
    profiles, cis = performance_profiles(scores, taus, reps)
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_utils.plot_performance_profiles(profiles, taus, performance_profile_cis=cis, ax=ax,
                                         xlabel=r"normalised score $\tau$ (1 = the expert)",
                                         ylabel=r"fraction of runs with score $> \tau$")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def scores_key(scores: dict) -> tuple:
    """A hashable key of a score set (to reuse an aggregate of the same numbers)."""
    return tuple((a, s.shape, s.tobytes()) for a, s in sorted(scores.items()))


def iqm_lines(scores: dict, tasks: list, missing: str = "", memo: dict | None = None) -> list:
    """Markdown lines: each algo's IQM [95% CI] over `tasks`, or why there is none. memo: a dict kept
    across calls, so that a table rewritten with the same scores does not bootstrap them again."""
    if not scores:
        return [f"No aggregate: {missing or 'no task has a cell of every method with an expert return'}.", ""]
    if not rliable_available():
        return ["No aggregate: the `rliable` package is not installed (`pip install -e '.[eval]'`).", ""]
    lines = [f"IQM of normalised scores over {len(tasks)} task(s) ({', '.join(tasks)}) x "
             f"{next(iter(scores.values())).shape[0]} seeds, 95% stratified-bootstrap interval (rliable):", "",
             "| method | IQM | 95% CI |", "|---|---|---|"]
    key = ("iqm", scores_key(scores))
    intervals = memo[key] if memo is not None and key in memo else iqm_intervals(scores)
    if memo is not None:
        memo[key] = intervals
    for algo, (iqm, low, high) in intervals.items():
        lines.append(f"| {algo} | {iqm:.3f} | [{low:.3f}, {high:.3f}] |")
    return lines + [""]
