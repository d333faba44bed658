//! Bad inputs give errors that name the problem: malformed maps, unknown config keys,
//! out-of-range values, wrong types, impossible spawns.

use swarm_sim::{scenario_from, ConfigError, GameConfig, Map, MapError, SimError};

fn map_err(text: &str) -> String {
    Map::from_toml(text, "bad.toml").unwrap_err().to_string()
}

#[test]
fn malformed_maps_are_refused_with_the_reason() {
    let e = map_err("name = \"x\"\nwidth = 10.0\nheight = 10.0\nwall_thickness = 0.2\nwalls = [[0.0, 0.0, 9.0, 0.0]]\n");
    assert!(
        e.contains("bad.toml") && e.contains("wall 0") && e.contains("outside the arena"),
        "{e}"
    );
    let e = map_err("name = \"x\"\nwidth = 10.0\nheight = 10.0\nwall_thickness = 0.2\nwalls = [[1.0, 1.0, 1.0, 1.0]]\n");
    assert!(e.contains("zero length"), "{e}");
    let e = map_err(
        "name = \"x\"\nwidth = 10.0\nheight = 10.0\nwall_thickness = 0.2\nwalls = [[1.0, 1.0]]\n",
    );
    assert!(e.contains("invalid TOML") && e.contains("bad.toml"), "{e}");
    let e = map_err("name = \"x\"\nwidth = 10.0\nheight = 10.0\nwall_thickness = 0.2\nwals = []\n");
    assert!(e.contains("wals") || e.contains("walls"), "{e}");
    let e =
        map_err("name = \"x\"\nwidth = -10.0\nheight = 10.0\nwall_thickness = 0.2\nwalls = []\n");
    assert!(e.contains("must be positive"), "{e}");
    let e = Map::load("/no/such/map.toml").unwrap_err().to_string();
    assert!(
        e.contains("/no/such/map.toml") && e.contains("no such file"),
        "{e}"
    );
}

#[test]
fn a_map_without_free_space_is_refused() {
    // Thick walls fill a 2 x 2 arena.
    let map = Map::from_toml(
        "name = \"full\"\nwidth = 2.0\nheight = 2.0\nwall_thickness = 0.9\nwalls = [[-1.0, -0.5, 1.0, -0.5], [-1.0, 0.5, 1.0, 0.5], [-1.0, 0.0, 1.0, 0.0]]\n",
        "full",
    )
    .unwrap();
    let err = swarm_sim::Scenario::new("v1", GameConfig::paper(), Some(map), 1).unwrap_err();
    assert!(
        matches!(err, SimError::Map(MapError::Invalid { .. })),
        "{err}"
    );
    assert!(err.to_string().contains("no free space"), "{err}");
}

#[test]
fn unknown_keys_are_refused_with_their_path() {
    let err = GameConfig::load("paper", &["combat.rho_x=3".into()]).unwrap_err();
    assert!(matches!(err, ConfigError::UnknownKey { .. }));
    let text = err.to_string();
    assert!(
        text.contains("`combat.rho_x`") && text.contains("rho_a"),
        "{text}"
    );
    let err = GameConfig::load("paper", &["combt.rho_a=3".into()]).unwrap_err();
    assert!(err.to_string().contains("`combt`"), "{err}");
    let mut layers = GameConfig::layers("paper").unwrap();
    let err = layers
        .overlay_str("[robot]\nradius = 0.4\nspeed = 2.0\n", "user.toml")
        .unwrap_err();
    assert!(err.to_string().contains("`robot.speed`"), "{err}");
}

#[test]
fn out_of_range_values_are_refused_with_the_range() {
    let err = GameConfig::load("paper", &["combat.rho_a=-1".into()]).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("`combat.rho_a` = -1") && text.contains("allowed (0, 10000]"),
        "{text}"
    );
    let err = GameConfig::load("paper", &["reward.eps_p=1.5".into()]).unwrap_err();
    assert!(err.to_string().contains("`reward.eps_p`"), "{err}");
    let err = GameConfig::load("paper", &["world.dt=nan".into()]).unwrap_err();
    assert!(err.to_string().contains("world.dt"), "{err}");
}

#[test]
fn wrong_types_and_assignments_are_refused() {
    let err = GameConfig::load("paper", &["robot.vitality=lots".into()]).unwrap_err();
    assert!(err.to_string().contains("robot.vitality"), "{err}");
    let err = GameConfig::load("paper", &["spawn.mode=spiral".into()]).unwrap_err();
    assert!(err.to_string().contains("spawn.mode"), "{err}");
    let err = GameConfig::load("paper", &["robot".into()]).unwrap_err();
    assert!(matches!(err, ConfigError::BadAssignment(_)));
    let err = GameConfig::load("paper", &["robot=1".into()]).unwrap_err();
    assert!(err.to_string().contains("section"), "{err}");
    let err = GameConfig::load("papr", &[]).unwrap_err();
    assert!(err.to_string().contains("unknown profile `papr`"), "{err}");
}

#[test]
fn integers_widen_to_floats_and_profiles_load() {
    let cfg = GameConfig::load(
        "paper",
        &["perception.rho_o=12".into(), "spawn.mode=grid".into()],
    )
    .unwrap();
    assert_eq!(cfg.perception.rho_o, 12.0);
    let seed = GameConfig::load("seed", &[]).unwrap();
    assert_eq!(seed.perception.rho_o, 5.0);
    assert_eq!(seed.robot.vitality, 3);
    assert_eq!(GameConfig::paper().combat.k_r, 10);
}

#[test]
fn impossible_spawns_are_errors_that_name_the_scenario() {
    let sc = scenario_from("v200", "paper", None, &["spawn.max_tries=50".into()]).unwrap();
    let err = swarm_sim::env::draw_layout(&sc, 0).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("scenario `v200`") && text.contains("after 50 tries"),
        "{text}"
    );
    let err = scenario_from("x12", "paper", None, &[]).unwrap_err();
    assert!(err.to_string().contains("unknown scenario `x12`"), "{err}");
}

#[test]
fn both_map_scales_have_forty_pieces_and_scale_by_two() {
    let paper = Map::load("five-rooms").unwrap();
    let seed = Map::load("five-rooms-seed").unwrap();
    assert_eq!(paper.walls.len(), 40);
    assert_eq!(seed.walls.len(), 40);
    assert_eq!((paper.width, paper.height), (60.0, 32.0));
    assert_eq!((seed.width, seed.height), (30.0, 16.0));
    for (a, b) in paper.walls.iter().zip(&seed.walls) {
        for k in 0..4 {
            assert!((a[k] - 2.0 * b[k]).abs() < 1e-5);
        }
    }
}
