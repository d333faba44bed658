#!/usr/bin/env python3
"""Distils the lookahead's decisions into a decision rule without foresight.

Reads the CSV of `sim/examples/distill.rs log`, one row per decision at which the
deciding agent could chase or escape, with the outcome of each choice played out.
Fits a regression tree of the win gain of escaping over chasing (or, with
`--target return`, of the gain in the game's return) on what the agent sees at that
moment (its privileged columns left out), reports the gain that
five-fold cross-validation (grouped by episode) expects from escaping where the
tree predicts a gain, and writes the tree as the node file that
`distill rule SCALE EPISODES tree:FILE` plays.

Run by hand (needs pandas and scikit-learn), never in CI:
    python3 docs/results/distill_fit.py /tmp/v12.csv /tmp/v12.tree [--no-time]
"""

import argparse

import numpy as np
import pandas as pd
from sklearn.model_selection import GroupKFold
from sklearn.tree import DecisionTreeRegressor, export_text

# The feature columns in the order of `Features::values` in distill.rs.
COLUMNS = (
    "step,reload,vitality,enemies_seen,allies_seen,engaged_allies_seen,nearest,aim,"
    "threat,nearest_vitality,enemy_vitality_seen,ally_vitality_seen,blue_alive,"
    "red_alive,previous,enemies_in_range,enemies_aiming,allies_near_target,nearest_reload"
).split(",")
# What the deciding agent cannot see.
PRIVILEGED = {"blue_alive", "red_alive", "nearest_reload"}
# What the learner's observation does not hold (the step, the macro-action that ended).
TIME = {"step", "previous"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("tree")
    ap.add_argument("--no-time", action="store_true", help="leave out step and previous")
    ap.add_argument("--depth", type=int, default=4)
    ap.add_argument("--min-leaf", type=int, default=200)
    ap.add_argument(
        "--target",
        choices=["win", "return"],
        default="win",
        help="fit the gain in wins (default) or in the game's return, the learner's objective",
    )
    args = ap.parse_args()

    d = pd.read_csv(args.csv)
    d = d[(d.escape_outcome >= 0) & (d.chase_outcome >= 0)]
    wins = ((d.escape_outcome == 2).astype(int) - (d.chase_outcome == 2).astype(int)).values
    gain = wins if args.target == "win" else (d.escape_return - d.chase_return).values
    drop = PRIVILEGED | (TIME if args.no_time else set())
    features = [c for c in COLUMNS if c not in drop]
    x = d[features].values
    episodes = d.episode.nunique()

    def tree() -> DecisionTreeRegressor:
        return DecisionTreeRegressor(
            max_depth=args.depth, min_samples_leaf=args.min_leaf, random_state=0
        )

    predicted = np.zeros(len(d))
    for train, test in GroupKFold(5).split(x, gain, d.episode):
        predicted[test] = tree().fit(x[train], gain[train]).predict(x[test])
    picked = predicted > 0
    per_decision = len(d) / episodes
    print(
        f"{len(d)} decisions in {episodes} episodes ({per_decision:.1f} per episode); "
        f"escaping instead of chasing: win gain {wins.mean():+.3f} on average, "
        f"{np.maximum(wins, 0).mean() * per_decision:+.3f} wins per episode with foresight"
    )
    print(
        f"cross-validated tree of the {args.target} gain: escapes at {picked.mean():.3f} "
        f"of the decisions, {(wins * picked).mean() * per_decision:+.4f} wins per episode "
        "(one deviation at a time from the base rule)"
    )

    fitted = tree().fit(x, gain)
    print(export_text(fitted, feature_names=features, decimals=2))
    t = fitted.tree_
    with open(args.tree, "w") as f:
        for k in range(t.node_count):
            leaf = t.feature[k] < 0
            feature = -1 if leaf else COLUMNS.index(features[t.feature[k]])
            left, right = (0, 0) if leaf else (t.children_left[k], t.children_right[k])
            f.write(f"{feature},{t.threshold[k]:.6f},{left},{right},{t.value[k][0][0]:.6f}\n")


if __name__ == "__main__":
    main()
