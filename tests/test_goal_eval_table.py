"""The pooled goal-task table of docs/probes/goal_eval_table.py, on two hand-made seeds."""
import json

from docs.probes import goal_eval_table


def _row(goal_index, near_goal, fell, actions="sample"):
    n = len(goal_index)
    return {"actions": actions, "summary": {"near_radius": 5.0},
            "per_episode": {"return": [10.0 * (i + 1) for i in range(n)], "length": [100.0] * n,
                            "fell": fell, "goal_index": goal_index, "near_goal": near_goal,
                            "goal_distance": [[9.0, 9.0, 9.0, 9.0]] * n}}


def test_pooled_rows_count_goals_near_shares_and_seeds_reaching_every_goal(tmp_path):
    # seed 0 ends at every goal once (4 of 5 episodes), seed 1 at goal 2 only and falls twice
    seed0 = _row([0, 1, 2, 3, -1], [0, 1, 2, 3, 1], [0, 0, 0, 0, 1])
    seed1 = _row([2, -1, -1, -1, -1], [2, 2, -1, -1, -1], [0, 1, 1, 0, 0])
    cells = goal_eval_table.pooled_rows([seed0, seed1])
    assert cells[0] == "30.0"  # returns 10, 20, ..., 50 in each seed
    assert cells[1] == "100"
    assert cells[3] == f"{5 / 10:.3f}"  # success: 5 of 10 episodes end at a goal
    assert cells[4] == "0.100 0.100 0.200 0.100"
    assert cells[2] == f"{3 / 10:.2f}"  # fell and not at a goal: seed 0's last, seed 1's two
    assert cells[5] == "0.70; 0.100 0.200 0.300 0.100"
    assert cells[6] == "1 of 2"
    path = tmp_path / "eval.json"
    path.write_text(json.dumps({"rows": [seed0, seed1, _row([-1], [-1], [1], actions="mean")]}))
    goal_eval_table.main(str(tmp_path / "t.md"), [("run", str(path))])
    table = (tmp_path / "t.md").read_text()
    assert "| run | mean | 10.0 | 100 | 1.00 | 0.000 |" in table and "| run | sample |" in table
    assert "within 5.0 of a goal" in table
