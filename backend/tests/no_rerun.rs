//! A build without the `rerun` feature (the default): the commands that need Rerun
//! exist, and refuse with exit code 2 and the command that builds them, before they
//! touch anything.
#![cfg(not(feature = "rerun"))]

use std::process::{Command, Output};

fn swarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swarm"))
        .args(args)
        .output()
        .expect("the binary runs")
}

const HINT: &str =
    "this build has no Rerun support: rebuild with `cargo build --release --features rerun`";

#[test]
fn replay_export_and_train_rerun_say_how_to_get_rerun() {
    let dir = std::env::temp_dir().join(format!("swarm-no-rerun-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = dir.join("run");
    let rrd = dir.join("y.rrd");
    let (run, rrd) = (run.to_str().unwrap(), rrd.to_str().unwrap());
    for args in [
        vec!["replay", "export", "x", "--rrd", rrd],
        vec![
            "train",
            "--scenario",
            "v2",
            "--episodes",
            "1",
            "--out",
            run,
            "--rerun",
        ],
        vec![
            "train",
            "--out",
            run,
            "--rerun",
            "rerun+http://127.0.0.1:9876/proxy",
        ],
    ] {
        let out = swarm(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim(), format!("error: {HINT}"), "{args:?}");
    }
    assert!(!dir.exists(), "nothing written");
}
