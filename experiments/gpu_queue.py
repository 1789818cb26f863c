"""The queue of owed GPU work: every device call still owed, in the order GPU time goes to it, with
its state and every call made for it, kept in `experiments/gpu/queue.json` (tracked by git, so a
fresh clone knows where to go on).

    python -m experiments.gpu_queue                  # the queue as a table
    python -m experiments.gpu_queue next             # the next item's device command, to run as is
    python -m experiments.gpu_queue record ID RESULT --card "NVIDIA H200" [--wall-s S] [--note TEXT] [--date YYYY-MM-DD]

RESULT is what the call did: `done` (the item ran to its end; it is not run again), `stopped` (it ran
but was cut or taken back: it stays next), `no-machine` (no device came: it stays next) or `blocked`
(it cannot run for a reason other than availability, given in --note; the queue goes on past it).
--wall-s is the call's own seconds on the device (the run's wall_s); the table sums them per item and in all.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import tempfile

QUEUE_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "gpu", "queue.json")
STATES = ("left", "done", "blocked")
RESULTS = {"done": "done", "stopped": "left", "no-machine": "left", "blocked": "blocked"}
# What every device call does around an item's own command: the wheels and GL libraries carried in
# (`.whl`, `.gl`), CUDA MPS where it starts (concurrent processes share the card), a scratch folder.
DEVICE_PREFIX = "source experiments/gpu/device_setup.sh && (nvidia-cuda-mps-control -d || true); OUT_DIR=/tmp/o "
DEVICE_SUFFIX = "; ls -la $OUT"
ITEM_FIELDS = ("id", "what", "command", "state", "calls")


def read(path: str = QUEUE_FILE) -> list:
    """The queue's items, checked: each has ITEM_FIELDS, a unique id, a state in STATES, and calls
    with a date and a result in RESULTS. Raises ValueError naming the file, the item and the field."""
    try:
        with open(path) as f:
            items = json.load(f)["items"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: not a queue file ({type(e).__name__}: {e})") from None
    seen = set()
    for i, item in enumerate(items):
        where = f"{path}: item {i} ({item.get('id', '?') if isinstance(item, dict) else '?'})"
        missing = [f for f in ITEM_FIELDS if not isinstance(item, dict) or f not in item]
        if missing:
            raise ValueError(f"{where}: missing {', '.join(missing)}")
        if item["id"] in seen:
            raise ValueError(f"{where}: id used twice")
        seen.add(item["id"])
        if item["state"] not in STATES:
            raise ValueError(f"{where}: state {item['state']!r} is not one of {', '.join(STATES)}")
        for call in item["calls"]:
            if call.get("result") not in RESULTS or "date" not in call:
                raise ValueError(f"{where}: a call needs a date and a result in {', '.join(RESULTS)}; got {call}")
    return items


def write(items: list, path: str = QUEUE_FILE) -> None:
    """Writes the queue atomically (a reader never sees half a file)."""
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump({"items": items}, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)


def next_item(items: list):
    """The first item left, or None when every item is done or blocked."""
    return next((item for item in items if item["state"] == "left"), None)


def device_command(item: dict) -> str:
    """The whole command of a device call for `item` (run in the repository root, carrying .whl and .gl)."""
    return DEVICE_PREFIX + item["command"] + DEVICE_SUFFIX


def record(items: list, item_id: str, result: str, card: str | None = None, date: str | None = None,
           note: str | None = None, wall_s: float | None = None) -> list:
    """`items` with one call of `item_id` added and its state moved by RESULTS[result]. Raises ValueError
    for an unknown id or result, a done item recorded again, or `blocked` without a note."""
    by_id = {item["id"]: item for item in items}
    if item_id not in by_id:
        raise ValueError(f"no queue item {item_id!r}; ids: {', '.join(by_id)}")
    if result not in RESULTS:
        raise ValueError(f"result {result!r} is not one of {', '.join(RESULTS)}")
    if result == "blocked" and not note:
        raise ValueError("a blocked item needs --note saying why it cannot run")
    if wall_s is not None and not 0 <= wall_s < float("inf"):
        raise ValueError(f"--wall-s must be a number of seconds >= 0; got {wall_s}")
    item = by_id[item_id]
    if item["state"] == "done":
        raise ValueError(f"queue item {item_id!r} is already done")
    call = {"date": date or datetime.date.today().isoformat(), "result": result}
    call.update({k: v for k, v in (("card", card), ("note", note)) if v})
    if wall_s is not None:
        call["wall_s"] = wall_s
    updated = {**item, "state": RESULTS[result], "calls": [*item["calls"], call]}
    return [updated if it["id"] == item_id else it for it in items]


def table(items: list) -> str:
    """The queue as a Markdown table: order, id, state, the calls made (date, card, result), the seconds
    they ran on the device (where recorded), what; then the recorded seconds in all."""
    lines = ["| # | id | state | calls | device s | what |", "|---|---|---|---|---|---|"]
    for i, item in enumerate(items, 1):
        calls = "; ".join(" ".join(str(c[k]) for k in ("date", "card", "result") if c.get(k)) for c in item["calls"])
        wall = sum(c.get("wall_s", 0.0) for c in item["calls"])
        lines.append(f"| {i} | `{item['id']}` | {item['state']} | {calls or '-'} | {wall:.0f} | {item['what']} |")
    timed = [c["wall_s"] for item in items for c in item["calls"] if "wall_s" in c]
    return "\n".join(lines) + f"\n\nDevice seconds recorded: {sum(timed):.0f} over {len(timed)} calls."


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.gpu_queue", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--file", default=QUEUE_FILE, help="the queue file (default experiments/gpu/queue.json)")
    sub = p.add_subparsers(dest="action")
    sub.add_parser("show", help="the queue as a table (the default action)")
    sub.add_parser("next", help="print the next item's id and its whole device command")
    rec = sub.add_parser("record", help="record a device call for an item and move its state")
    rec.add_argument("id", help="the item's id (see `show`)")
    rec.add_argument("result", choices=tuple(RESULTS), help="what the call did")
    rec.add_argument("--card", default=None, help="the card it ran on, e.g. 'NVIDIA H200' (from gpu.txt)")
    rec.add_argument("--date", default=None, help="the call's date, YYYY-MM-DD (default today)")
    rec.add_argument("--note", default=None, help="what came back or went wrong; required for 'blocked'")
    rec.add_argument("--wall-s", type=float, default=None, metavar="S", help="the call's seconds on the device (its wall_s)")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        items = read(args.file)
        if args.action == "record":
            write(record(items, args.id, args.result, args.card, args.date, args.note, args.wall_s), args.file)
            print(f"recorded {args.result} for {args.id}")
        elif args.action == "next":
            item = next_item(items)
            if item is None:
                print("nothing left in the queue", file=sys.stderr)
                return 1
            print(f"{item['id']}: {item['what']}\n{device_command(item)}")
        else:
            print(table(items))
    except ValueError as e:
        print(f"python -m experiments.gpu_queue: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
