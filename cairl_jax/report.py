"""What a finished run says about itself: eval.json's numbers from the final evaluation, report.md,
the line printed at the end, its figures, and each seed's policy and learned-reward files.

The numbers (`goal_results`, `mujoco_results`) are plain dicts of floats and lists, as eval.json
holds them: "summary" (pooled over seeds), "expert", "train_seconds" and "per_seed". A grid run
(lanes = grid values x seeds, value-major) adds "grid": one summary per value (`grid_rows`).
"""
from __future__ import annotations

import datetime
import os
import sys
from typing import NamedTuple

import jax
import numpy as np

import envs_mjx
from cairl_jax import evaluation, multiseed, normalization, outputs, tasks
from cairl_jax.demos import demo_summary
from cairl_jax.methods import resolve
from cairl_jax.policy_io import save_policy
from cairl_jax.reward_io import save_reward


class RunFacts(NamedTuple):
    """What a run's report and summary line say it was. options: the training flags changed from
    their defaults, as typed ("--value-clip"); lanes: seeds x grid values (seeds where no grid);
    rescore: the command that scores a saved policy again, which the report names."""

    env: str
    algo: str
    seeds: int
    num_envs: int
    unroll_length: int
    eval_episodes: int
    physics: str | None = None
    demo_action_bound: float = 1.0
    options: tuple = ()
    grid_field: str | None = None
    grid_values: tuple = ()
    rescore: str | None = None

    @property
    def lanes(self) -> int:
        return self.seeds * max(len(self.grid_values), 1)


def is_transfer(env: str) -> bool:
    """Whether `env` learns from another task's demos (slope_*, crippled_ant): its reward is its own."""
    return env not in tasks.GOAL_TASKS and tasks.env_defaults(env)["source"] != env


def near_goals(ev: dict, config) -> dict:
    """Goal tasks: the share of evaluation episodes whose path passed near each goal, pooled and by seed
    (`evaluation.near_summary`, within NEAR_GOAL_RADII goal radii); {} for the other tasks."""
    if "goal_index" not in ev:
        return {}
    env = multiseed.make_env(config)
    return evaluation.near_summary(ev["positions"], env.goals, evaluation.NEAR_GOAL_RADII * env.goal_radius)


def goal_results(ev: dict, demos, wall: float, seeds: int, near: dict) -> dict:
    """eval.json's numbers on a goal task; ev's arrays are [S, E]."""
    summary = {**evaluation.multigoal_summary(ev["length"], ev["goal_index"]), **near}
    expert = evaluation.multigoal_summary(demos.episode_length[None], demos.episode_goal[None])
    return {"summary": summary, "expert": expert, "train_seconds": wall,
            "per_seed": [evaluation.multigoal_summary(ev["length"][s:s + 1], ev["goal_index"][s:s + 1])
                         for s in range(seeds)]}


def mujoco_results(ev: dict, demos, wall: float, reference, near: dict | None = None) -> dict:
    """eval.json's numbers on a MuJoCo task. reference: (return, where it comes from) that returns are
    normalised by, the expert's own mean-action return in this env; None: the demos' mean return (a
    transfer task, whose reward is its own, or an expert never evaluated)."""
    expert = evaluation.mujoco_expert_summary(demos)
    expert["demos"] = demo_summary(demos)
    expert["reference_return"], expert["reference"] = (
        reference if reference is not None else (expert["return_mean"], "the demos' mean return"))
    ret, length = np.asarray(ev["return"]), np.asarray(ev["length"])  # [S, E]
    summary = evaluation.mujoco_summary(ret, length, expert["reference_return"], ev.get("x_position"))
    per_seed = [{"return_mean": float(r.mean()), "return_std": float(r.std()), "length_mean": float(l.mean())}
                for r, l in zip(ret, length)]
    if "goal_index" in ev:  # multigoal_ant: which goals the policy reaches, pooled and by seed (Fig. 3)
        summary["goals"] = {**evaluation.multigoal_summary(length, np.asarray(ev["goal_index"]).astype(np.int64)),
                            **(near or {})}
        expert["goals"] = evaluation.multigoal_summary(demos.episode_length[None], demos.episode_goal[None])
    return {"summary": summary, "expert": expert, "train_seconds": wall, "per_seed": per_seed}


def grid_rows(ev: dict, facts: RunFacts, reference: float | None) -> list:
    """One summary per grid value over its `facts.seeds` lanes (lanes value-major): on goal tasks the
    goal summary, on MuJoCo tasks the return summary (normalised by `reference`) with per-seed returns."""
    rows = []
    for i, value in enumerate(facts.grid_values):
        sl = slice(i * facts.seeds, (i + 1) * facts.seeds)
        if facts.env in tasks.GOAL_TASKS:
            row = evaluation.multigoal_summary(np.asarray(ev["length"][sl]), np.asarray(ev["goal_index"][sl]))
        else:
            x = None if "x_position" not in ev else np.asarray(ev["x_position"][sl])
            row = evaluation.mujoco_summary(np.asarray(ev["return"][sl]), np.asarray(ev["length"][sl]),
                                            float("nan") if reference is None else reference, x)
            row["seed_returns"] = [float(r) for r in np.asarray(ev["return"][sl]).mean(axis=1)]
        rows.append({"value": float(value), **row})
    return rows


def grid_row_text(row: dict, goal_task: bool) -> str:
    """A grid row as one line of text."""
    if goal_task:
        return (f"len {row['episode_length_mean']:7.2f} ± {row['episode_length_std']:6.2f}  right "
                f"{row['right_ratio']:.3f} ± {row['right_ratio_seed_std']:.3f}  success {row['success']:.3f}  "
                f"goals {' '.join(f'{g:.2f}' for g in row['goal_shares'])}  by seed "
                + " ".join("/".join(f"{g:.2f}" for g in seed) for seed in row["seed_goal_shares"]))
    normalised = (f"normalised {row['normalized_return']:.3f}" if np.isfinite(row["normalized_return"])
                  else "not normalised (no expert return in this task)")
    return (f"return {row['return_mean']:8.1f} ± {row['return_std']:6.1f}  seeds "
            f"{' '.join(f'{r:.1f}' for r in row['seed_returns'])}  len {row['length_mean']:6.1f}  "
            f"{normalised}" + (f"  distance {row['distance_mean']:.2f}" if "distance_mean" in row else ""))


def summary_line(facts: RunFacts, result: dict, wall: float) -> str:
    """The line a run prints at its end (a MuJoCo task's adds the last quarter's on a second line)."""
    s, e = result["summary"], result["expert"]
    head = f"{facts.env}/{facts.algo}, {facts.lanes} seed(s), {wall:.1f}s"
    if facts.env in tasks.GOAL_TASKS:
        return (f"{head}: episode length {s['episode_length_mean']:.2f} ± {s['episode_length_std']:.2f} (expert "
                f"{e['episode_length_mean']:.2f} ± {e['episode_length_std']:.2f}), right-side ratio "
                f"{s['right_ratio']:.3f} (expert {e['right_ratio']:.3f}), success {s['success']:.3f}")
    if is_transfer(facts.env):
        u = result["unadapted_expert"]
        return (f"{head}: return {s['return_mean']:.1f} ± {s['return_std']:.1f}, distance {s['distance_mean']:.2f} "
                f"(the {e['env']} expert unadapted: return {u['return_mean']:.1f}, distance "
                f"{u['distance_mean']:.2f}), episode length {s['length_mean']:.0f}")
    goals = "" if "goals" not in s else (
        f"; goal shares E W N S {' '.join(f'{g:.2f}' for g in s['goals']['goal_shares'])} (expert "
        f"{' '.join(f'{g:.2f}' for g in e['goals']['goal_shares'])})")
    return (f"{head}: return {s['return_mean']:.1f} ± {s['return_std']:.1f} (expert {e['reference_return']:.1f}: "
            f"{e['reference']}), normalised {s['normalized_return']:.3f}, episode length {s['length_mean']:.0f}{goals}\n"
            + evaluation.describe(result["last_quarter"]))


def _lane_meta(facts: RunFacts, env, env_params: dict, lane: int) -> dict:
    """A grid lane's own metadata: its value, and its env's parameters where the grid varies the task's."""
    if not facts.grid_values:
        return {}
    value = facts.grid_values[lane // facts.seeds]
    own_env = {"env_params": {**env_params, facts.grid_field: value}} if env.task_param_name == facts.grid_field else {}
    return {"grid": {facts.grid_field: value}, **own_env}


def save_learned(work_dir: str, config, lane_hparams: list, states, result: dict, meta: dict,
                 facts: RunFacts) -> None:
    """What was learned, per seed (lane), in files that load without this code's internals: the policy
    (`cairl_jax.load_policy`, the shipped experts' format) and the learned reward (`cairl_jax.load_reward`;
    none for bc or PPO on the task's reward). Names: `outputs.artifact_name`. lane_hparams: each lane's
    HParams; meta: added to every file's metadata (the command, ...); a grid lane's also has its value."""
    env = multiseed.make_env(config)
    lanes = len(result["per_seed"])
    made = {"device": jax.devices()[0].device_kind, "date": datetime.date.today().isoformat(),
            "iterations": result["iterations_done"], **meta}
    env_params = {**envs_mjx.params(config.env), **dict(config.env_params)}
    common_meta = {"env": config.env, "env_params": env_params, "hidden": list(config.hidden),
                   "observation_size": env.observation_size, "action_size": env.action_size}
    for i in range(lanes):
        seed_state = jax.tree_util.tree_map(lambda x: x[i], states)
        score = {k: v for k, v in result["per_seed"][i].items() if k in ("return_mean", "success")}
        own = {**common_meta, **_lane_meta(facts, env, env_params, i)}
        save_policy(os.path.join(work_dir, outputs.artifact_name("policy", i, lanes)), seed_state.params["policy"],
                    seed_state.obs_stats, {**own, "policy": config.policy, "num_modes": config.num_modes,
                                           "policy_std": config.policy_std, "algo": config.algo, "seed_index": i,
                                           **{f"eval_{k}": v for k, v in score.items()}, **made})
        save_reward(os.path.join(work_dir, outputs.artifact_name("reward", i, lanes)), config.algo,
                    seed_state.estimator_state, seed_state.obs_stats,
                    {**own, "gamma": config.gamma, "alpha": float(lane_hparams[i].alpha),
                     "regulariser": resolve(config.algo).regulariser.__name__, "seed_index": i, **made},
                    config, lane_hparams[i])


def _transfer_table(facts: RunFacts, result: dict) -> list:
    """A transfer task pays its own reward (the x velocity), not the source task's: its returns are
    compared with the source expert acting unadapted in the same task, and distances beside them."""
    s, u, e = result["summary"], result["unadapted_expert"], result["expert"]
    return [f"The task's reward is its own (x velocity), unlike the demos' {e['env']}: returns are compared "
            f"with the {e['env']} expert acting unadapted in {facts.env} (mean actions, {u['episodes']} episodes), "
            "not with the demos' return.", "",
            "| | return | distance (x) | episode length |", "|---|---|---|---|",
            f"| {e['env']} expert, unadapted ({facts.env}) | {u['return_mean']:.1f} ± {u['return_std']:.1f} | "
            f"{u['distance_mean']:.2f} ± {u['distance_std']:.2f} | {u['length_mean']:.0f} |",
            f"| {facts.algo} ({facts.env}) | {s['return_mean']:.1f} ± {s['return_std']:.1f} (± {s['return_seed_std']:.1f} "
            f"over seeds) | {s['distance_mean']:.2f} ± {s['distance_std']:.2f} | {s['length_mean']:.0f} |",
            "", f"Return relative to the unadapted expert: {s['return_mean'] / u['return_mean']:.3f}; distance "
            f"relative to it: {s['distance_mean'] / u['distance_mean']:.3f}. An oracle (PPO on the task's reward) "
            "is in the transfer results where it was run."]


def goal_lines(s: dict, e: dict) -> list:
    """report.md's goal table for a MuJoCo goal task (multigoal_ant): shares pooled and by seed."""
    if "goals" not in s:
        return []
    shares = lambda g: " / ".join(f"{x:.2f}" for x in g)
    return ["| goals reached (E / W / N / S) | pooled | by seed |", "|---|---|---|",
            f"| demos | {shares(e['goals']['goal_shares'])} | |",
            f"| learner | {shares(s['goals']['goal_shares'])} | "
            f"{'; '.join(shares(seed) for seed in s['goals']['seed_goal_shares'])} |"] + _near_row(s["goals"]) + [""]


def _near_row(goals: dict) -> list:
    """The goal table's row of paths passing near each goal (`near_goals`), where it was measured."""
    if "near_shares" not in goals:
        return []
    shares = lambda g: " / ".join(f"{x:.2f}" for x in g)
    return [f"| learner, paths within {goals['near_radius']:g} of a goal | {shares(goals['near_shares'])} | "
            f"{'; '.join(shares(seed) for seed in goals['seed_near_shares'])} |"]


# A run's figures, as the report names them, in the order it lists those that were drawn.
_FIGURES = (("learning_curves.png", "learning_curves.png"), ("trajectories.png", "trajectories.png (evaluation paths)"),
            ("reward.png", "reward.png (the learned reward, averaged over actions)"),
            ("policy.png", "policy.png (frames of one episode of the final policy)"), ("policy.gif", "policy.gif"))


def _files_lines(run_dir: str, seeds: int, rescore: str | None) -> list:
    """The report's lines on the files in `run_dir`: the figures drawn, the raw numbers, and the policy and
    reward files by their names (`outputs.artifact_name`), those that were written."""
    figures = [label for name, label in _FIGURES if os.path.exists(os.path.join(run_dir, name))]
    learned = []
    for kind, what in (("policy", "policy"), ("reward", "learned reward")):
        name = outputs.artifact_name(kind, 0, seeds)
        if os.path.exists(os.path.join(run_dir, name)):
            learned.append(f"the {what}: {name}" if seeds == 1 else
                           f"each seed's {what}: {outputs.artifact_name(kind, '<i>', seeds)}")
    lines = [f"Figures: {', '.join(figures)}." if figures else "Figures: none (--no-plots)."]
    lines.append("Raw numbers: metrics.jsonl / metrics.csv (per iteration and seed), eval.json.")
    if learned:
        again = f"; `{rescore}` scores a policy again, also in Gymnasium" if rescore else ""
        lines.append(f"What was learned: {'; '.join(learned)} (`cairl_jax.load_policy` / `load_reward`{again}).")
    return lines + [""]


def _goal_task_body(facts: RunFacts, s: dict, e: dict) -> list:
    return [
        "| | episode length | right-side ratio | success | goal shares |", "|---|---|---|---|---|",
        f"| expert | {e['episode_length_mean']:.2f} ± {e['episode_length_std']:.2f} | {e['right_ratio']:.3f} | "
        f"{e['success']:.3f} | {', '.join(f'{g:.2f}' for g in e['goal_shares'])} |",
        f"| {facts.algo} | {s['episode_length_mean']:.2f} ± {s['episode_length_std']:.2f} | {s['right_ratio']:.3f} "
        f"(± {s['right_ratio_seed_std']:.3f} over seeds) | {s['success']:.3f} | "
        f"{', '.join(f'{g:.2f}' for g in s['goal_shares'])} |", "",
        "Goal shares (E / W / N / S) by seed: "
        + "; ".join(" / ".join(f"{g:.2f}" for g in seed) for seed in s["seed_goal_shares"]) + ".", "",
        *([f"Episodes whose path passed within {s['near_radius']:g} of each goal (E / W / N / S), pooled: "
           + " / ".join(f"{g:.2f}" for g in s["near_shares"]) + "; by seed: "
           + "; ".join(" / ".join(f"{g:.2f}" for g in seed) for seed in s["seed_near_shares"]) + ".", ""]
          if "near_shares" in s else [])]


def _mujoco_body(facts: RunFacts, result: dict) -> list:
    s, e = result["summary"], result["expert"]
    d = e["demos"]
    dropped = ("" if d["falls_dropped"] in (None, 0) else
               f" ({d['falls_dropped']} more were rolled out and dropped because they fell)")
    return [
        f"Physics: {facts.physics or 'fast'}.", "",
        f"Demonstrations: {e['episodes']} episodes from {e['env']}, the expert acting with "
        f"{d['demo_actions']} actions{dropped}: return {d['return_mean']:.1f} ± {d['return_std']:.1f}, "
        f"length {d['length_mean']:.0f} ± {d['length_std']:.0f}, {d['falls']} of {d['episodes']} ending in a fall"
        + (f"; actions clipped to ±{facts.demo_action_bound:g} for training." if facts.demo_action_bound < 1 else "."),
        "",
        *(_transfer_table(facts, result) if is_transfer(facts.env) else [
            "| | return | normalised by the expert | episode length |", "|---|---|---|---|",
            f"| expert ({e['reference']}) | {e['reference_return']:.1f} | 1.000 | |",
            f"| demos ({e['env']}) | {e['return_mean']:.1f} ± {e['return_std']:.1f} | "
            f"{e['return_mean'] / e['reference_return']:.3f} | {e['length_mean']:.0f} |",
            f"| {facts.algo} ({facts.env}) | {s['return_mean']:.1f} ± {s['return_std']:.1f} (± {s['return_seed_std']:.1f} "
            f"over seeds) | {s['normalized_return']:.3f} | {s['length_mean']:.0f} |"]), "",
        f"The final policy's mean-action return is the score; beside it, the {evaluation.describe(result['last_quarter'])}.",
        "",
        *goal_lines(s, e)]


def _grid_lines(facts: RunFacts, result: dict) -> list:
    """The report's table of a grid run: a line per grid value."""
    if not facts.grid_values:
        return []
    goal_task = facts.env in tasks.GOAL_TASKS
    return [f"Grid over {facts.grid_field}, {facts.seeds} seed(s) per value (the table above pools every lane):", "",
            f"| {facts.grid_field} | result |", "|---|---|",
            *[f"| {row['value']:g} | {grid_row_text(row, goal_task)} |" for row in result["grid"]], ""]


def write_report(path: str, facts: RunFacts, result: dict) -> None:
    """report.md of the run whose eval.json holds `result`, in the run directory holding `path`."""
    head = [f"# {facts.algo} on {facts.env}", "",
            f"{facts.lanes} seed(s), {result['iterations_done']} iterations of {facts.num_envs} envs x "
            f"{facts.unroll_length} steps, {result['train_seconds']:.1f} s of training (compile included), "
            f"{facts.eval_episodes} evaluation episodes per seed.", ""]
    if facts.options:
        head += [f"Options: {', '.join(facts.options)}.", ""]
    body = (_goal_task_body(facts, result["summary"], result["expert"]) if facts.env in tasks.GOAL_TASKS
            else _mujoco_body(facts, result))
    files = _files_lines(os.path.dirname(path), facts.lanes, facts.rescore)
    outputs.write_atomic(path, "\n".join(head + body + _grid_lines(facts, result) + files))


def write_figures(work_dir: str, config, hparams, trainer, states, ev: dict, history: dict, key_seed: int,
                  video: bool = False) -> None:
    """learning_curves.png; trajectories.png and reward.png (goal tasks) or policy.png (and policy.gif
    with `video`: MuJoCo tasks) of lane 0, whose `hparams` these are; key_seed: the rendered episode's."""
    from cairl_jax import plots  # matplotlib: only when the figures are drawn

    plots.learning_curves(history, os.path.join(work_dir, "learning_curves.png"),
                          env_steps_per_iteration=config.batch_size)
    first = jax.tree_util.tree_map(lambda x: x[0], states)
    title = f"{config.algo} on {config.env} (seed 0)"
    env = multiseed.make_env(config)
    if "goal_index" in ev:  # every goal task: where the episodes went (obs[:2] is the x, y position)
        plots.trajectories(env, ev["positions"][0][..., :2], ev["length"][0], os.path.join(work_dir, "trajectories.png"),
                           title)
    if config.env not in tasks.GOAL_TASKS:
        render_policy(work_dir, config, trainer, first, key_seed, video)
        return
    if first.estimator_state is not None:
        est = resolve(config.algo).estimator(config, hparams.as_arrays())
        plots.reward_field(env, est, first.estimator_state, trainer.policy, first.params["policy"],
                           first.obs_stats, os.path.join(work_dir, "reward.png"), f"learned reward: {title}")


def render_policy(work_dir: str, config, trainer, state, key_seed: int, video: bool = False) -> None:
    """policy.png (8 frames of one episode of the policy of `state`, one lane's, labelled with their time
    steps); policy.gif with `video`.

    Rendering needs an OpenGL backend; on a headless machine the commands pick one (egl with an NVIDIA
    GPU, else osmesa) unless MUJOCO_GL was set. If none works the run still finishes, with a warning."""
    def act(k, obs):
        return trainer.policy.sample(state.params["policy"], normalization.normalize(state.obs_stats, obs[None]), k)[0][0]

    from envs_mjx import render  # mujoco rendering: only when the figure is drawn

    try:
        render.render_episode(multiseed.make_env(config), act, jax.random.PRNGKey(key_seed),
                              os.path.join(work_dir, "policy.png"),
                              os.path.join(work_dir, "policy.gif") if video else None)
    except Exception as e:  # no GL backend: the numbers matter more than the pictures
        print(f"warning: could not render the policy ({type(e).__name__}: {e}); "
              f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}: install libosmesa6 or set MUJOCO_GL=egl / osmesa",
              file=sys.stderr)
