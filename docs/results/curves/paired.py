"""A learned method's protocol wins minus a yardstick's on the same layouts: mean over
seeds and layouts, two-level bootstrap (seeds, then layouts; 4,000 resamples) 95 %
interval. Usage: python3 docs/results/curves/paired.py RUNS.jsonl YARD.json
(RUNS: one JSON line per run from docs/results/protocol.sh; YARD: `swarm eval
--policy chase|rule ... --seed 1000 --json` on the same scale)."""
import json, random, sys

runs = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
yard = json.load(open(sys.argv[2]))
y = [o == "win" for o in yard["outcomes"]]
W = [[o == "win" for o in r["eval"]["outcomes"]] for r in runs]
L = len(y)


def diff(seeds, layouts):
    return sum(sum(W[s][l] for s in seeds) / len(seeds) - y[l] for l in layouts) / len(layouts)


rng = random.Random(7)
bs = sorted(diff([rng.randrange(len(W)) for _ in W], [rng.randrange(L) for _ in range(L)]) for _ in range(4000))
mean = sum(sum(w) / L for w in W) / len(W)
print(f"{sys.argv[1]}: {len(W)} seeds, wins {100 * mean:.1f} %, yardstick {100 * sum(y) / L:.1f} %, "
      f"difference {100 * diff(range(len(W)), range(L)):+.1f} points, 95 % [{100 * bs[100]:+.1f}, {100 * bs[3899]:+.1f}]")
