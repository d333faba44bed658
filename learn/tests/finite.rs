//! Gradients stay finite where f32 overflows: the mixers' ELU has a finite gradient
//! for any input (burn's takes e^x of positive inputs too, and e^89 is inf in f32),
//! QMIX's Q_tot has a finite, non-negative gradient for Qs in the thousands, and a
//! batch whose gradient is not finite is dropped instead of poisoning the weights.

use burn::prelude::*;
use burn::tensor::activation;
use rand::SeedableRng;
use swarm_learn::learner::init_lock;
use swarm_learn::nets::{elu, qmix::QmixMixer};
use swarm_learn::{RunSpec, Trainer};

mod common;

fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

#[test]
fn elu_is_burns_elu_with_a_finite_gradient() {
    let device = Device::flex().autodiff();
    let xs = [
        -1000.0f32, -100.0, -2.0, -0.5, 0.0, 0.5, 3.0, 88.0, 100.0, 1000.0,
    ];
    let x =
        Tensor::<1>::from_data(TensorData::new(xs.to_vec(), [xs.len()]), &device).require_grad();
    let ours = elu(x.clone(), 1.0);
    let theirs = activation::elu(x.clone().detach(), 1.0);
    for ((a, b), x) in floats(ours.clone()).iter().zip(floats(theirs)).zip(xs) {
        assert!(
            (a - b).abs() <= 1e-6 * b.abs().max(1.0),
            "elu({x}) = {a}, burn {b}"
        );
    }
    let g = floats(x.grad(&ours.sum().backward()).unwrap());
    for (g, x) in g.iter().zip(xs) {
        // d/dx: e^x below 0, 1 above; at 0 either side's value.
        let want = if x > 0.0 { 1.0 } else { x.exp() };
        assert!(g.is_finite(), "gradient at {x}: {g}");
        assert!(
            x == 0.0 || (g - want).abs() < 1e-6,
            "gradient at {x}: {g}, want {want}"
        );
    }
}

#[test]
fn qmix_mixer_gradient_is_finite_and_non_negative_for_large_q() {
    let device = Device::flex().autodiff();
    let (b, n, rows, f) = (8, 4, 6, 5);
    let mixer = {
        let _guard = init_lock();
        device.seed(4);
        let m = QmixMixer::new(n, rows * f, 32, 64, &device);
        // Materialise the lazy parameters under the lock.
        let _ = m.forward(
            Tensor::zeros([1, n], &device),
            Tensor::zeros([1, rows, f], &device),
        );
        m
    };
    for scale in [1.0f32, 100.0, 10_000.0] {
        let q: Vec<f32> = (0..b * n)
            .map(|k| scale * (((k * 7) % 11) as f32 / 5.0 - 1.0))
            .collect();
        let q = Tensor::<2>::from_data(TensorData::new(q, [b, n]), &device).require_grad();
        let s: Vec<f32> = (0..b * rows * f)
            .map(|k| ((k * 3) % 7) as f32 / 3.0 - 1.0)
            .collect();
        let s = Tensor::<3>::from_data(TensorData::new(s, [b, rows, f]), &device);
        let q_tot = mixer.forward(q.clone(), s);
        assert!(floats(q_tot.clone()).iter().all(|v| v.is_finite()));
        let g = floats(q.grad(&q_tot.sum().backward()).unwrap());
        assert!(
            g.iter().all(|v| v.is_finite() && *v >= 0.0),
            "|Q| up to {scale}: {g:?}"
        );
        assert!(g.iter().any(|v| *v > 0.0));
    }
}

#[test]
fn a_batch_with_a_non_finite_gradient_is_skipped() {
    let sets = common::tiny(&["train.eval_every=0"]);
    let spec = RunSpec::new("ours", "v4", "paper", 3, &sets).unwrap();
    let mut t = Trainer::new(spec, &Device::flex()).unwrap();
    while !t.is_finished() {
        t.train_episode().unwrap();
    }
    let tr = t.spec.learn.train.clone();
    let mut rng = rand::rngs::StdRng::seed_from_u64(0);
    let good = t
        .buffer
        .sample_from(tr.batch, tr.seq_len, tr.start, tr.burn_in, &mut rng)
        .unwrap();
    let mut bad = good.clone();
    bad.reward[0] = f32::NAN;
    let (updates, before) = (t.learner.updates, common::actor_output(&t));
    let stats = t.learner.train_step(&bad);
    assert!(!stats.grad_norm.is_finite(), "{}", stats.grad_norm);
    assert_eq!(t.learner.skipped_updates, 1);
    assert_eq!(t.learner.updates, updates);
    assert_eq!(
        common::actor_output(&t),
        before,
        "the weights are untouched"
    );
    // A finite batch after it still trains.
    let stats = t.learner.train_step(&good);
    assert!(stats.grad_norm.is_finite() && stats.grad_norm > 0.0);
    assert_eq!(t.learner.updates, updates + 1);
    assert_ne!(common::actor_output(&t), before);
}
