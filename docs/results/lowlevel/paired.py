"""Two arms of protocol runs (docs/results/protocol.sh lines), the first minus the
second, same seeds and protocol layouts: per (seed, layout) win difference, two-level
bootstrap (seeds, then layouts; 4,000 resamples), 95 % interval; also draws and kills
per episode. Used for the learned low level against the planner, and for issue 15's
levers (docs/results/learning.md).
Usage: python3 docs/results/lowlevel/paired.py docs/results/lowlevel/runs/learned-v4.jsonl docs/results/lowlevel/runs/planner-v4.jsonl"""
import json, random, sys

def load(path):
    runs = sorted((json.loads(l) for l in open(path) if l.strip()), key=lambda r: r["seed"])
    return runs, [[o == "win" for o in r["eval"]["outcomes"]] for r in runs]

ra, A = load(sys.argv[1])
rb, B = load(sys.argv[2])
assert [r["seed"] for r in ra] == [r["seed"] for r in rb], "the same seeds in both arms"
L = len(A[0])

def diff(seeds, layouts):
    return sum(sum(A[s][l] - B[s][l] for s in seeds) / len(seeds) for l in layouts) / len(layouts)

rng = random.Random(7)
bs = sorted(diff([rng.randrange(len(A)) for _ in A], [rng.randrange(L) for _ in range(L)]) for _ in range(4000))
import os
na, nb = (os.path.basename(p).removesuffix(".jsonl") for p in sys.argv[1:3])
for name, runs in ((na, ra), (nb, rb)):
    wr = [r["eval"]["win_rate_mean"] for r in runs]
    m = sum(wr) / len(wr)
    sd = (sum((w - m) ** 2 for w in wr) / max(len(wr) - 1, 1)) ** 0.5
    draws = sum(r["eval"]["draw_rate"] for r in runs) / len(runs)
    kills = sum(r["eval"]["kills_mean"] for r in runs) / len(runs)
    secs = [r["train_seconds"] for r in runs]
    print(f"{name}: W.R. {' / '.join(f'{100 * w:.0f}' for w in wr)} %, mean {100 * m:.1f} +- {100 * sd:.1f}; "
          f"draws {100 * draws:.0f} %, kills {kills:.2f} per episode; training {min(secs):.0f}-{max(secs):.0f} s")
print(f"{na} minus {nb}: {100 * diff(range(len(A)), range(L)):+.1f} points, 95 % [{100 * bs[100]:+.1f}, {100 * bs[3899]:+.1f}]")
