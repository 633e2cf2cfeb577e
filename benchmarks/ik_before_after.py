"""Before/after table of ``benchmarks/ik_profile.py``: each tree's own script, run alternately, medians of the rounds.

    python benchmarks/ik_before_after.py --before ../old-checkout            # 5 rounds, both backends
    python benchmarks/ik_before_after.py --before ../old --rounds 3 --arms panda,ur5 --backends numba

``--before`` (and ``--after``, default: this repository) is a checkout of rmms. Round k runs the
before tree's ``benchmarks/ik_profile.py --no-rtb --targets T --single S --backend B``, then the
after tree's, for every backend; the trees alternate so that both see the same machine load over
time (shared machines are noisy: a single pair of runs can differ by 2x). Each run is a fresh
process with ``PYTHONPATH`` set to its tree. The table shows, per arm and backend, the median over
the rounds of the batch time per target and of the median single-target time, the ratio
after / before of those medians, and the worst verified fraction seen (ik_profile checks every
solution with the modular FK).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
LINE = re.compile(
    r"^(?P<arm>\S+)\s+(?P<backend>numpy|numba)\s+batch:\s+(?P<ok_b>[\d.]+)% verified.*?(?P<batch>[\d.]+) µs/target \| "
    r"single \(\d+\):\s+(?P<ok_s>[\d.]+)%, median\s+(?P<single>[\d.]+) µs")


def run_profile(tree: Path, backend: str, args: argparse.Namespace) -> list[dict]:
    """One run of the tree's own ik_profile.py; its result lines as dicts."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    env.pop("RMMS_IK_BACKEND", None)
    env.pop("RMMS_NO_NUMBA", None)
    cmd = [sys.executable, str(tree / "benchmarks" / "ik_profile.py"), "--no-rtb", "--targets", str(args.targets),
           "--single", str(args.single), "--backend", backend, "--arms", args.arms]
    out = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, check=True).stdout
    rows = []
    for line in out.splitlines():
        m = LINE.match(line.strip())
        if m:
            rows.append({k: (v if k in ("arm", "backend") else float(v)) for k, v in m.groupdict().items()})
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--before", type=Path, required=True, help="checkout of the old tree")
    p.add_argument("--after", type=Path, default=REPO, help="checkout of the new tree (default: this one)")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--arms", default="panda,ur5,puma560,rmms_6dof,rmms_7dof")
    p.add_argument("--backends", default="numpy,numba")
    p.add_argument("--targets", type=int, default=300)
    p.add_argument("--single", type=int, default=100)
    args = p.parse_args(argv)
    trees = {"before": args.before.resolve(), "after": args.after.resolve()}
    results: dict[tuple[str, str, str], list[dict]] = {}
    start = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    for k in range(args.rounds):
        for backend in args.backends.split(","):
            for label, tree in trees.items():
                for row in run_profile(tree, backend, args):
                    results.setdefault((row["arm"], row["backend"], label), []).append(row)
        print(f"round {k + 1}/{args.rounds} done", file=sys.stderr, flush=True)
    print(f"# {args.rounds} alternating rounds from {start}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}; before = {trees['before']}")
    backends = args.backends.split(",")
    head = " | ".join(f"{b} batch µs/target | {b} one target, median µs" for b in backends)
    print(f"| arm | {head} |")
    print("|---|" + "---|" * (2 * len(backends)))
    worst = 100.0
    for arm in args.arms.split(","):
        cells = []
        for backend in backends:
            before, after = results.get((arm, backend, "before"), []), results.get((arm, backend, "after"), [])
            if not before or not after:
                cells += ["n/a", "n/a"]
                continue
            worst = min([worst] + [r[k] for r in before + after for k in ("ok_b", "ok_s")])
            for key in ("batch", "single"):
                b = statistics.median(r[key] for r in before)
                a = statistics.median(r[key] for r in after)
                cells.append(f"{b:.0f} → {a:.0f} ({a / b:.2f}×)")
        print(f"| {arm} | " + " | ".join(cells) + " |")
    print(f"\nworst verified fraction over every run: {worst:.2f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
