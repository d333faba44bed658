//! The learned low level: its config refuses bad keys, the pilot's commands stay
//! within the bounds whatever it reads, its plain forward pass equals burn's, a pilot
//! folder round-trips exactly, the critic's targets follow the MADDPG formula on a
//! constructed batch, `lowlevel = "learned:DIR"` puts the pilot into battles, and a
//! short training run reaches more goals than its untrained start.

use burn::prelude::*;
use rand::{Rng, SeedableRng};
use std::path::PathBuf;
use std::sync::Arc;
use swarm_learn::lowlevel::maddpg::{compare, critic_order, Batch, Maddpg};
use swarm_learn::lowlevel::pilot::{load_meta, save, PilotMeta, PILOT_VERSION};
use swarm_learn::lowlevel::{attach, train, LearnedPilot, LowLevelConfig};
use swarm_learn::RunSpec;
use swarm_sim::dynamics::Command;
use swarm_sim::lowlevel::Pilot;
use swarm_sim::{scenario_from, Env, EnvOptions, GameConfig};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("swarm-lowlevel-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn meta(cfg: &LowLevelConfig) -> PilotMeta {
    PilotMeta {
        version: PILOT_VERSION,
        observation: cfg.observation.clone(),
        hidden: cfg.maddpg.hidden,
        scenario: "v4".into(),
        profile: "paper".into(),
        seed: 0,
        episodes: 0,
        config: cfg.clone(),
        report: None,
    }
}

fn random_obs(n: usize, f: usize, scale: f32, seed: u64) -> Vec<f32> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n * f)
        .map(|_| rng.random_range(-scale..scale))
        .collect()
}

#[test]
fn the_config_refuses_unknown_keys_and_out_of_range_values() {
    let cfg = LowLevelConfig::load(&[]).unwrap();
    assert_eq!(cfg.maddpg.gamma, 0.99);
    assert_eq!(cfg.observation.features(), 4 + 3 + 16 + 4 * 5);
    let err = LowLevelConfig::load(&["maddpg.gama=0.9".into()]).unwrap_err();
    assert!(err.to_string().contains("maddpg.gama"), "{err}");
    let err = LowLevelConfig::load(&["maddpg.gamma=1.5".into()]).unwrap_err();
    assert!(
        err.to_string().contains("maddpg.gamma") && err.to_string().contains("[0, 1]"),
        "{err}"
    );
    let err = LowLevelConfig::load(&["task.goal_max=1".into()]).unwrap_err();
    assert!(err.to_string().contains("task.goal_max"), "{err}");
}

#[test]
fn the_pilot_commands_stay_within_the_bounds_and_match_burn() {
    let cfg = LowLevelConfig::load(&["maddpg.hidden=32".into()]).unwrap();
    let robot = GameConfig::paper().robot;
    let f = cfg.observation.features();
    let learner = Maddpg::new(cfg.clone(), 8, &Device::flex(), 3);
    let actor = learner.actor_valid();
    let pilot = LearnedPilot::from_actor(&actor, cfg.observation.clone(), robot.clone());
    for (k, scale) in [1.0f32, 1e3, 1e6].into_iter().enumerate() {
        let mut obs = random_obs(64, f, scale, k as u64);
        obs[5] = f32::NAN;
        let mut out = vec![Command::default(); 64];
        pilot.commands(&obs, &mut out);
        for c in &out {
            assert!((0.0..=robot.v_max).contains(&c.v_bar), "{c:?}");
            assert!(c.omega_bar.abs() <= robot.omega_max, "{c:?}");
        }
    }
    // The plain forward pass is burn's, to float rounding.
    let obs = random_obs(16, f, 1.0, 9);
    let plain = pilot.unit_actions(&obs);
    let burn_out: Vec<f32> = actor
        .forward(Tensor::from_data(
            TensorData::new(obs.clone(), [16, f]),
            &Device::flex(),
        ))
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    for (k, a) in plain.iter().enumerate() {
        for j in 0..2 {
            assert!(
                (a[j] - burn_out[k * 2 + j]).abs() < 1e-5,
                "{a:?} vs {:?}",
                &burn_out[k * 2..k * 2 + 2]
            );
            assert!((-1.0..=1.0).contains(&a[j]));
        }
    }
}

#[test]
fn a_pilot_folder_round_trips_exactly() {
    let cfg = LowLevelConfig::load(&["maddpg.hidden=24".into()]).unwrap();
    let robot = GameConfig::paper().robot;
    let learner = Maddpg::new(cfg.clone(), 8, &Device::flex(), 5);
    let actor = learner.actor_valid();
    let d = dir("roundtrip");
    save(&d, &actor, &meta(&cfg)).unwrap();
    assert_eq!(load_meta(&d).unwrap(), meta(&cfg));
    let a = LearnedPilot::from_actor(&actor, cfg.observation.clone(), robot.clone());
    let b = LearnedPilot::load(&d, &robot).unwrap();
    let obs = random_obs(32, cfg.observation.features(), 2.0, 1);
    let (mut ca, mut cb) = (vec![Command::default(); 32], vec![Command::default(); 32]);
    a.commands(&obs, &mut ca);
    b.commands(&obs, &mut cb);
    assert_eq!(ca, cb, "bit for bit");
    // Bad folders are input errors that name the folder.
    let err = LearnedPilot::load(&dir("missing"), &robot).unwrap_err();
    assert!(
        err.is_input() && err.to_string().contains("no such pilot folder"),
        "{err}"
    );
    std::fs::write(d.join("pilot.json"), "{").unwrap();
    let err = LearnedPilot::load(&d, &robot).unwrap_err();
    assert!(
        err.is_input() && err.to_string().contains("pilot.json"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn critic_targets_follow_the_maddpg_formula() {
    assert_eq!(critic_order(1, 3).collect::<Vec<_>>(), vec![1, 0, 2]);
    assert_eq!(critic_order(0, 2).collect::<Vec<_>>(), vec![0, 1]);
    let cfg = LowLevelConfig::load(&["maddpg.hidden=16".into(), "maddpg.critic_hidden=16".into()])
        .unwrap();
    let f = cfg.observation.features();
    let (b, m) = (2, 3);
    let learner = Maddpg::new(cfg.clone(), m, &Device::flex(), 2);
    let batch = Batch {
        b,
        m,
        f,
        obs: random_obs(b * m, f, 1.0, 1),
        next_obs: random_obs(b * m, f, 1.0, 2),
        act: random_obs(b * m, 2, 1.0, 3),
        rew: vec![-0.4, -5.5],
        disc: vec![0.99, 0.0],
    };
    let y: Vec<f32> = learner
        .targets(&batch)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    // By hand: the target actor's actions for every next observation, then the target
    // critic on them.
    let dev = Device::flex().autodiff();
    let next = Tensor::<2>::from_data(TensorData::new(batch.next_obs.clone(), [b, m * f]), &dev);
    let a = learner
        .target_actor
        .forward(next.clone().reshape([b * m, f]))
        .reshape([b, m * 2]);
    let q: Vec<f32> = learner
        .target_critic
        .forward(next, a)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert!((y[0] - (-0.4 + 0.99 * q[0])).abs() < 1e-5, "{y:?} {q:?}");
    assert_eq!(y[1], -5.5, "a reached goal does not bootstrap");
}

#[test]
fn learned_lowlevel_drives_battles() {
    let cfg = LowLevelConfig::load(&["maddpg.hidden=16".into()]).unwrap();
    let learner = Maddpg::new(cfg.clone(), 8, &Device::flex(), 1);
    let d = dir("battle");
    save(&d, &learner.actor_valid(), &meta(&cfg)).unwrap();
    let set = format!("lowlevel=learned:{}", d.display());
    let sc = scenario_from("v4", "paper", None, std::slice::from_ref(&set)).unwrap();
    assert!(
        Env::new(sc.clone(), EnvOptions::default()).is_err(),
        "not loaded yet"
    );
    let sc = attach(sc).unwrap();
    assert!(sc.pilot.is_some());
    let mut env = Env::new(
        sc.clone(),
        EnvOptions {
            blue: swarm_sim::Control::Expert,
            ..Default::default()
        },
    )
    .unwrap();
    env.reset(4).unwrap();
    let mut moved = 0.0;
    let start: Vec<_> = env.world().robots.iter().map(|r| r.p).collect();
    for _ in 0..50 {
        env.step(&[None; 4]).unwrap();
    }
    for (r, p0) in env.world().robots.iter().zip(&start) {
        moved += (r.p - p0).norm();
    }
    assert!(moved > 0.0, "the pilot drives");
    // A run spec with the switch loads the pilot in its scenario (train, eval, server).
    let spec = RunSpec::new("ours", "v4", "paper", 0, &[set]).unwrap();
    assert!(spec.scenario().unwrap().pilot.is_some());
    // A missing folder is an input error that names it.
    let bad = scenario_from(
        "v4",
        "paper",
        None,
        &["lowlevel=learned:/no/such/pilot".into()],
    )
    .unwrap();
    let err = attach(bad).unwrap_err();
    assert!(
        err.is_input() && err.to_string().contains("/no/such/pilot"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_short_training_run_reaches_more_goals_than_its_start() {
    // V4's 8 robots, 24 episodes on goals 3-12 m: a few thousand updates (a minute of
    // CPU). The float sums of the matrix kernels differ between CPUs (AVX2 or
    // AVX-512), and so does a run this short: measured 35.6 % of the held-out goals
    // on one machine, 11.8 % on another (AMD EPYC with AVX2), against 4.1 % untrained
    // on both; the mean planning reward -0.55 against -2.11 and contacts per
    // robot-minute 6.5 against 194 on the second. So the margins are those any
    // machine clears: the reward it is trained on most of all.
    let cfg = LowLevelConfig::load(&[
        "eval.episodes=6".into(),
        "maddpg.warmup_steps=1000".into(),
        "task.goal_max=12".into(),
        "task.goal_steps=200".into(),
    ])
    .unwrap();
    let sc: Arc<_> = scenario_from("v4", "paper", None, &[]).unwrap();
    let trained = train(&sc, &cfg, 24, 1, &Device::flex(), |_| true).unwrap();
    let report = compare(&sc, &cfg, &trained).unwrap();
    let (l, u) = (&report.learned, &report.untrained);
    assert!(
        l.success_rate > u.success_rate + 0.05
            && l.mean_reward > u.mean_reward + 0.5
            && l.collisions_per_robot_minute < 0.5 * u.collisions_per_robot_minute,
        "learned {l:?} vs untrained {u:?}"
    );
}
