//! Burn-in of the recurrent state (`train.burn_in`): a sequence preceded by K burn-in
//! points trains exactly as the same T points would with, as their stored hidden
//! state, the one the current actor computes over those K points; no gradient flows
//! into the burn-in; and the refreshed state differs from the stale one stored at
//! acting time once the networks have trained.

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use swarm_learn::buffer::{Batch, Window};
use swarm_learn::ess::Episode;
use swarm_learn::learner::{clip_global_norm, Learner};
use swarm_learn::{RunSpec, Trainer};

const K: usize = 3;
const T: usize = 4;

fn trained() -> Trainer {
    let sets: Vec<String> = [
        "train.episodes=4",
        "train.updates_per_episode=4",
        "train.batch=4",
        "train.seq_len=4",
        "train.eval_every=0",
        "network.d=16",
        "network.ff=32",
        // The QMIX mixer has no recurrent tokens of its own, so the comparison below
        // isolates the actor's state (the Transformer mixer's tokens burn in too).
        "method.mixer=qmix",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let spec = RunSpec::new("ours", "v4", "paper", 7, &sets).unwrap();
    let mut t = Trainer::new(spec, &Device::flex()).unwrap();
    while !t.is_finished() {
        t.train_episode().unwrap();
    }
    t
}

/// The hidden state that the online actor carries into point `start` of `ep` when it
/// unrolls from the state stored at `start - K`, by the learner's rule: an agent's
/// input advances to the previous output where it advances, else it is kept.
fn refreshed(learner: &Learner, ep: &Episode, start: usize) -> Vec<f32> {
    let dev = &learner.device;
    let p0 = &ep.points[start - K];
    let n = p0.actions.len();
    let d = p0.h_in.len() / n;
    let nf = learner.dims.obs_features;
    let rows = p0.obs.len() / n / nf;
    let mut h_in = p0.h_in.clone();
    let mut h_out: Option<Vec<f32>> = None;
    for k in start - K..=start {
        let p = &ep.points[k];
        if let Some(out) = h_out.take() {
            for i in 0..n {
                if p.advanced[i] {
                    h_in[i * d..(i + 1) * d].copy_from_slice(&out[i * d..(i + 1) * d]);
                }
            }
        }
        if k == start {
            break;
        }
        let h = Tensor::<2>::from_data(TensorData::new(h_in.clone(), [n, d]), dev);
        let obs = Tensor::<3>::from_data(TensorData::new(p.obs.clone(), [n, rows, nf]), dev);
        let (h_new, _q) = learner.nets.actor.step(h, obs).unwrap();
        h_out = Some(h_new.into_data().try_to_vec::<f32>().unwrap());
    }
    h_in
}

fn loss_and_grad_norm(learner: &Learner, batch: &Batch) -> (f32, f32, f32) {
    let (loss, stats) = learner.loss(batch);
    let mut grads = GradientsParams::from_grads(loss.backward(), &learner.nets);
    let norm = clip_global_norm(&learner.nets, &mut grads, f32::MAX);
    (stats.td_loss, stats.agent_loss, norm)
}

fn close(a: f32, b: f32, what: &str) {
    assert!(
        (a - b).abs() <= 1e-4 * (1.0 + a.abs().max(b.abs())),
        "{what}: {a} vs {b}"
    );
}

#[test]
fn burn_in_trains_as_the_refreshed_state_and_stops_the_gradient() {
    let mut t = trained();
    // The target networks burn in with their own weights; with the target equal to
    // the online networks, one refreshed state serves both sides of the comparison.
    t.learner.target = t.learner.nets.clone().no_grad();
    let learner = &t.learner;
    let episodes: Vec<&Episode> = t
        .buffer
        .episodes()
        .filter(|e| e.points.len() > K + T + 1)
        .collect();
    assert!(!episodes.is_empty(), "an episode long enough");
    let mut compared = 0;
    let mut stale_differs = false;
    for ep in episodes {
        for start in K..ep.points.len() - T {
            // K burn-in points, then T trained points and the target's next one.
            let burned = Window {
                episode: ep,
                first: start - K,
                burn: K,
                points: K + T + 1,
            };
            let with_burn = Batch::gather(&[burned], T, K).unwrap();
            assert_eq!((with_burn.t, with_burn.burn[0]), (K + T, K));
            let plain = Window {
                episode: ep,
                first: start,
                burn: 0,
                points: T + 1,
            };
            let stale = Batch::gather(&[plain], T, 0).unwrap();
            let mut fresh = stale.clone();
            fresh.h_in = refreshed(learner, ep, start);
            stale_differs |= fresh
                .h_in
                .iter()
                .zip(&stale.h_in)
                .any(|(a, b)| (a - b).abs() > 1e-3);

            let (td_b, agent_b, norm_b) = loss_and_grad_norm(learner, &with_burn);
            let (td_f, agent_f, norm_f) = loss_and_grad_norm(learner, &fresh);
            close(td_b, td_f, "TD loss");
            close(agent_b, agent_f, "per-agent loss");
            // The refreshed state enters `fresh` as data: equal gradients mean none
            // flowed back into the burn-in points.
            close(norm_b, norm_f, "gradient norm");
            compared += 1;
        }
    }
    assert!(compared >= 3, "{compared} windows compared");
    assert!(
        stale_differs,
        "after training, the stored states are stale: burn-in changes them"
    );
}

#[test]
fn a_window_that_starts_early_burns_in_what_there_is() {
    let t = trained();
    let ep = t
        .buffer
        .episodes()
        .find(|e| e.points.len() > T + 2)
        .unwrap();
    // Start at point 1: one burn-in point (point 0), the state stored there.
    let w = Window {
        episode: ep,
        first: 0,
        burn: 1,
        points: 1 + T + 1,
    };
    let batch = Batch::gather(&[w], T, K).unwrap();
    assert_eq!(batch.burn, vec![1]);
    assert_eq!(batch.h_in, ep.points[0].h_in);
    assert!((0..=K + T).all(|k| batch.trains(0, k) == (1..1 + T).contains(&k)));
    // Points past the window are padding, never trained.
    assert!(batch.valid[..T + 2].iter().all(|&v| v));
    assert!(batch.valid[T + 2..].iter().all(|&v| !v));
    let (loss, stats) = t.learner.loss(&batch);
    assert!(stats.loss.is_finite() && stats.td_loss.is_finite() && stats.agent_loss.is_finite());
    drop(loss);
}
