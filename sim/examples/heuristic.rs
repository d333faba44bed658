//! A fixed macro-action preference against the red expert, as a yardstick for learned
//! policies: each deciding agent takes the first available action of ORDER (digits:
//! 0 search, 1 escape, 2 support, 3 chase), over 400 fresh layouts (seeds 200000+).
//!
//! `cargo run --release -p swarm-sim --example heuristic -- v4 3201` ("always chase").

use swarm_sim::{scenario_from, Control, Env, EnvOptions, MacroAction, Outcome};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sc = scenario_from(&args[1], "paper", None, &[]).unwrap();
    let order: Vec<usize> = args[2]
        .chars()
        .map(|c| c.to_digit(10).unwrap() as usize)
        .collect();
    let n = sc.n;
    let (mut w, mut d, mut l) = (0, 0, 0);
    for e in 0..400u64 {
        let mut env = Env::new(
            sc.clone(),
            EnvOptions {
                blue: Control::Agents,
                red: Control::Expert,
                record: false,
            },
        )
        .unwrap();
        let mut obs = env.reset(200_000 + e).unwrap();
        loop {
            let dec: Vec<Option<MacroAction>> = (0..n)
                .map(|i| {
                    obs.must_decide[i].then(|| {
                        MacroAction::from_index(*order.iter().find(|&&a| obs.avail[i][a]).unwrap())
                            .unwrap()
                    })
                })
                .collect();
            let out = env.step(&dec).unwrap();
            if out.done {
                match out.outcome.unwrap() {
                    Outcome::Win => w += 1,
                    Outcome::Draw => d += 1,
                    Outcome::Loss => l += 1,
                }
                break;
            }
            obs = out.observation;
        }
    }
    println!(
        "{} order {:?}: {w}/{d}/{l} win {:.1}%",
        args[1],
        order,
        100.0 * w as f64 / 400.0
    );
}
