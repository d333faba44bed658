//! Invariants over many random episodes per scenario: after every step no robot is
//! inside a wall, overlapping another live robot or outside the arena; vitality never
//! rises and never goes below 0; dead robots never act, block or get seen.

use rand::SeedableRng;
use swarm_sim::rollout::random_valid;
use swarm_sim::{scenario_from, Control, Env, EnvOptions, MacroAction};

fn check_scenario(name: &str, episodes: u64) {
    let sc = scenario_from(name, "paper", None, &[]).unwrap();
    let n = sc.n;
    let r = sc.cfg.robot.radius;
    let h = sc.walls.half_extents();
    let mut env = Env::new(
        sc.clone(),
        EnvOptions {
            blue: Control::Agents,
            red: Control::Expert,
            record: false,
        },
    )
    .unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
    let (mut kills, mut collisions) = (0usize, 0usize);
    for e in 0..episodes {
        let mut obs = env.reset(10_000 + e).unwrap();
        let mut prev: Vec<(u32, bool, nalgebra::Point2<f32>)> = env
            .world()
            .robots
            .iter()
            .map(|r| (r.vitality, r.alive, r.p))
            .collect();
        loop {
            let d: Vec<Option<MacroAction>> = (0..n)
                .map(|i| obs.must_decide[i].then(|| random_valid(&obs.avail[i], &mut rng)))
                .collect();
            let out = env.step(&d).unwrap();
            let w = env.world();
            for (i, rb) in w.robots.iter().enumerate() {
                let (v0, alive0, p0) = prev[i];
                assert!(rb.vitality <= v0, "{name} ep {e}: vitality rose");
                assert!(rb.alive == (rb.vitality > 0));
                if !alive0 {
                    assert!(!rb.alive && rb.p == p0, "{name} ep {e}: a dead robot moved");
                    assert!(
                        !out.info.launches.iter().any(|&(s, _)| s == i),
                        "a dead robot fired"
                    );
                    assert!(!out.info.collisions[i], "a dead robot collided");
                    assert!(
                        (0..2 * n).all(|j| !w.sees(j, i) && !w.sees(i, j)),
                        "a dead robot is seen"
                    );
                    continue;
                }
                if !rb.alive {
                    continue;
                }
                assert!(
                    rb.p.x.abs() <= h.x - r + 1e-3 && rb.p.y.abs() <= h.y - r + 1e-3,
                    "{name} ep {e}: outside the arena"
                );
                if let Some(wall) = sc.walls.nearest(rb.p, r) {
                    assert!(
                        wall.distance >= r - 1e-3,
                        "{name} ep {e}: robot {i} inside a wall by {}",
                        r - wall.distance
                    );
                }
                for (j, other) in w.robots.iter().enumerate().skip(i + 1) {
                    if other.alive {
                        let d = (other.p - rb.p).norm();
                        assert!(
                            d >= 2.0 * r - 2e-3,
                            "{name} ep {e}: robots {i} and {j} overlap ({d})"
                        );
                    }
                }
            }
            kills += out.info.killed.len();
            collisions += out.info.collisions.iter().filter(|c| **c).count();
            prev = w
                .robots
                .iter()
                .map(|r| (r.vitality, r.alive, r.p))
                .collect();
            if out.done {
                break;
            }
            obs = out.observation;
        }
    }
    assert!(kills > 0, "{name}: the episodes had fights");
    assert!(collisions > 0, "{name}: contacts were exercised");
}

#[test]
fn invariants_hold_over_500_random_episodes_v4() {
    check_scenario("v4", 500);
}

#[test]
fn invariants_hold_over_500_random_episodes_v8() {
    check_scenario("v8", 500);
}

#[test]
fn invariants_hold_over_500_random_episodes_v12() {
    check_scenario("v12", 500);
}
