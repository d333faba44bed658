//! A short learning test on a tiny setting: on an open map, two blue robots see two red
//! robots from behind at 7 m; red holds still (and would fire at what is in front of
//! it). Chasing kills them (a win), escaping is a draw. The TD loss must fall, and the
//! greedy policy must beat random valid macro-actions clearly. Fixed seeds.

use burn::prelude::*;
use rand::SeedableRng;
use swarm_learn::episode::play;
use swarm_learn::{RunSpec, Trainer};
use swarm_sim::Outcome;

fn sets(map: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = [
        "train.opponent=idle",
        "train.episodes=40",
        "train.eps_anneal=0.6",
        "train.updates_per_episode=8",
        "train.batch=8",
        "train.seq_len=4",
        "train.reward_scale=0.1",
        "train.lr=0.001",
        "network.d=32",
        "network.ff=64",
        "world.episode_steps=60",
        "robot.vitality=2",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.push(format!("world.map={}", map.display()));
    v
}

fn open_map() -> std::path::PathBuf {
    let path =
        std::env::temp_dir().join(format!("swarm-learning-open-{}.toml", std::process::id()));
    std::fs::write(
        &path,
        "name = \"open\"\nwidth = 40.0\nheight = 20.0\nwall_thickness = 0.4\nwalls = []\n",
    )
    .unwrap();
    path
}

/// Wins and mean return of `episodes` episodes on the training layout.
fn play_many(t: &Trainer, eps: f32, episodes: u64) -> (usize, f32) {
    let mut env = swarm_sim::Env::new(
        t.scenario.clone(),
        swarm_sim::EnvOptions {
            blue: swarm_sim::Control::Agents,
            red: swarm_sim::Control::Idle,
            record: false,
        },
    )
    .unwrap();
    let policy = t.policy();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (mut wins, mut ret) = (0, 0.0);
    for e in 0..episodes {
        let (r, _) = play(
            &mut env,
            &policy,
            t.progress.layout.as_ref(),
            1000 + e,
            t.spec.acting(eps, false),
            &mut rng,
        )
        .unwrap();
        wins += usize::from(r.outcome == Outcome::Win);
        ret += r.ret;
    }
    (wins, ret / episodes as f32)
}

#[test]
fn td_loss_falls_and_greedy_beats_random() {
    let map = open_map();
    let spec = RunSpec::new("ours", "v2", "paper", 21, &sets(&map)).unwrap();
    let mut t = Trainer::new(spec, &Device::flex()).unwrap();
    let pose = |x: f32, y: f32| swarm_sim::Pose { x, y, phi: 0.0 };
    t.progress.layout = Some(swarm_sim::Layout {
        blue: vec![pose(-8.0, 2.0), pose(-8.0, -2.0)],
        red: vec![pose(-1.0, 2.0), pose(-1.0, -2.0)],
    });
    let mut losses = Vec::new();
    while !t.is_finished() {
        if let Some(l) = t.train_episode().unwrap().loss {
            losses.push(l);
        }
    }
    let early: f32 = losses[..8].iter().sum::<f32>() / 8.0;
    let late: f32 = losses[losses.len() - 8..].iter().sum::<f32>() / 8.0;
    let (greedy, greedy_ret) = play_many(&t, 0.0, 40);
    let (random, random_ret) = play_many(&t, 1.0, 40);
    println!("loss {early:.3} -> {late:.3}; greedy {greedy}/40 wins, return {greedy_ret:.1}; random {random}/40 wins, return {random_ret:.1}");
    assert!(late < 0.7 * early, "the TD loss falls: {early} -> {late}");
    assert!(
        greedy >= random + 6,
        "greedy {greedy} vs random {random} wins of 40"
    );
    assert!(
        greedy_ret > random_ret + 5.0,
        "greedy return {greedy_ret} vs random {random_ret}"
    );
    std::fs::remove_file(map).ok();
}
