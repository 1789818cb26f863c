"""The imitation benchmark of the paper's Table 4: learn each MuJoCo task from its own expert's demos.

    python -m experiments.table4                                   # the paper's grid, 5 seeds (GPU)
    python -m experiments.table4 --envs hopper --demos 4 --seeds 2 --iterations 150 --num-envs 128

Every (demos, env, algo) cell is one `experiments.run --env E --algo A --demos N` (its seeds one
vmapped program) at the same budget; the `oracle` row is PPO on the task's true reward at that
budget (`--algo cairl_jax.methods:ENV_REWARD --alpha 0.1`), what an imitation method should reach; the run directories go under --runs. The table (ours and the
paper's side by side), the raw evaluations and the learning curves are written to --out
(table4<tag>.md / .json / _curves.png) with the command, machine and date. A cell is the mean ±
std over seeds of each seed's mean evaluation return, and (in brackets) that mean over the expert's
return in the same demos.

The grid resumes at the cell level: the table and its JSON are rewritten after every cell (cells
not run yet shown as "not run"), and a cell already in --out's table4<tag>.json, made with the same
flags and with its run directory still there, is not run again. So a grid cut by a time limit
continues where it stopped when the same command is given again. `--from-runs RUN_DIR...` makes the
table (and with --gymnasium its Gymnasium v4 scores) from finished run directories instead, e.g. those
that GPU calls running the cells concurrently brought back.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import sys

import numpy as np

from cairl_jax import aggregate, console, evaluation, experts, outputs
from experiments import common, evaluate, grid
from experiments.spec import RunResult

TABLE4_ENVS = ("hopper", "halfcheetah", "walker2d", "ant", "humanoid")

# The paper's Table 4 (5 seeds): {demos: {row: {env: (mean, std)}}}; its rows are GAIL, AIRL,
# FAIRL, CAIRL, and we compare its CAIRL with our default MuJoCo variant, cairl_softplus.
_EXPERT = {"hopper": (3688.9, 358), "halfcheetah": (3580.3, 135), "walker2d": (5297.0, 696),
           "ant": (4030.8, 839), "humanoid": (9049.0, 3114)}
PAPER = {
    4: {"expert": _EXPERT,
        "gail": {"hopper": (3227.6, 403), "halfcheetah": (3431.9, 251), "walker2d": (2369.8, 507), "ant": (4090.8, 252), "humanoid": (8816.5, 504)},
        "airl": {"hopper": (3229.8, 341), "halfcheetah": (3127.6, 296), "walker2d": (3326.7, 1231), "ant": (3956.5, 302), "humanoid": (538.8, 580)},
        "fairl": {"hopper": (374.1, 300), "halfcheetah": (1147.4, 330), "walker2d": (281.4, 116), "ant": (1501.3, 371), "humanoid": (351.9, 30)},
        "cairl_softplus": {"hopper": (3565.4, 233), "halfcheetah": (3163.5, 297), "walker2d": (5089.6, 339), "ant": (3990.9, 254), "humanoid": (9644.6, 385)}},
    100: {"expert": _EXPERT,
          "gail": {"hopper": (3513.1, 273), "halfcheetah": (3493.9, 279), "walker2d": (4392.4, 391), "ant": (4093.2, 258), "humanoid": (9199.4, 443)},
          "airl": {"hopper": (3349.0, 318), "halfcheetah": (3482.6, 202), "walker2d": (5165.7, 205), "ant": (4027.0, 282), "humanoid": (8532.5, 720)},
          "fairl": {"hopper": (236.2, 10), "halfcheetah": (744.2, 249), "walker2d": (281.4, 116), "ant": (2106.0, 372), "humanoid": (375.2, 22)},
          "cairl_softplus": {"hopper": (3571.6, 309), "halfcheetah": (3246.4, 244), "walker2d": (5268.1, 194), "ant": (3979.6, 296), "humanoid": (9469.5, 374)}},
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.table4", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    grid.add_flags(p, envs=TABLE4_ENVS, envs_default=",".join(TABLE4_ENVS),
                   algos_default="gail,airl,fairl,cairl_softplus,oracle", seeds_default=5)
    p.add_argument("--demos", default="4,100", help="comma-separated numbers of expert episodes (default 4,100)")
    p.add_argument("--gymnasium", action="store_true",
                   help="also score every cell's policies (each seed's, mean actions) and the expert in Gymnasium's "
                        "<Task>-v4 (MuJoCo C, on the CPU), and write that table too")
    p.add_argument("--gym-episodes", type=int, default=10, help="Gymnasium episodes per seed's policy (default 10)")
    p.add_argument("--from-runs", nargs="+", default=None, metavar="RUN_DIR",
                   help="make the table from these finished experiments.run directories instead of training (e.g. "
                        "the run folders that GPU calls brought back): each cell's task, method and demos come from "
                        "its config.json, so --envs, --algos, --demos and the budget flags are not used")
    return p


def runs_as_cells(p, run_dirs) -> dict:
    """{(demos, env, algo): RunResult} of finished run directories (the oracle's method named `oracle`);
    p.error (exit 2) naming a directory that is not a finished run, not a Table 4 task, or a second
    run of a cell."""
    cells = {}
    oracle = dict(grid.ORACLE_METHOD)["algo"]
    for path in run_dirs:
        try:
            result = RunResult.read(path)
        except ValueError as e:
            p.error(f"--from-runs: {e}")
        if result.evaluation.get("grid"):
            p.error(f"--from-runs: {path} is a --grid run of several cells; split it first "
                    f"(python -m experiments.split_grid {path})")
        env, algo = result.config["args"]["env"], result.config["args"]["algo"]
        if env not in TABLE4_ENVS:
            p.error(f"--from-runs: {path} is a run on {env!r}, not a Table 4 task ({', '.join(TABLE4_ENVS)})")
        key = (int(result.config["demos"]), env, grid.ORACLE if algo == oracle else algo)
        if key in cells:
            p.error(f"--from-runs: {path} and {cells[key].run_dir} are both the cell {key}")
        cells[key] = result
    return cells


def parse(argv=None):
    p = build_parser()
    args = p.parse_args(argv)
    try:
        args.demos = [int(d) for d in args.demos.split(",") if d.strip()]
    except ValueError:
        p.error(f"--demos must be comma-separated integers, got {args.demos!r}")
    if not args.demos or min(args.demos) < 1:
        p.error(f"--demos must be integers >= 1, got {args.demos}")
    grid.check_flags(p, args, envs=TABLE4_ENVS, expert_of=lambda env: env)
    args.collected = runs_as_cells(p, args.from_runs) if args.from_runs else None
    if args.collected:  # the table's layout is what the runs hold
        keys = args.collected
        args.demos = sorted({n for n, _, _ in keys})
        args.envs = [e for e in TABLE4_ENVS if any(k[1] == e for k in keys)]
        known = [a.strip() for a in build_parser().get_default("algos").split(",")]
        args.algos = [a for a in known if any(k[2] == a for k in keys)] + sorted(
            {a for _, _, a in keys} - set(known))
    if args.gym_episodes < 1:
        p.error(f"--gym-episodes must be >= 1, got {args.gym_episodes}")
    if args.gymnasium:
        from envs_mjx import gymnasium_v4  # gymnasium: only with --gymnasium

        try:
            gymnasium_v4.make(args.envs[0]).close()
        except ValueError as e:
            p.error(f"--gymnasium: {e}")
    return args


GYM_SCORES = "gymnasium.json"  # a cell's Gymnasium scores, kept beside its run files


def cell_gymnasium(args, run_dir: str, env: str, seeds: int, score) -> dict:
    """{"per_seed": [mean return], "falls", "episodes"} of a cell's policies in Gymnasium v4: scored from
    its policy files (`outputs.artifact_name`) and written to <run_dir>/gymnasium.json, or, where the
    policy files are gone (they are not committed), read back from that file if it holds scores made
    with the same --gym-episodes and --seed. Raises FileNotFoundError naming the policy file otherwise."""
    cached = os.path.join(run_dir, GYM_SCORES)
    policies = [os.path.join(run_dir, outputs.artifact_name("policy", i, seeds)) for i in range(seeds)]
    if not all(os.path.isfile(p) for p in policies) and os.path.isfile(cached):
        with open(cached) as f:
            kept = json.load(f)
        if (kept.get("episodes_per_seed"), kept.get("seed")) == (args.gym_episodes, args.seed):
            return {k: kept[k] for k in ("per_seed", "falls", "episodes")}
    missing = [p for p in policies if not os.path.isfile(p)]
    if missing:
        raise FileNotFoundError(f"{missing[0]}: no policy file to score in Gymnasium, and no {GYM_SCORES} beside it "
                                f"with {args.gym_episodes} episodes a seed and --seed {args.seed}")
    per_seed = [score(p, env) for p in policies]
    out = {"per_seed": [s["return_mean"] for s in per_seed], "falls": sum(s["falls"] for s in per_seed),
           "episodes": sum(s["episodes"] for s in per_seed)}
    with open(cached, "w") as f:
        json.dump({**out, "episodes_per_seed": args.gym_episodes, "seed": args.seed, "actions": "mean",
                   "made_by": "python -m experiments.table4 --from-runs ... --gymnasium",
                   "date": datetime.date.today().isoformat()}, f, indent=1)
    return out


def gymnasium_scores(args, results) -> dict:
    """{"expert": {env: summary}, "cells": {(n, env, algo): {"per_seed": [mean return], ...}}}: mean-action
    returns in Gymnasium v4 of each shipped expert and of each cell's per-seed policies (`cell_gymnasium`)."""
    def score(path, env):
        ns = argparse.Namespace(env=env, episodes=args.gym_episodes, seed=args.seed)
        return evaluation.episode_summary(evaluate.evaluate_gymnasium(ns, path, "mean"))

    out = {"expert": {}, "cells": {}}
    for env in sorted({e for _, e, _ in results}):
        out["expert"][env] = score(experts.expert_path(env), env)
    for key, r in results.items():
        out["cells"][key] = cell_gymnasium(args, r["run_dir"], key[1], len(r["per_seed"]), score)
    return out


def reference_return(args, env: str) -> float | None:
    """The expert's own mean-action return in our env (`common.expert_reference_return`), the normaliser."""
    ref = common.expert_reference_return(env, args.physics)
    return None if ref is None else ref[0]


def seed_stats(ev: dict, reference: float | None):
    """eval.json -> (mean, std over seeds of the per-seed mean return, that mean / `reference`, the
    expert's mean-action return; NaN where there is none: never the demos' return)."""
    per_seed = np.array([s["return_mean"] for s in ev["per_seed"]], np.float64)
    mean = float(per_seed.mean())
    return mean, float(per_seed.std()), mean / reference if reference else float("nan")


def normalised_scores(args, results, n):
    """({algo: [seeds, tasks]}, tasks) of the n-demo cells: each seed's mean return over the task
    expert's own mean-action return, for the tasks where every algo with an n-demo cell has one, and the expert."""
    per_seed = {}
    for algo in args.algos:
        per_seed[algo] = {}
        for e in args.envs:
            ref = reference_return(args, e)
            if (n, e, algo) in results and ref:
                per_seed[algo][e] = [s["return_mean"] / ref for s in results[(n, e, algo)]["per_seed"]]
    # a method with no cell at this demo count (the oracle, run once at one count) stays out of its aggregate
    return aggregate.score_matrices({a: v for a, v in per_seed.items() if v}, args.envs)


def write_profiles(args, results, base, memo=None) -> list:
    """<base>_profile_d<n>.png for each demos count with an aggregate: the paths written. memo: a
    dict kept across calls; a profile whose scores have not changed since is not drawn again."""
    if not aggregate.rliable_available():
        return []
    memo = {} if memo is None else memo
    paths = []
    for n in args.demos:
        scores, tasks = normalised_scores(args, results, n)
        if scores:
            paths.append(f"{base}_profile_d{n}.png")
            key = ("profile", n, aggregate.scores_key(scores))
            if memo.get(key) != paths[-1] or not os.path.isfile(paths[-1]):
                aggregate.plot_profiles(scores, paths[-1], f"Table 4, {n} demos: {', '.join(tasks)} x {args.seeds} seeds")
                memo[key] = paths[-1]
    return paths


def previous_cells(args) -> dict:
    """{(demos, env, algo): result} of the cells in an earlier table4<tag>.json in --out, {} if none."""
    path = os.path.join(args.out, f"table4{args.tag}.json")
    if not os.path.isfile(path):
        return {}
    try:
        with open(path) as f:
            return {(r["demos"], r["env"], r["algo"]): r for r in json.load(f)["runs"]}
    except (OSError, ValueError, KeyError) as e:
        print(f"warning: {path} cannot be read ({e}); every cell runs again", file=sys.stderr)
        return {}


def main(argv=None) -> int:
    args = parse(argv)
    stamp = grid.stamp()
    cells = [((n, env, algo), grid.cell_spec(args, env, algo, f"table4-{env}-{algo}-d{n}-{stamp}", demos=n))
             for n in args.demos for env in args.envs for algo in args.algos]
    meta = grid.meta("experiments.table4", argv)

    memo = {}  # the bootstrap aggregates of score sets already computed (the table is rewritten per cell)

    # after every cell: the table so far, cells not run shown as such; ylabel: what the curves are
    def write(results, curves, gym=None, ylabel=evaluation.TRAINING_YLABEL):
        record = {"meta": meta, "paper": {str(n): rows for n, rows in PAPER.items()},
                  "runs": [{"demos": n, "env": e, "algo": a, **r,
                            **({"gymnasium": gym["cells"][(n, e, a)]} if gym else {})} for (n, e, a), r in results.items()],
                  **({"gymnasium_expert": gym["expert"]} if gym else {})}
        markdown = table(args, results, meta, gym, memo, ylabel if curves else None)
        base = grid.write_outputs(args, "table4", record, markdown,
                                  {f"{e} / {a} / {n} demos": c for (n, e, a), c in curves.items()}, ylabel)
        write_profiles(args, results, base, memo)
        return base

    if args.collected:
        meta["trained_on"] = ", ".join(sorted({f"{r.evaluation.get('device', 'a device not recorded')} "
                                               f"({r.evaluation.get('date', 'no date')})" for r in args.collected.values()}))
        results = {key: {**r.evaluation, "run_dir": r.run_dir, "flags": r.config.get("argv", [])}
                   for key, r in args.collected.items()}
        curves, ylabel = evaluation.run_curves(results)
    else:
        ylabel = evaluation.TRAINING_YLABEL
        done = grid.run_cells(cells, args.runs, done=previous_cells(args), on_cell=write)
        if isinstance(done, int):
            return done
        results, curves = done
    try:
        gym = gymnasium_scores(args, results) if args.gymnasium else None
    except FileNotFoundError as e:
        print(f"error: --gymnasium: {e}", file=sys.stderr)
        return 2
    base = write(results, curves, gym, ylabel)
    print(f"wrote {base}.md, .json" + (", _curves.png" if curves else "")
          + (", _profile_d<n>.png" if aggregate.rliable_available() else ""))
    return 0


def gymnasium_lines(args, gym, n) -> list:
    """The markdown of the Gymnasium v4 scores of the n-demo cells (`gymnasium_scores`)."""
    lines = [f"### In Gymnasium v4 (MuJoCo C), {n} expert episodes", "",
             f"Mean actions, {args.gym_episodes} episodes per seed's policy; in brackets over the shipped "
             "expert's own mean-action return there.", "",
             "| method | " + " | ".join(args.envs) + " |", "|---|" + "---|" * len(args.envs),
             "| expert (ours, in Gymnasium) | " + " | ".join(
                 f"{gym['expert'][e]['return_mean']:.1f} ± {gym['expert'][e]['return_std']:.1f}"
                 for e in args.envs) + " |"]
    for algo in args.algos:
        cells = []
        for e in args.envs:
            if (n, e, algo) not in gym["cells"]:
                cells.append("not run")
                continue
            seeds = np.asarray(gym["cells"][(n, e, algo)]["per_seed"])
            cells.append(f"{seeds.mean():.1f} ± {seeds.std():.1f} "
                         f"({seeds.mean() / gym['expert'][e]['return_mean']:.2f})")
        lines.append(f"| {algo} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def table(args, results, meta, gym=None, memo=None, curves_shown=None) -> str:
    """The markdown table: per demos count, ours and (where the paper has the cell) the paper's."""
    where = (f"on {meta['device']} ({meta['machine']}), {meta['date']}" if "trained_on" not in meta else
             f"from run folders trained on {meta['trained_on']}; the table made {meta['date']}")
    lines = ["# Table 4 (imitation benchmark)", "",
             f"`{meta['command']}` {where}.", "",
             "Each method learns in the task from that many episodes of the task's own shipped expert, with the",
             "same budget. Ours: mean ± std over seeds of the per-seed mean evaluation return, and in brackets",
             "that mean over the expert's own return with its mean action in our env (20 episodes, from",
             "docs/results/experts_eval/; never the few demos' return). Demos: their mean return ± std over",
             "episodes. Paper: its Table 4 (5 seeds; its CAIRL row beside our cairl_softplus). oracle: PPO on",
             "the task's true reward at the same budget and PPO settings (the paper has no such row).", ""]
    for n in args.demos:
        lines += [f"## {n} expert episodes", "", "| method | " + " | ".join(args.envs) + " |",
                  "|---|" + "---|" * len(args.envs)]
        expert = {e: next((results[(n, e, a)]["expert"] for a in args.algos if (n, e, a) in results), None)
                  for e in args.envs}
        refs = {e: reference_return(args, e) for e in args.envs}
        lines.append("| expert (ours, mean action) | " + " | ".join(
            f"{refs[e]:.1f}" if refs[e] else "not evaluated" for e in args.envs) + " |")
        lines.append("| demos (ours) | " + " | ".join(
            f"{expert[e]['return_mean']:.1f} ± {expert[e]['return_std']:.1f}" if expert[e] else "not run"
            for e in args.envs) + " |")
        for algo in args.algos:
            cells = []
            for e in args.envs:
                if (n, e, algo) not in results:
                    cells.append("not run")
                    continue
                mean, std, norm = seed_stats(results[(n, e, algo)], refs[e])
                cells.append(f"{mean:.1f} ± {std:.1f} ({norm:.2f})")
            lines.append(f"| {algo} | " + " | ".join(cells) + " |")
        paper = PAPER.get(n)
        if paper:
            for row in ["expert"] + [a for a in args.algos if a in paper]:
                lines.append(f"| {row} (paper) | " + " | ".join(
                    "{:.1f} ± {:.0f}".format(*paper[row][e]) for e in args.envs) + " |")
        lines.append("")
        lines += aggregate.iqm_lines(*normalised_scores(args, results, n), memo=memo)
        if gym:
            lines += gymnasium_lines(args, gym, n)
    lines += ["Budget per run: " + "; ".join(sorted({
        f"{r['iterations_done']} iterations, {r['env_steps']} env steps over all seeds" for r in results.values()})),
        "", _curves_line(args, curves_shown), ""]
    return "\n".join(lines)


def _curves_line(args, shown: str | None) -> str:
    """The table's line on its _curves.png: what its curves are (`shown`, a curve's ylabel), or that there
    are none."""
    if shown is None:
        return "Curves: none (the runs' metrics.jsonl and evals.jsonl are not here)."
    what = ("the mean-action evaluations during training against one seed's env steps and the training seconds"
            if shown == evaluation.EVALS_YLABEL else "training episode return per iteration")
    return f"Curves: table4{args.tag}_curves.png ({what}: mean over seeds, band = min..max)."


if __name__ == "__main__":
    sys.exit(console.command_status(main))
