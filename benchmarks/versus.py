"""One benchmark, this tree against another, in one run: rounds alternate between them, so a machine whose speed
moves (other work on its cores) moves both alike; each figure is the median of its rounds, with new / old.

Run on demand, from the repository root:

    git worktree add /tmp/old COMMIT && python /tmp/old/hatch_build.py   # the old tree and its banded solver
    python benchmarks/versus.py /tmp/old joint.py --rounds 3 -- --skip-10min
    python benchmarks/versus.py /tmp/old batch.py --new /tmp/new -- --lines 320   # /tmp/new: a worktree of HEAD

The benchmark (a script of benchmarks/ printing a JSON object last) is this tree's, run on each tree's package
(the old one through PYTHONPATH), so both are measured the same way. Prints one row per figure; the last line
is a JSON object {figure: {"old": …, "new": …, "ratio": …}}.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def run(tree: Path, script: str, args: list[str]) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1")}
    done = subprocess.run([sys.executable, str(HERE / script), *args], env=env, cwd=tree, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{script} on {tree} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def leaves(figures: dict, prefix: str = "") -> dict[str, float]:
    """Every number of a nested figures object, by its dotted path."""
    out = {}
    for key, value in figures.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(leaves(value, path + "."))
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out[path] = float(value)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path, help="the other tree (a git worktree with its _banded.so built)")
    parser.add_argument("script", help="a benchmark of benchmarks/, e.g. joint.py")
    parser.add_argument("--new", type=Path, default=REPO, help="the tree measured as new (default: this one; a clean "
                        "worktree of HEAD leaves out work in progress)")
    parser.add_argument("--rounds", type=int, default=3)
    argv = sys.argv[1:]
    ours, theirs = (argv[: argv.index("--")], argv[argv.index("--") + 1 :]) if "--" in argv else (argv, [])
    options = parser.parse_args(ours)
    options.args = theirs  # the benchmark's own arguments, after --
    rounds: dict[str, list[dict]] = {"old": [], "new": []}
    for k in range(options.rounds):
        trees = [("old", options.old.resolve()), ("new", options.new.resolve())]
        for name, tree in trees if k % 2 == 0 else trees[::-1]:
            rounds[name].append(leaves(run(tree, options.script, options.args)))
            print(f"round {k + 1}/{options.rounds}: {name} done", file=sys.stderr, flush=True)
    keys = [k for k in rounds["new"][0] if all(k in r for r in rounds["old"] + rounds["new"])]
    table = {}
    for key in keys:
        old = statistics.median(r[key] for r in rounds["old"])
        new = statistics.median(r[key] for r in rounds["new"])
        table[key] = {"old": old, "new": new, "ratio": new / old if old else None}
        ratio = f"{new / old:6.2f}" if old else "     -"
        print(f"{key:<50} old {old:12.4g}   new {new:12.4g}   new/old {ratio}")
    print(json.dumps(table))


if __name__ == "__main__":
    main()
