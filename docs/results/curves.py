"""Win rate against training episodes per scale, with the yardsticks as lines.

Reads the protocol runs of docs/results/protocol.sh (one JSON line per run, files
named ARM-SCALE.jsonl in docs/results/curves/runs/, their run folders' train.jsonl
beside them when present), the yardsticks' evaluations on the same protocol layouts
(yard-POLICY-SCALE.json) and the plain `ours` cells of docs/results/table2/; writes
docs/results/curves/curve.csv (protocol win rate per arm and budget, mean and std over
seeds), validation.csv (the periodic greedy evaluations on the 20 validation layouts
during training, mean over seeds) and one figure per scale (SCALE.png).
Usage: python3 docs/results/curves.py   (needs matplotlib)
"""
import csv, glob, json, os, statistics
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "curves")
RUNS = os.path.join(OUT, "runs")
BOUND = {"v4": 0.42, "v8": 0.83, "v12": 0.85}  # winnable bound, learning.md
ARMS = {  # file stem -> (label, colour)
    "plain-paper": ("ours, plain four", "#64748b"),
    "targeted-paper": ("ours, targeted", "#2563eb"),
    "targeted-long": ("ours, targeted", "#2563eb"),
    "targeted-long1000": ("ours, targeted", "#1e3a8a"),
    "targeted-long600u4": ("ours, targeted", "#0891b2"),
    "targeted-long2000u4": ("ours, targeted", "#0e7490"),
    "budget-long": ("ours", "#ea580c"),
}
# Targeted schedules, in legend order: file stem -> (episodes, updates per episode).
# The paper's budget first; then more episodes on fresh layouts (`long`, 300 x 8,
# was budget `long` until 2026-12-24; its files keep the name).
SCHEDULES = {"paper": (90, 8), "long": (300, 8), "long1000": (1000, 8),
             "long600u4": (600, 4), "long2000u4": (2000, 4)}
# Budget `long` (learn/configs/budgets/long.toml): the 600 x 4 targeted schedule with
# the time and the rule margin at weight 3; arm -> (file stem, training episodes).
RECIPES = {"budget-long": ("epyc512-targeted-time-rule3-600u4", 600)}


def budget_label(arm):
    """The budget, or the schedule of episodes and updates."""
    if arm == "budget-long":
        return "long budget (600 x 4, targeted, time, rule margin)"
    budget = arm.split("-")[1]
    if budget == "paper":
        return "paper budget"
    episodes, updates = SCHEDULES[budget]
    return f"fresh layouts, {episodes:,} episodes x {updates} updates"


def run_win_rates(path):
    """The protocol win rate of each run in a runs file (one JSON line per run)."""
    return [json.loads(l)["eval"]["win_rate_mean"] for l in open(path) if l.strip()]


def by_episode(paths):
    """Validation win rates from CSVs with `episode` and `win_rate` columns, as
    (episode, [win rate per run]) in episode order."""
    by_ep = {}
    for path in paths:
        for r in csv.DictReader(open(path)):
            by_ep.setdefault(int(r["episode"]), []).append(float(r["win_rate"]))
    return sorted(by_ep.items())


def protocol_points():
    rows = []
    for scale in ["v4", "v8", "v12"]:
        plain = []
        for d in sorted(glob.glob(os.path.join(HERE, "table2", "cells", f"ours-{scale}-s*"))):
            plain.append(json.load(open(os.path.join(d, "eval.json")))["win_rate_mean"])
        if plain:
            rows.append((scale, "plain-paper", 90, plain))
        files = [(f"targeted-{budget}", f"targeted-{budget}", episodes)
                 for budget, (episodes, _) in SCHEDULES.items()]
        files += [(arm, stem, episodes) for arm, (stem, episodes) in RECIPES.items()]
        for arm, stem, episodes in files:
            path = os.path.join(RUNS, f"{stem}-{scale}.jsonl")
            if os.path.exists(path):
                w = run_win_rates(path)
                if w:
                    rows.append((scale, arm, episodes, w))
    return rows


def validation_rows():
    """Periodic evaluations: plain from the table2 cells' evals.csv, targeted from
    the validation CSVs written next to the runs (validation-ARM-BUDGET-SCALE.csv,
    and STEM-SCALE.validation.csv for the RECIPES)."""
    out = []
    for scale in ["v4", "v8", "v12"]:
        cells = glob.glob(os.path.join(HERE, "table2", "cells", f"ours-{scale}-s*"))
        out += [(scale, "plain-paper", e, v)
                for e, v in by_episode(os.path.join(d, "evals.csv") for d in cells)]
        for path in glob.glob(os.path.join(RUNS, f"validation-*-{scale}.csv")):
            arm = os.path.basename(path)[len("validation-"):-len(f"-{scale}.csv")]
            out += [(scale, arm, e, v) for e, v in by_episode([path])]
        for arm, (stem, _) in RECIPES.items():
            path = os.path.join(RUNS, f"{stem}-{scale}.validation.csv")
            if os.path.exists(path):
                out += [(scale, arm, e, v) for e, v in by_episode([path])]
    return out


def yardsticks(scale):
    y = {}
    for p in ["chase", "rule", "random"]:
        path = os.path.join(RUNS, f"yard-{p}-{scale}.json")
        if os.path.exists(path):
            y[p] = json.load(open(path))["win_rate_mean"]
    return y


def main():
    pts, val = protocol_points(), validation_rows()
    with open(os.path.join(OUT, "curve.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["scale", "arm", "episodes", "seeds", "win_rate_mean", "win_rate_std", "per_seed"])
        for scale, arm, e, v in pts:
            sd = statistics.stdev(v) if len(v) > 1 else 0.0
            w.writerow([scale, arm, e, len(v), f"{statistics.mean(v):.4f}", f"{sd:.4f}", " ".join(f"{x:.2f}" for x in v)])
        for scale in ["v4", "v8", "v12"]:
            for p, x in yardsticks(scale).items():
                w.writerow([scale, f"yardstick-{p}", "", "", f"{x:.4f}", "", ""])
            w.writerow([scale, "winnable-bound", "", "", f"{BOUND[scale]:.4f}", "", ""])
    with open(os.path.join(OUT, "validation.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["scale", "arm", "episode", "seeds", "win_rate_mean"])
        for scale, arm, e, v in val:
            w.writerow([scale, arm, e, len(v), f"{statistics.mean(v):.4f}"])
    for scale in ["v4", "v8", "v12"]:
        fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
        for arm in ARMS:
            label, colour = ARMS[arm]
            v = [(e, statistics.mean(x)) for s, a, e, x in val if s == scale and a == arm and len(x) > 0]
            if v:
                ax.plot([e for e, _ in v], [x for _, x in v], color=colour, alpha=0.35, lw=1,
                        ls="-" if arm != "plain-paper" else ":")
        for s, arm, e, v in pts:
            if s != scale:
                continue
            label, colour = ARMS[arm]
            m = statistics.mean(v)
            sd = statistics.stdev(v) if len(v) > 1 else 0.0
            ax.errorbar([e], [m], yerr=[sd], fmt="o" if "targeted" in arm else "s", color=colour, capsize=4,
                        label=f"{label}, {budget_label(arm)}: {100*m:.1f} % ({len(v)} seed{'s' if len(v) > 1 else ''})")
        styles = {"chase": ("#dc2626", "--"), "rule": ("#16a34a", "--"), "random": ("#a3a3a3", ":")}
        for p, x in yardsticks(scale).items():
            c, ls = styles[p]
            ax.axhline(x, color=c, ls=ls, lw=1.2, label=f"{'always chase' if p == 'chase' else p}: {100*x:.0f} %")
        ax.axhline(BOUND[scale], color="#7c3aed", ls="-.", lw=1, label=f"winnable bound: {100*BOUND[scale]:.0f} %")
        last = max([e for s, _, e, _ in pts if s == scale] + [300])
        ax.set_xlim(0, 320 if last <= 300 else 1.05 * last)
        ax.set_ylim(0, 1)
        ax.set_xlabel("training episodes")
        ax.set_ylabel("win rate")
        ax.set_title(f"{scale.upper()}: protocol win rate (markers, 100 layouts) and validation (thin lines, 20 layouts)", fontsize=8.5)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(os.path.join(OUT, f"{scale}.png"))
        plt.close(fig)


if __name__ == "__main__":
    main()
