"""How each macro-action's robots close on their subgoals in recorded battles: share of
robot-steps, median distance to the subgoal, mean closing speed (m/s).
Usage: swarm sim --scenario v4 --episodes 30 --seed 1000 --set lowlevel=L --record DIR --threads 1
       python3 docs/results/lowlevel/closing.py DIR"""
import glob, json, math, statistics, sys
from collections import defaultdict

dist, speed, steps = defaultdict(list), defaultdict(list), defaultdict(int)
for f in glob.glob(sys.argv[1] + "/*.json"):
    rec = json.load(open(f))
    frames, dt = rec["frames"], rec["config"]["world"]["dt"]
    for k in range(1, len(frames)):
        for i, now in enumerate(frames[k]["robots"]):
            if not now["alive"]:
                continue
            before = frames[k - 1]["robots"][i]
            m, q = before["macro_action"], before["subgoal"]
            d0 = math.hypot(q[0] - before["x"], q[1] - before["y"])
            d1 = math.hypot(q[0] - now["x"], q[1] - now["y"])
            dist[m].append(d0)
            speed[m].append((d0 - d1) / dt)
            steps[m] += 1
total = sum(steps.values())
for m in sorted(steps, key=lambda m: -steps[m]):
    print(f"{m}: {100 * steps[m] / total:.1f} % of robot-steps, median distance to the subgoal "
          f"{statistics.median(dist[m]):.1f} m, mean closing speed {statistics.mean(speed[m]):.2f} m/s")
