//! What part of the foresight ceiling can a policy that sees only the present reach?
//!
//! `log` plays the depth-1 lookahead of the `lookahead` example over a base rule
//! (every valid macro-action of a deciding agent valued by playing the episode out
//! with the rule) on layouts 200000+, and writes one CSV row per decision that had a
//! choice: what the deciding agent sees at that moment, and the outcome and return of
//! every valid macro-action. A regression tree fitted to these rows
//! (`docs/results/distill_fit.py`) is the lookahead distilled into a policy without
//! foresight: one step of approximate policy iteration.
//!
//! `rule` plays such a rule (see `Rule`; `tree:FILE` is a fitted tree) on layouts
//! 200000+ or on exactly the layouts of `swarm eval --seed EVAL_SEED`. With
//! `DISTILL_OUTCOMES=FILE` it also writes each episode's outcome (2 win, 1 draw,
//! 0 loss) as one line of digits, for paired comparisons on the same layouts.
//!
//! `cargo run --release -p swarm-sim --example distill -- log v12 1500 chase /tmp/v12.csv`
//! `cargo run --release -p swarm-sim --example distill -- rule v12 1000 tree:/tmp/v12.tree 5000`

mod common;

use common::{fail, layout_seed, play, score, write_outcomes};
use rayon::prelude::*;
use std::io::Write;
use std::sync::Arc;
use swarm_sim::rollout::play_out;
use swarm_sim::yardstick::{chase_or_escape, EarlyRule, Tally};
use swarm_sim::{
    scenario_from, Env, MacroAction, Observation, Outcome, Scenario, Team, World, N_MACRO,
};

/// What agent `i` sees when it decides (its own reload state included, which
/// `perception.obs_reload` can give the learner), plus three privileged values for
/// analysis (the alive counts, the nearest enemy's reload state), which the fitted
/// rules leave out.
#[derive(Clone, Copy, Debug, Default)]
struct Features {
    step: u32,
    reload: u32,
    vitality: u32,
    enemies_seen: u32,
    allies_seen: u32,
    engaged_allies_seen: u32,
    /// Distance to the nearest seen enemy (99 when none).
    nearest: f32,
    /// Cosine of i's angle-off towards the nearest seen enemy.
    aim: f32,
    /// Cosine of the nearest seen enemy's angle-off towards i.
    threat: f32,
    nearest_vitality: u32,
    enemy_vitality_seen: u32,
    ally_vitality_seen: u32,
    blue_alive: u32,
    red_alive: u32,
    previous: usize,
    /// Seen enemies within attack range, and those of them whose front half plane
    /// holds i.
    enemies_in_range: u32,
    enemies_aiming: u32,
    /// Seen allies within attack range of the nearest seen enemy.
    allies_near_target: u32,
    /// The nearest seen enemy's reload state: privileged, for analysis only.
    nearest_reload: u32,
}

/// The number of features, and their names in CSV order.
const FEATURES: usize = 19;
const HEADER: &str = "step,reload,vitality,enemies_seen,allies_seen,engaged_allies_seen,nearest,aim,threat,nearest_vitality,enemy_vitality_seen,ally_vitality_seen,blue_alive,red_alive,previous,enemies_in_range,enemies_aiming,allies_near_target,nearest_reload";

impl Features {
    fn of(world: &World, steps: u32, i: usize) -> Features {
        let me = &world.robots[i];
        let mut f = Features {
            step: steps,
            reload: me.reload,
            vitality: me.vitality,
            nearest: 99.0,
            blue_alive: world.alive_count(Team::Blue) as u32,
            red_alive: world.alive_count(Team::Red) as u32,
            previous: me.macro_action.index(),
            ally_vitality_seen: me.vitality,
            ..Features::default()
        };
        for j in world.seen_allies(i) {
            f.allies_seen += 1;
            f.engaged_allies_seen += u32::from(world.robots[j].engaged);
            f.ally_vitality_seen += world.robots[j].vitality;
        }
        let range = world.cfg().combat.rho_a;
        let mut nearest = None;
        for j in world.seen_enemies(i) {
            let c = &world.robots[j];
            f.enemies_seen += 1;
            f.enemy_vitality_seen += c.vitality;
            let d = world.dist(i, j);
            let to_c = (c.p - me.p) / d.max(1e-6);
            if d <= range {
                f.enemies_in_range += 1;
                f.enemies_aiming += u32::from(c.forward().dot(&to_c) < 0.0);
            }
            if d < f.nearest {
                f.nearest = d;
                f.aim = me.forward().dot(&to_c);
                f.threat = -c.forward().dot(&to_c);
                f.nearest_vitality = c.vitality;
                f.nearest_reload = c.reload;
                nearest = Some(j);
            }
        }
        if let Some(c) = nearest {
            f.allies_near_target = world
                .seen_allies(i)
                .filter(|&j| world.dist(j, c) <= range)
                .count() as u32;
        }
        f
    }

    /// The features in `HEADER`'s order.
    fn values(&self) -> [f32; FEATURES] {
        [
            self.step as f32,
            self.reload as f32,
            self.vitality as f32,
            self.enemies_seen as f32,
            self.allies_seen as f32,
            self.engaged_allies_seen as f32,
            self.nearest,
            self.aim,
            self.threat,
            self.nearest_vitality as f32,
            self.enemy_vitality_seen as f32,
            self.ally_vitality_seen as f32,
            self.blue_alive as f32,
            self.red_alive as f32,
            self.previous as f32,
            self.enemies_in_range as f32,
            self.enemies_aiming as f32,
            self.allies_near_target as f32,
            self.nearest_reload as f32,
        ]
    }

    /// One CSV row in `HEADER`'s order: counts as integers, the distance to 2 and the
    /// two cosines to 3 decimals.
    fn csv(&self) -> String {
        let row: Vec<String> = self
            .values()
            .iter()
            .enumerate()
            .map(|(k, v)| match k {
                6 => format!("{v:.2}"),
                7 | 8 => format!("{v:.3}"),
                _ => format!("{v}"),
            })
            .collect();
        row.join(",")
    }
}

/// Plays `env` to its end, `first` now and then `rule`.
fn playout(mut env: Env, first: &[Option<MacroAction>], rule: Rule) -> (i32, f32) {
    let (outcome, ret) = play_out(&mut env, first, |env, obs| decide(env, obs, rule))
        .unwrap_or_else(|e| fail(&e.to_string()));
    score(outcome, ret)
}

/// The decisions of `rule` at the current step: always chase, but escape where the
/// rule says so.
fn decide(env: &Env, obs: &Observation, rule: Rule) -> Vec<Option<MacroAction>> {
    (0..obs.must_decide.len())
        .map(|i| {
            obs.must_decide[i].then(|| {
                chase_or_escape(&obs.avail[i], || {
                    rule.escapes(&Features::of(env.world(), env.steps(), i))
                })
            })
        })
        .collect()
}

/// The decisions of the depth-1 lookahead over `rule` at the current step of `env`,
/// and one CSV row in `rows` per decision with a choice: the features, then per
/// macro-action (search, escape, support, chase) the outcome (-1 not valid, 0 loss,
/// 1 draw, 2 win) and return.
fn log_decisions(
    env: &Env,
    obs: &Observation,
    rule: Rule,
    rows: &mut Vec<String>,
) -> Vec<Option<MacroAction>> {
    let mut decisions = decide(env, obs, rule);
    for i in 0..decisions.len() {
        let Some(default) = decisions[i] else {
            continue;
        };
        let valid: Vec<MacroAction> = MacroAction::ALL
            .into_iter()
            .filter(|a| obs.avail[i][a.index()])
            .collect();
        if valid.len() < 2 {
            continue;
        }
        let mut values = [(-1, 0.0f32); N_MACRO];
        let mut best = (default, (-1, f32::NEG_INFINITY));
        for &a in &valid {
            decisions[i] = Some(a);
            let s = playout(env.clone(), &decisions, rule);
            values[a.index()] = s;
            if s > best.1 || (s == best.1 && a == default) {
                best = (a, s);
            }
        }
        decisions[i] = Some(best.0);
        let mut row = Features::of(env.world(), env.steps(), i).csv();
        for v in values {
            row += &format!(",{},{:.2}", v.0, v.1);
        }
        rows.push(row);
    }
    decisions
}

/// One episode of the depth-1 lookahead over `rule`; returns its outcome, its return
/// and its CSV rows (`log_decisions`).
fn log_episode(sc: &Arc<Scenario>, rule: Rule, seed: u64) -> (Outcome, f32, Vec<String>) {
    let mut rows = Vec::new();
    let (outcome, ret) = play(sc, seed, |env, obs| {
        log_decisions(env, obs, rule, &mut rows)
    });
    (outcome, ret, rows)
}

/// A decision rule without foresight: always chase, except where a condition on the
/// deciding agent's features says escape.
#[derive(Clone, Copy, Debug)]
enum Rule {
    /// Always chase.
    Chase,
    /// Escape when the seen enemies outnumber the agent and its seen allies by at
    /// least M.
    Outnumbered(u32),
    /// Escape when reloading with at least M enemies seen.
    Reloading(u32),
    /// Escape when the agent's vitality is at most M.
    Weak(u32),
    /// Escape in the first M steps when facing the nearest seen enemy (aim > 0.7):
    /// the distilled trees' main split at V8 and V12, as one line; `early:100` is the
    /// `rule` yardstick of `swarm_sim::yardstick`.
    Early(EarlyRule),
    /// Escape where a regression tree over the features predicts that escaping
    /// gains over chasing (a CSV file of nodes: feature, threshold, left, right,
    /// value; feature -1 is a leaf).
    Tree(&'static [Node]),
}

#[derive(Clone, Copy, Debug)]
struct Node {
    feature: i32,
    threshold: f32,
    left: usize,
    right: usize,
    value: f32,
}

fn read_tree(path: &str) -> Result<&'static [Node], String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let nodes: Vec<Node> = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            let bad = || format!("{path}: bad node line `{l}`");
            if v.len() != 5 {
                return Err(bad());
            }
            Ok(Node {
                feature: v[0].parse().map_err(|_| bad())?,
                threshold: v[1].parse().map_err(|_| bad())?,
                left: v[2].parse().map_err(|_| bad())?,
                right: v[3].parse().map_err(|_| bad())?,
                value: v[4].parse().map_err(|_| bad())?,
            })
        })
        .collect::<Result<_, _>>()?;
    // Children come after their parent, so every walk ends at a leaf.
    for (k, n) in nodes.iter().enumerate() {
        let inner = n.feature >= 0;
        let valid = !inner
            || (n.feature < FEATURES as i32
                && n.left > k
                && n.right > k
                && n.left < nodes.len()
                && n.right < nodes.len());
        if !valid {
            return Err(format!("{path}: node {k} is not a valid tree node"));
        }
    }
    if nodes.is_empty() {
        return Err(format!("{path}: no nodes"));
    }
    Ok(Vec::leak(nodes))
}

impl Rule {
    fn parse(s: &str) -> Result<Rule, String> {
        let (name, arg) = s.split_once(':').unwrap_or((s, "0"));
        let m: u32 = arg.parse().unwrap_or(0);
        match name {
            "chase" => Ok(Rule::Chase),
            "outnumbered" => Ok(Rule::Outnumbered(m)),
            "reloading" => Ok(Rule::Reloading(m)),
            "weak" => Ok(Rule::Weak(m)),
            "early" => Ok(Rule::Early(EarlyRule {
                steps: m,
                ..EarlyRule::default()
            })),
            "tree" => read_tree(arg).map(Rule::Tree),
            _ => Err(format!(
                "`{s}`: rules are chase, outnumbered:M, reloading:M, weak:M, early:M, tree:FILE"
            )),
        }
    }

    fn escapes(&self, f: &Features) -> bool {
        match *self {
            Rule::Chase => false,
            Rule::Outnumbered(m) => f.enemies_seen >= f.allies_seen + 1 + m,
            Rule::Reloading(m) => f.reload > 0 && f.enemies_seen >= m,
            Rule::Weak(m) => f.vitality <= m,
            Rule::Early(early) => early.escapes(f.step, f.aim),
            Rule::Tree(nodes) => {
                let x = f.values();
                let mut k = 0;
                while nodes[k].feature >= 0 {
                    let n = nodes[k];
                    k = if x[n.feature as usize] <= n.threshold {
                        n.left
                    } else {
                        n.right
                    };
                }
                nodes[k].value > 0.0
            }
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage =
        "usage: distill log SCALE EPISODES RULE OUT.csv | distill rule SCALE EPISODES RULE [EVAL_SEED]";
    let (Some(mode), Some(scale), Some(episodes), Some(what)) =
        (args.get(1), args.get(2), args.get(3), args.get(4))
    else {
        fail(usage);
    };
    let episodes: u64 = episodes.parse().unwrap_or_else(|_| fail(usage));
    let rule = Rule::parse(what).unwrap_or_else(|e| fail(&e));
    let eval_seed: Option<u64> = match mode.as_str() {
        "rule" => args
            .get(5)
            .map(|s| s.parse().unwrap_or_else(|_| fail(usage))),
        _ => None,
    };
    let sc = scenario_from(scale, "paper", None, &[]).unwrap_or_else(|e| fail(&e.to_string()));
    let outcomes: Vec<(Outcome, f32)> = match mode.as_str() {
        "log" => {
            let results: Vec<(Outcome, f32, Vec<String>)> = (0..episodes)
                .into_par_iter()
                .map(|k| log_episode(&sc, rule, layout_seed(eval_seed, k)))
                .collect();
            let out = args.get(5).unwrap_or_else(|| fail(usage));
            let mut file = std::fs::File::create(out).unwrap_or_else(|e| fail(&e.to_string()));
            let mut text = format!("episode,{HEADER}");
            for a in MacroAction::ALL {
                text += &format!(",{0}_outcome,{0}_return", a.name());
            }
            text.push('\n');
            for (k, (_, _, rows)) in results.iter().enumerate() {
                for row in rows {
                    text += &format!("{k},{row}\n");
                }
            }
            file.write_all(text.as_bytes())
                .unwrap_or_else(|e| fail(&e.to_string()));
            results.iter().map(|r| (r.0, r.1)).collect()
        }
        "rule" => (0..episodes)
            .into_par_iter()
            .map(|k| {
                play(&sc, layout_seed(eval_seed, k), |env, obs| {
                    decide(env, obs, rule)
                })
            })
            .collect(),
        _ => fail(usage),
    };
    // Per-episode outcomes, for paired comparisons of rules on the same layouts.
    write_outcomes("DISTILL_OUTCOMES", outcomes.iter().map(|r| r.0));
    let tally: Tally = outcomes.iter().map(|r| r.0).collect();
    let mean_return = outcomes.iter().map(|r| f64::from(r.1)).sum::<f64>() / episodes as f64;
    println!(
        "{scale} {mode} {what}: {} wins, {} draws, {} losses (win rate {:.1} %), mean return {mean_return:.1}",
        tally.wins,
        tally.draws,
        tally.losses,
        100.0 * tally.wins as f64 / episodes as f64
    );
}
