//! Criterion benchmarks of the hot path: one V12 env step (expert against expert,
//! every part of the step on), perception alone, and the batched env on 1 and 2 threads.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use swarm_sim::perception::Perception;
use swarm_sim::{scenario_from, BatchEnv, Control, Env, EnvOptions};

const EXPERTS: EnvOptions = EnvOptions {
    blue: Control::Expert,
    red: Control::Expert,
    record: false,
};

fn env_step(c: &mut Criterion) {
    let sc = scenario_from("v12", "paper", None, &[]).unwrap();
    let mut env = Env::new(sc, EXPERTS).unwrap();
    let mut seed = 0;
    env.reset(seed).unwrap();
    let mut out = Default::default();
    c.bench_function("v12 env step (expert vs expert)", |b| {
        b.iter(|| {
            if env.is_done() {
                seed += 1;
                env.reset(seed).unwrap();
            }
            env.step_into(&[], &mut out).unwrap();
            black_box(&out);
        })
    });
    // Perception on a mid-battle state.
    env.reset(3).unwrap();
    for _ in 0..120 {
        if env.is_done() {
            break;
        }
        env.step(&[]).unwrap();
    }
    let world = env.world().clone();
    c.bench_function("v12 perception (all pairs, line of sight)", |b| {
        b.iter(|| black_box(Perception::compute(&world)))
    });
}

fn batched(c: &mut Criterion) {
    let sc = scenario_from("v12", "paper", None, &[]).unwrap();
    let mut group = c.benchmark_group("v12 batched env, 16 envs");
    group.throughput(Throughput::Elements(16));
    for threads in [1usize, 2] {
        let mut batch = BatchEnv::new(sc.clone(), EXPERTS, 16, threads)
            .unwrap()
            .with_auto_reset(0);
        batch.reset_all(0).unwrap();
        group.bench_with_input(
            BenchmarkId::from_parameter(format!("{threads} threads")),
            &threads,
            |b, _| b.iter(|| black_box(batch.step(&[]).unwrap().len())),
        );
    }
    group.finish();
}

criterion_group!(benches, env_step, batched);
criterion_main!(benches);
