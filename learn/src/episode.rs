//! One episode played by a learned policy: acting at decision points (every step for
//! primitive timing; every live agent through the actor every step for `per_step`
//! experience), stepping the env, and (when training) feeding the collector. When
//! asked to explain and the env records, each decision (action, Q-values, avail mask,
//! attention over the robots) is attached to the recorded frame it was taken from;
//! acting is the same either way.

use crate::config::Experience;
use crate::ess::{Collector, Episode, PointInput};
use crate::lookahead::{action_values, split_action, Lookahead};
use crate::nets::actor::FLAG_FEATURES;
use crate::policy::{epsilon_greedy, greedy, Policy};
use rand::Rng;
use serde::{Deserialize, Serialize};
use swarm_sim::config::Timing;
use swarm_sim::perception::row_order;
use swarm_sim::record::{Attention, Decision};
use swarm_sim::{Env, Layout, MacroAction, Outcome, SimError, World, N_MACRO};

/// What one episode produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    #[serde(rename = "return")]
    pub ret: f32,
    pub outcome: Outcome,
    pub steps: u32,
    /// Decisions taken by blue agents (macro-actions, or primitive commands).
    pub decisions: u64,
    /// Decision points (steps at which at least one agent decided).
    pub decision_points: u64,
    /// Red robots killed, blue robots lost.
    pub kills: usize,
    pub deaths: usize,
    /// Decisions per macro-action (search, escape, support, chase); zero under
    /// primitive timing.
    pub choices: [u64; 4],
    /// Of those, the targeted ones (chase or support of a chosen robot, with
    /// `macro_actions.targeted`). Absent in results written before it existed: 0.
    #[serde(default)]
    pub targeted: u64,
}

impl EpisodeResult {
    fn new() -> Self {
        EpisodeResult {
            ret: 0.0,
            outcome: Outcome::Draw,
            steps: 0,
            decisions: 0,
            decision_points: 0,
            kills: 0,
            deaths: 0,
            choices: [0; 4],
            targeted: 0,
        }
    }

    /// Counts a step's kills and deaths (blue robots are `0..n`).
    pub fn count_kills(&mut self, killed: &[usize], n: usize) {
        for &k in killed {
            if k < n {
                self.deaths += 1;
            } else {
                self.kills += 1;
            }
        }
    }
}

/// How an episode is played: exploration, and what the collector keeps (None: no
/// collection, as in evaluation).
#[derive(Clone, Copy, Debug)]
pub struct Acting {
    pub eps: f32,
    pub collect: Option<Experience>,
    /// Every live agent goes through the actor every step (its hidden state advances
    /// each step), as `per_step` experience trains it.
    pub every_step: bool,
    /// When the env records: attach each decision, explained, to the frame it was
    /// taken from (the same actions and random draws as without).
    pub explain: bool,
    /// Play out the actions of a share of the decisions for the lookahead targets
    /// (collecting only; None: none, and no random draws for it).
    pub lookahead: Option<Lookahead>,
}

/// The attention behind agent `i`'s decision in `world` (the state it decided in), from
/// its row of [`crate::policy::Explained::attention`] and its observation (I x n_f):
/// the Transformer actor's token 0 over itself (`memory`) and the rows it saw, mapped
/// to robots by the perception's row order; the central network's over every robot.
fn attention_of(
    world: &World,
    i: usize,
    central: bool,
    row: &[f32],
    obs: &[f32],
    features: usize,
) -> Attention {
    if central {
        return Attention {
            memory: None,
            robots: row
                .iter()
                .enumerate()
                .map(|(j, &w)| (j as u32, w))
                .collect(),
        };
    }
    // A row the agent saw has a flag set (the actor's own mask); the others were
    // masked out of its attention.
    let seen = |r: usize| {
        obs[r * features + FLAG_FEATURES.start..r * features + FLAG_FEATURES.end]
            .iter()
            .sum::<f32>()
            > 0.0
    };
    Attention {
        memory: Some(row[0]),
        robots: row_order(world, i)
            .enumerate()
            .filter(|&(r, _)| seen(r))
            .map(|(r, j)| (j as u32, row[1 + r]))
            .collect(),
    }
}

/// Plays one episode with epsilon-greedy acting; returns the collected episodes (one,
/// or one per agent under `per_agent`) when collecting.
pub fn play(
    env: &mut Env,
    policy: &Policy,
    layout: Option<&Layout>,
    seed: u64,
    acting: Acting,
    rng: &mut impl Rng,
) -> Result<(EpisodeResult, Option<Vec<Episode>>), SimError> {
    let n = env.scenario().n;
    let primitive = env.scenario().cfg.macro_actions.timing == Timing::Primitive;
    let na = policy.dims().actions;
    let d = policy.hidden_size();
    let mut obs = match layout {
        Some(l) => env.reset_with_layout(l, seed)?,
        None => env.reset(seed)?,
    };
    let obs_len = obs.obs.len() / n;
    let mut h = vec![0.0f32; n * d];
    let mut h_in = vec![0.0f32; n * d];
    let mut collector = acting.collect.map(|e| Collector::new(n, obs_len, d, na, e));
    let mut result = EpisodeResult::new();
    let mut decisions: Vec<Option<MacroAction>> = vec![None; n];
    let targeted = policy.dims().targeted;
    let rows = policy.dims().obs_rows;
    let mut targets: Vec<Option<usize>> = vec![None; n];
    let mut commands: Vec<Option<usize>> = vec![None; n];
    let mut chosen: Vec<Option<u16>> = vec![None; n];
    let mut avail = vec![false; n * na];
    let explain = acting.explain && env.recording().is_some();
    let features = policy.dims().obs_features;
    loop {
        let alive: Vec<bool> = (0..n).map(|i| env.world().robots[i].alive).collect();
        let acts: Vec<usize> = (0..n)
            .filter(|&i| obs.must_decide[i] || (acting.every_step && alive[i]))
            .collect();
        for i in 0..n {
            let row = &mut avail[i * na..(i + 1) * na];
            if primitive {
                row.fill(alive[i]);
            } else {
                row[..N_MACRO].copy_from_slice(&obs.avail[i]);
                if targeted {
                    row[N_MACRO..].copy_from_slice(&obs.targets[i * rows..(i + 1) * rows]);
                }
            }
        }
        chosen.fill(None);
        if !acts.is_empty() {
            let mut hs = Vec::with_capacity(acts.len() * d);
            let mut os = Vec::with_capacity(acts.len() * obs_len);
            for &i in &acts {
                hs.extend_from_slice(&h[i * d..(i + 1) * d]);
                os.extend_from_slice(&obs.obs[i * obs_len..(i + 1) * obs_len]);
            }
            let (h_new, q, attention) = if explain {
                let e = policy.act_explained(&hs, &os, &obs.state, &acts);
                (e.h, e.q, e.attention)
            } else {
                let (h_new, q) = policy.act(&hs, &os, &obs.state, &acts);
                (h_new, q, None)
            };
            let width = attention.as_ref().map_or(0, |a| a.len() / acts.len());
            let mut explained = Vec::new();
            for (k, &i) in acts.iter().enumerate() {
                h_in[i * d..(i + 1) * d].copy_from_slice(&h[i * d..(i + 1) * d]);
                h[i * d..(i + 1) * d].copy_from_slice(&h_new[k * d..(k + 1) * d]);
                if obs.must_decide[i] {
                    let (q_i, avail_i) = (&q[k * na..(k + 1) * na], &avail[i * na..(i + 1) * na]);
                    let a = epsilon_greedy(q_i, avail_i, acting.eps, rng);
                    chosen[i] = Some(a);
                    if explain {
                        explained.push(Decision {
                            agent: i as u32,
                            action: a,
                            explored: a != greedy(q_i, avail_i),
                            q: q_i.to_vec(),
                            avail: avail_i.to_vec(),
                            attention: attention.as_ref().map(|att| {
                                attention_of(
                                    env.world(),
                                    i,
                                    policy.is_central(),
                                    &att[k * width..(k + 1) * width],
                                    &obs.obs[i * obs_len..(i + 1) * obs_len],
                                    features,
                                )
                            }),
                        });
                    }
                }
            }
            // The last recorded frame is the state these decisions were taken from.
            if let Some(frame) = env.recording_mut().and_then(|r| r.frames.last_mut()) {
                frame.decisions.extend(explained);
            }
        }
        let deciders = chosen.iter().filter(|c| c.is_some()).count() as u64;
        if let Some(c) = collector.as_mut() {
            if deciders > 0 || c.every_step() {
                let advanced: Vec<bool> = (0..n).map(|i| acts.contains(&i)).collect();
                c.point(PointInput {
                    obs: &obs.obs,
                    avail: &avail,
                    state: &obs.state,
                    chosen: &chosen,
                    advanced: &advanced,
                    alive: &alive,
                    h_in: &h_in,
                });
            }
        }
        if deciders > 0 {
            result.decisions += deciders;
            result.decision_points += 1;
        }
        let out = if primitive {
            for (c, x) in commands.iter_mut().zip(&chosen) {
                *c = x.map(usize::from);
            }
            env.step_primitive(&commands)?
        } else {
            for i in 0..n {
                // Index 4 + r: chase an enemy's row r, support an ally's.
                let split = chosen[i].and_then(|a| split_action(usize::from(a), n));
                decisions[i] = split.map(|(a, _)| a);
                targets[i] = split.and_then(|(_, t)| t);
                if let Some((a, t)) = split {
                    result.choices[a.index()] += 1;
                    result.targeted += u64::from(t.is_some());
                }
            }
            let targets = if targeted { &targets[..] } else { &[] };
            if let (Some(la), Some(c)) = (acting.lookahead.as_ref(), collector.as_mut()) {
                for i in (0..n).filter(|&i| chosen[i].is_some()) {
                    let avail_i = &avail[i * na..(i + 1) * na];
                    if avail_i.iter().filter(|&&x| x).count() >= 2 && rng.random::<f32>() < la.share
                    {
                        c.lookahead(i, &action_values(env, &decisions, targets, i, avail_i, la)?);
                    }
                }
            }
            env.step_targeted(&decisions, targets)?
        };
        result.ret += out.reward;
        result.count_kills(&out.info.killed, n);
        if let Some(c) = collector.as_mut() {
            let alive_after: Vec<bool> = (0..n).map(|i| env.world().robots[i].alive).collect();
            c.step(out.reward, &alive_after);
        }
        if out.done {
            result.steps = env.steps();
            result.outcome = out.outcome.unwrap_or(Outcome::Draw);
            return Ok((result, collector.map(Collector::finish)));
        }
        obs = out.observation;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::tests::tiny_trainer;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use swarm_sim::Recording;

    /// One episode (up to 300 steps) of `method`'s untrained policy with exploration
    /// 0.5, collecting, in a recording env; `explain` as given.
    fn episode(
        method: &str,
        explain: bool,
    ) -> (EpisodeResult, Option<Vec<Episode>>, Recording, ChaCha8Rng) {
        let t = tiny_trainer(method, &["world.episode_steps=300"]);
        let policy = t.policy();
        let mut env = t.spec.env_recording(&t.scenario, true).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let acting = Acting {
            explain,
            ..t.spec.acting(0.5, true)
        };
        let (r, eps) = play(&mut env, &policy, None, 21, acting, &mut rng).unwrap();
        (r, eps, env.take_recording().unwrap(), rng)
    }

    #[test]
    fn explaining_changes_nothing_but_the_recorded_decisions() {
        // Transformer actor (event timing), central network, MLP-GRU actor under
        // primitive timing, and the Transformer actor stepping every step.
        for method in ["ours", "fc_hmarl", "smarl", "no_ess"] {
            let (r0, e0, rec0, rng0) = episode(method, false);
            let (r1, e1, mut rec1, rng1) = episode(method, true);
            assert_eq!(r0, r1, "{method}: the same episode");
            assert_eq!(e0, e1, "{method}: the same experience");
            assert_eq!(rng0, rng1, "{method}: the same random draws");
            assert!(rec0.frames.iter().all(|f| f.decisions.is_empty()));
            let n = rec1.n;
            let decisions: Vec<(usize, Decision)> = rec1
                .frames
                .iter()
                .enumerate()
                .flat_map(|(t, f)| f.decisions.iter().map(move |d| (t, d.clone())))
                .collect();
            assert_eq!(
                decisions.len() as u64,
                r1.decisions,
                "{method}: one per decision"
            );
            let points = rec1
                .frames
                .iter()
                .filter(|f| !f.decisions.is_empty())
                .count();
            assert_eq!(points as u64, r1.decision_points, "{method}");
            let actions = if method == "smarl" {
                t_actions(method)
            } else {
                N_MACRO
            };
            let mut explored = 0;
            for (t, dec) in &decisions {
                let frame = &rec1.frames[*t];
                let i = dec.agent as usize;
                assert!(
                    i < n && frame.robots[i].alive,
                    "{method}: a live blue agent"
                );
                assert_eq!(dec.q.len(), actions);
                assert_eq!(dec.avail.len(), actions);
                assert!(dec.avail[usize::from(dec.action)], "an available action");
                assert_eq!(dec.explored, dec.action != greedy(&dec.q, &dec.avail));
                explored += usize::from(dec.explored);
                if method != "smarl" && *t + 1 < rec1.frames.len() {
                    // The macro-action taken from frame t is the one shown after it.
                    let next = &rec1.frames[*t + 1].robots[i];
                    assert_eq!(next.macro_action.index(), usize::from(dec.action));
                }
                match (method, &dec.attention) {
                    ("smarl", None) => {}
                    ("fc_hmarl", Some(a)) => {
                        assert_eq!(a.memory, None);
                        let robots: Vec<u32> = a.robots.iter().map(|x| x.0).collect();
                        assert_eq!(robots, (0..2 * n as u32).collect::<Vec<_>>());
                        let sum: f32 = a.robots.iter().map(|x| x.1).sum();
                        assert!((sum - 1.0).abs() < 1e-5);
                    }
                    ("ours" | "no_ess", Some(a)) => {
                        let memory = a.memory.expect("the hidden-state token's weight");
                        let sum = memory + a.robots.iter().map(|x| x.1).sum::<f32>();
                        assert!((sum - 1.0).abs() < 1e-5, "sums to {sum}");
                        assert_eq!(a.robots[0].0, dec.agent, "the self row first");
                        // Live robots in range the agent saw at frame t, in row order
                        // (self, allies by index, enemies by index: increasing).
                        let rho = rec1.config.perception.rho_o;
                        let (me, seen) = (&frame.robots[i], &a.robots[1..]);
                        for &(j, w) in seen {
                            let r = &frame.robots[j as usize];
                            let dist = ((r.x - me.x).powi(2) + (r.y - me.y).powi(2)).sqrt();
                            assert!(j as usize != i && r.alive && w > 0.0);
                            assert!(dist <= rho + 1e-3, "{method}: {j} in range of {i}");
                        }
                        assert!(seen.windows(2).all(|w| w[0].0 < w[1].0), "row order");
                    }
                    (m, a) => panic!("{m}: unexpected attention {a:?}"),
                }
            }
            assert!(explored > 0, "{method}: exploration 0.5 explores");
            // Without the decisions, the recordings are the same.
            for f in &mut rec1.frames {
                f.decisions.clear();
            }
            assert_eq!(rec0, rec1, "{method}");
        }
    }

    #[test]
    fn targeted_decisions_chase_or_support_the_row_they_name() {
        // V4: Q over 4 macro-actions then 8 rows; exploration 0.5 takes targeted
        // actions, each valid, and the frame after shows the robot following that row.
        let t = tiny_trainer(
            "ours",
            &["world.episode_steps=300", "macro_actions.targeted=true"],
        );
        assert_eq!(t.learner.dims.actions, N_MACRO + 8);
        let policy = t.policy();
        let mut env = t.spec.env_recording(&t.scenario, true).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let acting = Acting {
            explain: true,
            ..t.spec.acting(0.5, true)
        };
        let (r, eps) = play(&mut env, &policy, None, 21, acting, &mut rng).unwrap();
        let rec = env.take_recording().unwrap();
        assert!(r.targeted > 0 && r.targeted < r.decisions, "{r:?}");
        assert_eq!(eps.unwrap()[0].points[0].avail.len(), 4 * (N_MACRO + 8));
        let mut followed = 0;
        for (k, f) in rec.frames.iter().enumerate() {
            for d in &f.decisions {
                let (a, i) = (usize::from(d.action), d.agent as usize);
                assert_eq!(d.q.len(), N_MACRO + 8);
                assert!(d.avail[a]);
                if a < N_MACRO || k + 1 == rec.frames.len() {
                    continue;
                }
                // Row a - 4 of agent i: self, allies by index, then enemies.
                let row = a - N_MACRO;
                let next = &rec.frames[k + 1].robots[i];
                let kind = if row >= 4 {
                    MacroAction::Chase
                } else {
                    MacroAction::Support
                };
                assert_eq!(next.macro_action, kind);
                followed += 1;
            }
        }
        assert!(followed > 0);
    }

    fn t_actions(method: &str) -> usize {
        tiny_trainer(method, &[]).learner.dims.actions
    }

    #[test]
    fn explaining_without_a_recording_env_plays_as_usual() {
        let t = tiny_trainer("ours", &[]);
        let policy = t.policy();
        let mut env = t.spec.env(&t.scenario).unwrap();
        let mut play_with = |explain| {
            let mut rng = ChaCha8Rng::seed_from_u64(4);
            let acting = Acting {
                explain,
                ..t.spec.acting(0.3, false)
            };
            play(&mut env, &policy, None, 9, acting, &mut rng)
                .unwrap()
                .0
        };
        assert_eq!(play_with(false), play_with(true));
        assert!(env.recording().is_none());
    }
}
