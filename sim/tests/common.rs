//! Helpers shared by the simulator's integration tests: scripted scenarios on small
//! open maps, where every robot's pose is chosen by the test.
#![allow(dead_code)]

use std::sync::Arc;
use swarm_sim::{Control, Env, EnvOptions, GameConfig, Layout, Map, Pose, Scenario};

/// An open arena without walls.
pub fn open_map(width: f32, height: f32) -> Map {
    Map::from_toml(
        &format!("name = \"open\"\nwidth = {width:.1}\nheight = {height:.1}\nwall_thickness = 0.4\nwalls = []\n"),
        "open",
    )
    .unwrap()
}

pub fn scenario(map: Map, n: usize, overrides: &[&str]) -> Arc<Scenario> {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let cfg = GameConfig::load("paper", &overrides).unwrap();
    Scenario::new("test", cfg, Some(map), n).unwrap()
}

pub fn pose(x: f32, y: f32, phi: f32) -> Pose {
    Pose { x, y, phi }
}

pub fn env(sc: &Arc<Scenario>, blue: Control, red: Control, layout: &Layout) -> Env {
    let mut env = Env::new(
        sc.clone(),
        EnvOptions {
            blue,
            red,
            record: false,
        },
    )
    .unwrap();
    env.reset_with_layout(layout, 7).unwrap();
    env
}
