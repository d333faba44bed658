//! The networks' contracts: a monotone mixer, masked unseen rows, and a parameter
//! count that does not depend on N.

use burn::prelude::*;
use burn::tensor::Distribution;
use swarm_learn::config::LearnConfig;
use swarm_learn::learner::{init_lock, Nets};
use swarm_learn::nets::actor::TransformerActor;

mod common;

fn cfg() -> LearnConfig {
    LearnConfig::load("ours", &[]).unwrap()
}

/// A tensor's values, row-major.
fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

#[test]
fn q_tot_is_monotone_in_every_agent_q() {
    common::assert_mixer_monotone(&Device::flex().autodiff(), 5);
}

#[test]
fn unseen_rows_do_not_change_the_actor_output() {
    let device = Device::flex();
    let _guard = init_lock();
    device.seed(5);
    let c = cfg();
    let actor = TransformerActor::new(&c.network, 8, 4, false, &device);
    let (b, rows, nf) = (4, 8, 8);
    // Rows 0..4 seen (a flag set), rows 4..8 unseen: flags zero.
    let mut base = vec![0.0f32; b * rows * nf];
    let mut noisy = base.clone();
    for s in 0..b {
        for r in 0..rows {
            let row = &mut base[(s * rows + r) * nf..(s * rows + r + 1) * nf];
            if r < 4 {
                for (k, v) in row.iter_mut().enumerate().take(5) {
                    *v = 0.1 * (s + r + k) as f32;
                }
                row[if r == 0 { 5 } else { 7 }] = 1.0;
            }
        }
    }
    noisy.copy_from_slice(&base);
    for s in 0..b {
        for r in 4..rows {
            for k in 0..5 {
                noisy[(s * rows + r) * nf + k] = 7.0 * (k as f32 - 2.0) + s as f32;
            }
        }
    }
    let h = Tensor::<2>::random([b, c.network.d], Distribution::Normal(0.0, 1.0), &device);
    let run = |o: &[f32]| {
        let obs = Tensor::<3>::from_data(TensorData::new(o.to_vec(), [b, rows, nf]), &device);
        let (h2, q) = actor.forward(h.clone(), obs);
        (
            h2.into_data().try_to_vec::<f32>().unwrap(),
            q.into_data().try_to_vec::<f32>().unwrap(),
        )
    };
    let (h_a, q_a) = run(&base);
    let (h_b, q_b) = run(&noisy);
    let diff = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max)
    };
    assert!(
        diff(&h_a, &h_b) < 1e-5 && diff(&q_a, &q_b) < 1e-5,
        "unseen rows leaked: {} {}",
        diff(&h_a, &h_b),
        diff(&q_a, &q_b)
    );
    // A seen row does change it.
    let mut seen_change = base.clone();
    seen_change[nf] += 1.0;
    let (h_c, _) = run(&seen_change);
    assert!(diff(&h_a, &h_c) > 1e-4);
}

#[test]
fn the_parameter_count_is_the_same_at_v4_and_v12() {
    let device = Device::flex().autodiff();
    let c = cfg();
    let count = |n: usize, targeted: bool| {
        let dims = swarm_learn::nets::Dims {
            n,
            obs_rows: 2 * n,
            obs_features: 8,
            state_rows: 2 * n,
            state_features: 5,
            actions: 4 + if targeted { 2 * n } else { 0 },
            targeted,
        };
        // Initialising draws from the backend's global generator.
        let _guard = init_lock();
        Nets::new(&c, &dims, &device).num_params()
    };
    // The shapes depend only on n_f, the state features and d, never on N; targeted
    // macro-actions add one weight vector and bias (W_t) for every entity.
    assert_eq!(count(4, false), count(12, false));
    assert_eq!(count(4, true), count(12, true));
    assert_eq!(count(4, true), count(4, false) + c.network.d + 1);
    let spec4 = swarm_learn::RunSpec::new("ours", "v4", "paper", 0, &[]).unwrap();
    let spec12 = swarm_learn::RunSpec::new("ours", "v12", "paper", 0, &[]).unwrap();
    let t4 = swarm_learn::Trainer::new(spec4, &Device::flex()).unwrap();
    let t12 = swarm_learn::Trainer::new(spec12, &Device::flex()).unwrap();
    assert_eq!(t4.learner.params(), t12.learner.params());
    assert!(t4.learner.params() > 50_000, "{}", t4.learner.params());
}

/// The hand-written encoder is burn's `TransformerEncoder` (post-norm, ReLU, no
/// dropout) on the same parameters, and with `keep` it returns exactly the kept rows.
#[test]
fn the_encoder_matches_burns_transformer_encoder() {
    use burn::nn::activation::ActivationConfig;
    use burn::nn::transformer::{TransformerEncoderConfig, TransformerEncoderInput};
    use swarm_learn::nets::encoder::{Block, Encoder};

    let device = Device::flex();
    let _guard = init_lock();
    device.seed(11);
    let c = cfg().network;
    let reference = TransformerEncoderConfig::new(c.d, c.ff, c.heads, c.blocks)
        .with_dropout(0.0)
        .with_activation(ActivationConfig::Relu)
        .init(&device);
    let ours = Encoder {
        blocks: reference
            .layers
            .iter()
            .map(|l| Block {
                query: l.mha.query.clone(),
                key: l.mha.key.clone(),
                value: l.mha.value.clone(),
                output: l.mha.output.clone(),
                ff_inner: l.pwff.linear_inner.clone(),
                ff_outer: l.pwff.linear_outer.clone(),
                norm_1: l.norm_1.clone(),
                norm_2: l.norm_2.clone(),
                heads: c.heads,
            })
            .collect(),
    };
    let (b, t) = (6, 9);
    let x = Tensor::<3>::random([b, t, c.d], Distribution::Normal(0.0, 1.0), &device);
    // Every sample masks a different set of tokens, never token 0.
    let pad: Vec<bool> = (0..b * t).map(|i| i % t != 0 && (i * 7) % 3 == 0).collect();
    let pad = Tensor::<2, Bool>::from_data(TensorData::new(pad, [b, t]), &device);
    let want = reference
        .forward(TransformerEncoderInput::new(x.clone()).mask_pad(pad.clone()))
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    for keep in [t, 3, 1] {
        let got = ours
            .forward(x.clone(), Some(pad.clone()), keep)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!(got.len(), b * keep * c.d);
        for s in 0..b {
            for k in 0..keep {
                for j in 0..c.d {
                    let (g, w) = (got[(s * keep + k) * c.d + j], want[(s * t + k) * c.d + j]);
                    assert!(
                        (g - w).abs() < 1e-4,
                        "keep {keep}, sample {s}, token {k}: {g} vs {w}"
                    );
                }
            }
        }
    }
}

/// burn's softmax on the autodiff backend (one node with a closed-form backward, from
/// vendor/burn-autodiff) gives the values and the gradients of softmax written out
/// as exp(x - max) / sum, masked scores included.
#[test]
fn softmax_and_its_gradient_match_the_decomposed_softmax() {
    use burn::tensor::activation::softmax;
    let device = Device::flex().autodiff();
    let _guard = init_lock();
    device.seed(13);
    let shape = [3, 4, 5, 25];
    let n: usize = shape.iter().product();
    let x = Tensor::<4>::random(shape, Distribution::Normal(0.0, 3.0), &device).require_grad();
    // Mask a third of the keys, never key 0 (as the actor never masks its own h).
    let mask: Vec<bool> = (0..n).map(|i| i % 25 != 0 && (i * 7) % 3 == 0).collect();
    let mask = Tensor::<4, Bool>::from_data(TensorData::new(mask.clone(), shape), &device);
    let w = Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &device);
    let run = |decomposed: bool| {
        let scores = x.clone().mask_fill(mask.clone(), f32::NEG_INFINITY);
        let y = if decomposed {
            let max = scores.clone().detach().max_dim(3);
            let e = (scores - max).exp();
            e.clone() / e.sum_dim(3)
        } else {
            softmax(scores, 3)
        };
        let grads = (y.clone() * w.clone()).sum().backward();
        (floats(y), floats(x.grad(&grads).unwrap()))
    };
    let (y_fused, g_fused) = run(false);
    let (y_ref, g_ref) = run(true);
    let masked: Vec<bool> = mask.into_data().try_to_vec::<bool>().unwrap();
    for i in 0..n {
        if masked[i] {
            assert_eq!((y_fused[i], g_fused[i]), (0.0, 0.0), "masked score {i}");
        } else {
            assert!(
                (y_fused[i] - y_ref[i]).abs() < 1e-6,
                "y[{i}]: {} vs {}",
                y_fused[i],
                y_ref[i]
            );
            assert!(
                (g_fused[i] - g_ref[i]).abs() < 1e-5,
                "dy/dx[{i}]: {} vs {}",
                g_fused[i],
                g_ref[i]
            );
        }
    }
    assert!(
        g_fused.iter().any(|g| g.abs() > 1e-3),
        "the gradient is not trivially zero"
    );
}

/// Targeted macro-actions (eq. 21): the four macro-actions' Q and the new hidden state
/// are those of the untargeted actor with the same weights, and the Q of targeting row
/// r is W_t of row r's own output token: swapping two seen enemy rows swaps their
/// targeted Q and changes nothing else.
#[test]
fn targeted_q_is_read_from_each_rows_own_token() {
    let device = Device::flex();
    let _guard = init_lock();
    device.seed(9);
    let c = cfg();
    let targeted = TransformerActor::new(&c.network, 8, 4, true, &device);
    let plain = TransformerActor {
        target_head: None,
        ..targeted.clone()
    };
    let (b, rows, nf) = (3, 6, 8);
    // Row 0 self, rows 1-2 allies, rows 3-5 enemies; row 2 unseen.
    let mut obs = vec![0.0f32; b * rows * nf];
    for s in 0..b {
        for r in (0..rows).filter(|&r| r != 2) {
            let row = &mut obs[(s * rows + r) * nf..(s * rows + r + 1) * nf];
            for (k, v) in row.iter_mut().enumerate().take(5) {
                *v = 0.3 * ((s * 7 + r * 3 + k) % 5) as f32 - 0.5;
            }
            row[match r {
                0 => 5,
                1 | 2 => 6,
                _ => 7,
            }] = 1.0;
        }
    }
    let h = Tensor::<2>::random([b, c.network.d], Distribution::Normal(0.0, 1.0), &device);
    let run = |net: &TransformerActor, o: &[f32]| {
        let obs = Tensor::<3>::from_data(TensorData::new(o.to_vec(), [b, rows, nf]), &device);
        let (h2, q) = net.forward(h.clone(), obs);
        (floats(h2), floats(q))
    };
    let (h_t, q_t) = run(&targeted, &obs);
    let (h_p, q_p) = run(&plain, &obs);
    let width = 4 + rows;
    assert_eq!(q_t.len(), b * width);
    let close = |a: f32, b: f32| (a - b).abs() < 1e-5;
    assert!(h_t.iter().zip(&h_p).all(|(a, b)| close(*a, *b)));
    for s in 0..b {
        for a in 0..4 {
            assert!(
                close(q_t[s * width + a], q_p[s * 4 + a]),
                "sample {s} action {a}"
            );
        }
    }
    // Swap enemy rows 3 and 5.
    let mut swapped = obs.clone();
    for s in 0..b {
        for k in 0..nf {
            swapped.swap((s * rows + 3) * nf + k, (s * rows + 5) * nf + k);
        }
    }
    let (h_s, q_s) = run(&targeted, &swapped);
    assert!(
        h_t.iter().zip(&h_s).all(|(a, b)| close(*a, *b)),
        "attention pools the rows"
    );
    for s in 0..b {
        let (t, w) = (
            &q_t[s * width..(s + 1) * width],
            &q_s[s * width..(s + 1) * width],
        );
        assert!(
            close(t[4 + 3], w[4 + 5]) && close(t[4 + 5], w[4 + 3]),
            "{t:?} {w:?}"
        );
        assert!(close(t[4 + 4], w[4 + 4]) && close(t[4 + 1], w[4 + 1]));
        assert!(
            (t[4 + 3] - t[4 + 5]).abs() > 1e-4,
            "different rows score differently"
        );
    }
}
