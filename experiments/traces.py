"""Where a profiled train call spent its time, per stage of the train step and per XLA op.

    python -m experiments.bench train --envs hopper --num-envs 32768 --algos cairl --trace /tmp/trace
    python -m experiments.traces /tmp/trace/hopper_32768_cairl_s1 [--top 15] [--json out.json]

Reads the profiler's `*.trace.json.gz` under DIR and the `program.hlo.txt` that `bench train --trace`
writes beside it. Each XLA op event of the trace is charged its self time (its duration less that of
the op events nested in it on the same thread), and is attributed to the stage named in its HLO
metadata (`Trainer.step`'s named scopes: act, update_reward, update_policy; anything else is
"other"). Times are summed per trace process (host CPU, each GPU), because a GPU trace holds both
the host's launches and the device's kernels.

On a GPU, XLA runs runs of ops as CUDA graphs ("command buffers"): their kernels carry the
command buffer's name as `hlo_op`. Such a kernel is charged to the HLO instruction its name
spells (XLA names a fusion's kernel after the instruction, with '_' for '.'), and a library
kernel inside one (cuBLAS, cuSOLVER, copies) to its command buffer, under the stage that holds
most of the buffer's named kernels' time.
"""
from __future__ import annotations

import argparse
import collections
import glob
import gzip
import json
import os
import re
import sys

STAGES = ("act", "update_reward", "update_policy")
# An HLO instruction: optional 'ROOT', optional '%', its name, '=', ...; a computation header: 'name (' or
# 'ENTRY name ('; called computations: calls=, body=, condition=, to_apply=.
_INSTRUCTION = re.compile(r'^\s*(?:ROOT\s+)?%?([\w.\-]+)\s*=')
_OP_NAME = re.compile(r'op_name="([^"]*)"')
_COMPUTATION = re.compile(r'^(?:ENTRY\s+)?%?([\w.\-]+)\s*[({]')
_CALLS = re.compile(r'(?:calls|body|condition|to_apply)=%?([\w.\-]+)')
_OPERAND = re.compile(r'%([\w.\-]+)')


def stage_of_ops(hlo_text: str) -> dict:
    """{HLO instruction name: stage} from a compiled program's text: an instruction's own op_name
    metadata; else (fusions often carry none) the most common stage of the computation it calls;
    else that of its operands, followed back through the graph."""
    own, calls, operands, members = {}, {}, {}, collections.defaultdict(list)
    computation = None
    for line in hlo_text.splitlines():
        m = _INSTRUCTION.match(line)
        if m is None:
            c = _COMPUTATION.match(line)
            if c and not line.startswith(" "):
                computation = c.group(1)
            continue
        name = m.group(1)
        op_name = _OP_NAME.search(line)
        if op_name:
            parts = op_name.group(1).split("/")
            own[name] = next((st for st in STAGES if st in parts), "other")
            members[computation].append(own[name])
        called = _CALLS.search(line)
        if called:
            calls[name] = called.group(1)
        body = line.split("=", 1)[1].split("metadata=")[0]
        operands[name] = [o for o in _OPERAND.findall(body) if o != name]
    majority = {c: collections.Counter(v).most_common(1)[0][0] for c, v in members.items()}
    out = dict(own)
    for name, comp in calls.items():
        if name not in out and comp in majority:
            out[name] = majority[comp]

    def from_operands(name, seen):
        for o in operands.get(name, ()):
            if o in seen:
                continue
            seen.add(o)
            found = out.get(o) or from_operands(o, seen)
            if found:
                return found
        return None

    for name in operands:
        if name not in out:
            found = from_operands(name, {name})
            if found:
                out[name] = found
    return out


def self_times(events) -> list:
    """[(event, self_us)] for complete ('X') events with an `hlo_op`: duration minus nested ones'."""
    by_thread = collections.defaultdict(list)
    for e in events:
        if e.get("ph") == "X" and "hlo_op" in (e.get("args") or {}):
            by_thread[(e["pid"], e["tid"])].append(e)
    out = []
    for evs in by_thread.values():
        evs.sort(key=lambda e: (e["ts"], -e.get("dur", 0)))
        stack = []  # [event, end, children_us]
        for e in evs:
            end = e["ts"] + e.get("dur", 0)
            while stack and stack[-1][1] <= e["ts"]:
                done = stack.pop()
                out.append((done[0], done[0].get("dur", 0) - done[2]))
            if stack:
                stack[-1][2] += e.get("dur", 0)
            stack.append([e, end, 0.0])
        out += [(s[0], s[0].get("dur", 0) - s[2]) for s in stack]
    return out


def kernel_names(stage: dict) -> dict:
    """{kernel name: HLO instruction} for the instructions of `stage`: '.' spelt '_'; ambiguous spellings dropped."""
    spelt = collections.defaultdict(list)
    for name in stage:
        spelt[name.replace(".", "_")].append(name)
    return {k: v[0] for k, v in spelt.items() if len(v) == 1}


def charge(timed, stage: dict) -> list:
    """[(op, stage, self_us)] for `self_times` output: kernels of a command buffer resolved as the
    module docstring says; every other event charged to its `hlo_op`."""
    by_kernel = kernel_names(stage)
    resolved, buffer_stages = [], collections.defaultdict(collections.Counter)
    for e, us in timed:
        op = e["args"]["hlo_op"]
        if op not in stage and op.startswith("command_buffer"):
            inner = by_kernel.get(e.get("name", ""))
            if inner is not None:
                buffer_stages[op][stage[inner]] += us
                resolved.append((inner, stage[inner], us))
            else:
                resolved.append((op, None, us))  # a library kernel: its buffer's stage, below
        else:
            resolved.append((op, stage.get(op, "other" if stage else "unknown"), us))
    return [(op, st if st is not None else
             (buffer_stages[op].most_common(1)[0][0] if buffer_stages[op] else "other" if stage else "unknown"), us)
            for op, st, us in resolved]


def summarise(trace_dir: str, top: int = 15) -> dict:
    """Per trace process: self time (ms) per stage and the `top` ops by self time."""
    paths = sorted(glob.glob(os.path.join(trace_dir, "**", "*.trace.json.gz"), recursive=True))
    if not paths:
        raise FileNotFoundError(f"no *.trace.json.gz under {trace_dir}")
    hlo_path = os.path.join(trace_dir, "program.hlo.txt")
    stage = stage_of_ops(open(hlo_path).read()) if os.path.exists(hlo_path) else {}
    with gzip.open(paths[-1]) as f:
        data = json.load(f)
    events = data["traceEvents"] if isinstance(data, dict) else data
    names = {e["pid"]: e["args"]["name"] for e in events if e.get("ph") == "M" and e.get("name") == "process_name"}
    procs = collections.defaultdict(lambda: {"stages_ms": collections.Counter(), "ops_ms": collections.Counter(),
                                             "op_calls": collections.Counter()})
    timed = self_times(events)
    op_stage = {}
    for (e, _), (op, st, us) in zip(timed, charge(timed, stage)):
        p = procs[names.get(e["pid"], str(e["pid"]))]
        p["stages_ms"][st] += us / 1e3
        p["ops_ms"][op] += us / 1e3
        p["op_calls"][op] += 1
        op_stage[op] = st
    result = {"trace": paths[-1], "hlo": hlo_path if stage else None, "processes": {}}
    for name, p in procs.items():
        result["processes"][name] = {
            "total_ms": sum(p["stages_ms"].values()),
            "stages_ms": dict(p["stages_ms"]),
            "top_ops": [{"op": op, "stage": op_stage.get(op, "-"), "ms": ms, "calls": p["op_calls"][op]}
                        for op, ms in p["ops_ms"].most_common(top)]}
    return result


def markdown(summary: dict) -> str:
    lines = [f"Trace `{summary['trace']}`" + ("" if summary["hlo"] else " (no program.hlo.txt: stages unknown)"), ""]
    for name, p in summary["processes"].items():
        total = p["total_ms"] or 1.0
        lines += [f"**{name}**: {p['total_ms']:.1f} ms of XLA op self time", "",
                  "| stage | ms | share |", "|---|---|---|"]
        lines += [f"| {s} | {ms:.1f} | {ms / total:.0%} |" for s, ms in sorted(p["stages_ms"].items(), key=lambda x: -x[1])]
        lines += ["", "| op | stage | ms | calls |", "|---|---|---|---|"]
        lines += [f"| `{o['op']}` | {o['stage']} | {o['ms']:.1f} | {o['calls']} |" for o in p["top_ops"]]
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.traces", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", help="one row's trace directory, as written by `bench train --trace`")
    p.add_argument("--top", type=int, default=15, help="ops listed per process (default 15)")
    p.add_argument("--json", default=None, help="also write the summary to this JSON file")
    args = p.parse_args(argv)
    if args.top < 1:
        p.error("--top must be >= 1")
    if args.json:
        from cairl_jax import outputs  # cairl_jax pulls in jax: only with --json (traces is stdlib-only otherwise)
        from experiments import common

        common.check_output_file(p, "json", args.json)
    try:
        summary = summarise(args.dir, args.top)
    except (OSError, ValueError) as e:
        p.error(f"{args.dir}: {e}")
    print(markdown(summary))
    if args.json:
        outputs.write_json(args.json, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
