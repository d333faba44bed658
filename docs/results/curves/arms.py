"""Targeted minus plain `ours` on the same protocol layouts (plain: the `ours` cells of
docs/results/table2/): layouts paired, seeds resampled within each arm (two-level
bootstrap, 4,000 resamples), 95 % interval.
Usage: python3 docs/results/curves/arms.py docs/results/curves/runs/targeted-paper-v8.jsonl v8"""
import glob, json, os, random, sys

CELLS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "table2", "cells")
runs = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
A = [[o == "win" for o in r["eval"]["outcomes"]] for r in runs]
B = [[e["outcome"] == "win" for e in json.load(open(os.path.join(d, "eval.json")))["per_episode"]]
     for d in sorted(glob.glob(os.path.join(CELLS, f"ours-{sys.argv[2]}-s*")))]
L = len(A[0])
assert all(len(x) == L for x in A + B), "the same protocol layouts"


def diff(sa, sb, ls):
    return sum(sum(A[s][l] for s in sa) / len(sa) - sum(B[s][l] for s in sb) / len(sb) for l in ls) / len(ls)


rng = random.Random(3)
bs = sorted(diff([rng.randrange(len(A)) for _ in A], [rng.randrange(len(B)) for _ in B],
                 [rng.randrange(L) for _ in range(L)]) for _ in range(4000))
print(f"{sys.argv[1]} minus plain {sys.argv[2]}: {100 * diff(range(len(A)), range(len(B)), range(L)):+.1f} "
      f"points, 95 % [{100 * bs[100]:+.1f}, {100 * bs[3899]:+.1f}]")
