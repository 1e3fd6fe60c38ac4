"""Compare two folders of ``kinodyn run all --no-figures --out DIR`` array by array.

    python tools/compare_runs.py RUNS_A RUNS_B [--tolerance X]

Every array of every ``*.npz`` (the trace metadata aside: it names the checkout's path) and
every ``metrics.json`` (its ``meta`` aside). Without ``--tolerance`` arrays must be equal bit
for bit (``tobytes()``, so signed zeros and NaN payloads count); with it, the largest absolute
difference of each differing array is printed. Exit status 1 when anything differs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    parser.add_argument("--tolerance", type=float, default=None)
    args = parser.parse_args(argv)
    arrays, differ = 0, []
    for run in sorted(p for p in args.a.iterdir() if p.is_dir()):
        other = args.b / run.name
        if not other.is_dir():
            differ.append(f"{run.name}: missing in {args.b}")
            continue
        for f in sorted(run.glob("*.npz")):
            x, y = np.load(f), np.load(other / f.name)
            for k in x.files:
                if k == "__meta__":
                    continue
                arrays += 1
                if k not in y.files:
                    differ.append(f"{run.name}/{f.name}:{k} missing")
                    continue
                u, v = x[k], y[k]
                if u.shape == v.shape and u.tobytes() == v.tobytes():
                    continue
                if u.shape != v.shape:
                    differ.append(f"{run.name}/{f.name}:{k} shape {u.shape} vs {v.shape}")
                elif u.dtype.kind == "f":
                    worst = float(np.nanmax(np.abs(u - v))) if u.size else 0.0
                    if args.tolerance is None or worst > args.tolerance:
                        differ.append(f"{run.name}/{f.name}:{k} max |diff| {worst:.3g}")
                else:
                    differ.append(f"{run.name}/{f.name}:{k}")
        for f in run.glob("metrics.json"):
            m, n = (json.loads(p.read_text()) for p in (f, other / f.name))
            m.pop("meta", None), n.pop("meta", None)
            if m != n:
                keys = sorted(k for k in set(m) | set(n) if m.get(k) != n.get(k))
                differ.append(f"{run.name}/metrics.json: {', '.join(keys)}")
    print(arrays, "arrays compared;", "all equal" if not differ else f"{len(differ)} differ:")
    for line in differ:
        print("  ", line)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
