#!/usr/bin/env python3
"""When blue escapes: escape macro-actions started before and after a step, per policy.

The distilled rule escapes only in the first 100 steps (`EarlyRule`, learning.md
"Without foresight"); this counts, in recorded evaluation episodes, how many escapes
a policy starts before that step and how many after, so a learned policy can be held
against the rule's time split.
Usage: python3 docs/results/escape_timing.py [--step 100] DIR [DIR ...]
(DIR: `swarm eval ... --record DIR`, one episode-NNNNN.json per episode)."""
import argparse, json, os

ap = argparse.ArgumentParser()
ap.add_argument("--step", type=int, default=100, help="the split step (the rule's: 100)")
ap.add_argument("dirs", nargs="+")
args = ap.parse_args()

for d in args.dirs:
    early = late = episodes = 0
    for name in sorted(os.listdir(d)):
        if not (name.startswith("episode-") and name.endswith(".json")):
            continue
        rec = json.load(open(os.path.join(d, name)))
        n = rec["n"]  # blue robots come first
        prev = [None] * n
        for frame in rec["frames"]:
            for i, r in enumerate(frame["robots"][:n]):
                m = r["macro_action"] if r["alive"] else None
                if m == "escape" and prev[i] != "escape":
                    if frame["step"] < args.step:
                        early += 1
                    else:
                        late += 1
                prev[i] = m
        episodes += 1
    print(f"{d}: {episodes} episodes, escapes started before step {args.step}: {early}, "
          f"from it on: {late}")
