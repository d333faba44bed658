//! The rules of game.md in scripted situations: dynamics against the closed form,
//! eq. 26, reload, line of sight, simultaneous resolution and mirrored layouts.

mod common;
use common::*;
use nalgebra::{Point2, Vector2};
use swarm_sim::combat::{hits, Launch};
use swarm_sim::dynamics::{integrate, Command};
use swarm_sim::geometry::Walls;
use swarm_sim::state::{Robot, Team};
use swarm_sim::{Control, GameConfig, Layout, Map};

#[test]
fn straight_line_matches_the_closed_form() {
    let cfg = GameConfig::paper();
    let (e, dt, vb) = (cfg.robot.eps_v, cfg.world.dt, 1.2f32);
    let mut r = Robot::new(Team::Blue, pose(0.0, 0.0, 0.3), 6);
    for k in 1..=200u32 {
        integrate(
            &mut r,
            Command {
                v_bar: vb,
                omega_bar: 0.0,
            },
            &cfg.robot,
            dt,
        );
        // v[k] = vb (1 - (1 - e dt)^k); p[k] = vb dt (k - (1 - (1 - e dt)^k) / (e dt)).
        let a = (1.0 - e * dt).powi(k as i32);
        let speed = vb * (1.0 - a);
        // p uses v before the update: p[k] = sum_{j<k} v[j] dt.
        let dist_exact: f32 = (0..k)
            .map(|j| vb * (1.0 - (1.0 - e * dt).powi(j as i32)) * dt)
            .sum();
        assert!((r.v.norm() - speed).abs() < 1e-4, "speed at {k}");
        assert!(
            (r.p.coords.norm() - dist_exact).abs() < 1e-3,
            "distance at {k}: {} vs {}",
            r.p.coords.norm(),
            dist_exact
        );
        if k == 1 {
            assert_eq!(r.p, Point2::origin(), "p[1] = p[0] + v[0] dt with v[0] = 0");
            continue;
        }
        let dir = r.p.coords.normalize();
        assert!(
            (dir - Vector2::new(0.3f32.cos(), 0.3f32.sin())).norm() < 1e-4,
            "no lateral motion"
        );
    }
}

#[test]
fn rotation_matches_the_closed_form_and_stays_a_rotation() {
    let cfg = GameConfig::paper();
    let (e, dt, wb) = (cfg.robot.eps_omega, cfg.world.dt, 1.0f32);
    let mut r = Robot::new(Team::Blue, pose(0.0, 0.0, 0.0), 6);
    let mut phi_unwrapped = 0.0f64;
    for k in 1..=2000u32 {
        integrate(
            &mut r,
            Command {
                v_bar: 0.0,
                omega_bar: wb,
            },
            &cfg.robot,
            dt,
        );
        let omega = wb * (1.0 - (1.0 - e * dt).powi(k as i32));
        assert!((r.omega - omega).abs() < 1e-4);
        phi_unwrapped +=
            f64::from(wb) * (1.0 - (1.0 - f64::from(e * dt)).powi(k as i32 - 1)) * f64::from(dt);
        let expected = swarm_sim::dynamics::wrap_angle(phi_unwrapped as f32);
        let diff = swarm_sim::dynamics::wrap_angle(r.phi - expected);
        assert!(diff.abs() < 2e-3, "heading at {k}: {} vs {expected}", r.phi);
        let rot = nalgebra::Rotation2::new(r.phi);
        let m = rot.matrix();
        assert!((m.transpose() * m - nalgebra::Matrix2::identity()).norm() < 1e-5);
        assert!((m.determinant() - 1.0).abs() < 1e-5);
        assert!(r.phi > -std::f32::consts::PI - 1e-6 && r.phi <= std::f32::consts::PI + 1e-6);
    }
}

#[test]
fn commands_are_clamped_to_the_limits() {
    let cfg = GameConfig::paper();
    let c = Command {
        v_bar: 9.0,
        omega_bar: -9.0,
    }
    .clamped(&cfg.robot);
    assert_eq!(c.v_bar, cfg.robot.v_max);
    assert_eq!(c.omega_bar, -cfg.robot.omega_max);
    assert_eq!(
        Command {
            v_bar: -1.0,
            omega_bar: 0.0
        }
        .clamped(&cfg.robot)
        .v_bar,
        0.0
    );
}

fn launch(from: (f32, f32), target: (f32, f32)) -> Launch {
    Launch {
        shooter: 0,
        target: 1,
        from: Point2::new(from.0, from.1),
        target_at: Point2::new(target.0, target.1),
    }
}

#[test]
fn eq26_hits_and_misses_by_construction() {
    let rho_c = 0.5;
    let l = launch((0.0, 0.0), (5.0, 0.0));
    // atan(0.5 / 5) = 5.71 degrees. A target that stays put or moves radially is hit.
    assert!(hits(&l, Point2::new(5.0, 0.0), rho_c));
    assert!(hits(&l, Point2::new(6.0, 0.0), rho_c));
    // Lateral move to an angle of 5.0 degrees: hit; 6.5 degrees: miss.
    let at = |deg: f32, r: f32| Point2::new(r * deg.to_radians().cos(), r * deg.to_radians().sin());
    assert!(hits(&l, at(5.0, 5.0), rho_c));
    assert!(!hits(&l, at(6.5, 5.0), rho_c));
    assert!(!hits(&l, at(-6.5, 5.0), rho_c));
    // Nearer targets have a wider hit angle: at 1 m, atan(0.5) = 26.6 degrees.
    let near = launch((0.0, 0.0), (1.0, 0.0));
    assert!(hits(&near, at(20.0, 1.0), rho_c));
    assert!(!hits(&near, at(30.0, 1.0), rho_c));
}

/// Blue 0 faces red 0 at 4 m; both idle. Blue fires at steps 0, k_r + 1, 2 (k_r + 1), ...
#[test]
fn reload_takes_exactly_k_r_steps() {
    for k_r in [0u32, 1, 10, 17] {
        let k_r_set = format!("combat.k_r={k_r}");
        let sc = scenario(open_map(40.0, 20.0), 1, &[&k_r_set, "robot.vitality=1000"]);
        // Red faces away, so only blue fires.
        let layout = Layout {
            blue: vec![pose(0.0, 0.0, 0.0)],
            red: vec![pose(4.0, 0.0, 0.0)],
        };
        let mut env = env(&sc, Control::Idle, Control::Idle, &layout);
        let mut fired = vec![];
        for k in 0..60u32 {
            let out = env.step(&[]).unwrap();
            if out.info.launches.iter().any(|&(s, _)| s == 0) {
                fired.push(k);
            }
            assert!(
                out.info.launches.iter().all(|&(s, _)| s == 0),
                "red faces away and never fires"
            );
        }
        let expected: Vec<u32> = (0..60).step_by(k_r as usize + 1).collect();
        assert_eq!(fired, expected, "k_r = {k_r}");
    }
}

#[test]
fn robots_that_fire_at_each_other_both_get_hit() {
    let sc = scenario(open_map(40.0, 20.0), 1, &[]);
    let layout = Layout {
        blue: vec![pose(-2.0, 0.0, 0.0)],
        red: vec![pose(2.0, 0.0, std::f32::consts::PI)],
    };
    let mut env = env(&sc, Control::Idle, Control::Idle, &layout);
    let out = env.step(&[]).unwrap();
    assert_eq!(out.info.launches.len(), 2);
    assert_eq!(out.info.hits.len(), 2);
    let w = env.world();
    assert_eq!(w.robots[0].vitality, 5);
    assert_eq!(w.robots[1].vitality, 5);
    // Shared reward: equal losses cancel.
    assert_eq!(out.reward, 0.0);
}

#[test]
fn a_shooter_killed_in_the_same_step_still_hits() {
    let sc = scenario(open_map(40.0, 20.0), 1, &["robot.vitality=1"]);
    let layout = Layout {
        blue: vec![pose(-2.0, 0.0, 0.0)],
        red: vec![pose(2.0, 0.0, std::f32::consts::PI)],
    };
    let mut env = env(&sc, Control::Idle, Control::Idle, &layout);
    let out = env.step(&[]).unwrap();
    assert_eq!(out.info.killed.len(), 2);
    assert!(out.done);
    assert_eq!(out.outcome, Some(swarm_sim::Outcome::Draw));
}

/// The kill bonus is paid per red robot killed and the death penalty charged per blue
/// robot killed, on the step of the kill, on top of the vitality difference.
#[test]
fn kills_pay_the_kill_bonus_and_deaths_cost_the_death_penalty() {
    let sets = [
        "robot.vitality=1",
        "reward.kill_bonus=3",
        "reward.death_penalty=5",
    ];
    let sc = scenario(open_map(40.0, 20.0), 1, &sets);
    let scale = sc.cfg.reward.scale;
    let pi = std::f32::consts::PI;
    // Facing red's back, blue kills it; facing away from red that faces it, blue dies.
    // Facing each other, both die: +3 - 5.
    for (red_phi, blue_phi, kills, want) in [
        (0.0, 0.0, 1, scale + 3.0),
        (pi, pi, 1, -scale - 5.0),
        (pi, 0.0, 2, 3.0 - 5.0),
    ] {
        let layout = Layout {
            blue: vec![pose(-2.0, 0.0, blue_phi)],
            red: vec![pose(2.0, 0.0, red_phi)],
        };
        let mut env = env(&sc, Control::Idle, Control::Idle, &layout);
        let out = env.step(&[]).unwrap();
        assert_eq!(out.info.killed.len(), kills);
        assert_eq!(out.reward, want, "red at {red_phi}, blue at {blue_phi}");
    }
    // Off by default: the paper's reward.
    let paper = GameConfig::paper().reward;
    assert_eq!((paper.kill_bonus, paper.death_penalty), (0.0, 0.0));
}

/// `perception.obs_time` adds one feature, the episode's elapsed share, on the robot's
/// own row after the reload feature; every other feature and the trajectory are those
/// of the game without it.
#[test]
fn the_elapsed_share_is_an_observation_feature_only_when_asked() {
    let layout = Layout {
        blue: vec![pose(-4.0, 0.0, 0.0), pose(-4.0, 3.0, 0.0)],
        red: vec![pose(4.0, 0.0, 0.5), pose(4.0, 3.0, -0.5)],
    };
    let with = ["perception.obs_reload=true", "perception.obs_time=true"];
    let timed = scenario(open_map(40.0, 20.0), 2, &with);
    let plain = scenario(open_map(40.0, 20.0), 2, &with[..1]);
    let (mut a, mut b) = (
        env(&timed, Control::Idle, Control::Expert, &layout),
        env(&plain, Control::Idle, Control::Expert, &layout),
    );
    let (nf, rows) = (a.obs_features(), 4);
    assert_eq!((nf, b.obs_features()), (10, 9));
    let steps = timed.cfg.world.episode_steps as f32;
    let mut checked = 0;
    for k in 0..40u32 {
        let (oa, ob) = (a.observation().clone(), b.observation().clone());
        for row in 0..2 * rows {
            let fa = &oa.obs[row * nf..(row + 1) * nf];
            let fb = &ob.obs[row * (nf - 1)..(row + 1) * (nf - 1)];
            assert_eq!(&fa[..nf - 1], fb, "step {k}, row {row}");
            // Rows 0 and 4 are the two robots' own rows.
            let want = if row % rows == 0 {
                k as f32 / steps
            } else {
                0.0
            };
            assert_eq!(fa[nf - 1], want, "step {k}, row {row}");
            checked += 1;
        }
        assert_eq!(oa.state, ob.state);
        a.step(&[]).unwrap();
        b.step(&[]).unwrap();
    }
    assert_eq!(checked, 40 * 8);
    assert!(!GameConfig::paper().perception.obs_time, "off by default");
}

/// Mirroring a layout (x -> -x, heading -> pi - heading) and swapping the teams' roles
/// gives the mirrored battle: the expert has no team or index preference.
#[test]
fn a_mirrored_layout_gives_the_mirrored_outcome() {
    let sc = scenario(open_map(40.0, 20.0), 3, &[]);
    let pi = std::f32::consts::PI;
    let blue = vec![
        pose(-6.0, 1.0, 0.2),
        pose(-7.0, -2.0, -0.1),
        pose(-9.0, 4.0, 0.5),
    ];
    let red = vec![
        pose(5.0, 0.5, 2.9),
        pose(7.5, -3.0, -3.0),
        pose(8.0, 2.0, 3.1),
    ];
    let mirror = |p: &swarm_sim::Pose| pose(-p.x, p.y, swarm_sim::dynamics::wrap_angle(pi - p.phi));
    let a = Layout {
        blue: blue.clone(),
        red: red.clone(),
    };
    let b = Layout {
        blue: red.iter().map(mirror).collect(),
        red: blue.iter().map(mirror).collect(),
    };
    let mut ea = env(&sc, Control::Expert, Control::Expert, &a);
    let mut eb = env(&sc, Control::Expert, Control::Expert, &b);
    let (mut hits_a, mut hits_b) = ((0, 0), (0, 0));
    for _ in 0..150 {
        let oa = ea.step(&[]).unwrap();
        let ob = eb.step(&[]).unwrap();
        for &(s, _) in &oa.info.hits {
            if s < 3 {
                hits_a.0 += 1
            } else {
                hits_a.1 += 1
            }
        }
        for &(s, _) in &ob.info.hits {
            if s < 3 {
                hits_b.0 += 1
            } else {
                hits_b.1 += 1
            }
        }
        let (wa, wb) = (ea.world(), eb.world());
        for i in 0..3 {
            let (ra, rb) = (&wa.robots[i], &wb.robots[3 + i]);
            assert!(
                (ra.p.x + rb.p.x).abs() < 1e-2 && (ra.p.y - rb.p.y).abs() < 1e-2,
                "robot {i} mirrored"
            );
            assert_eq!(ra.vitality, rb.vitality);
        }
        if oa.done || ob.done {
            break;
        }
    }
    assert!(hits_a.0 + hits_a.1 > 0, "the scripted fight has hits");
    assert_eq!(hits_a, (hits_b.1, hits_b.0));
}

#[test]
fn line_of_sight_is_blocked_by_a_wall_and_clear_through_a_door() {
    let map = Map::load("five-rooms").unwrap();
    let walls = Walls::new(&map);
    assert_eq!(walls.map_wall_count(), 40);
    // Central room: walls at x = -2.2 (y in [-7, -3.4] and [3.4, 7]), door between.
    let outside = Point2::new(-6.0, 5.0);
    let inside = Point2::new(1.0, 5.0);
    assert!(
        !walls.line_of_sight(outside, inside),
        "through the wall piece"
    );
    assert!(
        walls.line_of_sight(Point2::new(-6.0, 0.0), Point2::new(1.0, 0.0)),
        "through the door gap"
    );
    assert!(
        walls.line_of_sight(Point2::new(-25.0, 14.0), Point2::new(25.0, 14.0)),
        "open corridor"
    );
    // Symmetric.
    assert_eq!(
        walls.line_of_sight(inside, outside),
        walls.line_of_sight(outside, inside)
    );
}

#[test]
fn perception_needs_range_and_line_of_sight() {
    let sc = scenario(Map::load("five-rooms").unwrap(), 2, &[]);
    let layout = Layout {
        // Blue 0 and red 0 on either side of a wall; blue 1 and red 1 in the open, 14 m apart.
        blue: vec![pose(-6.0, 5.0, 0.0), pose(-20.0, 14.0, 0.0)],
        red: vec![pose(1.0, 5.0, 0.0), pose(-6.0, 14.0, 0.0)],
    };
    let env = env(&sc, Control::Idle, Control::Idle, &layout);
    let w = env.world();
    assert!(!w.sees(0, 2) && !w.sees(2, 0));
    assert!(w.sees(1, 3) && w.sees(3, 1));
    // Observation rows of agent 1: self, ally 0, enemy 0, enemy 1. Unseen rows are zero.
    let obs = env.observation();
    let nf = env.obs_features();
    let rows = 4;
    let z1 = &obs.obs[rows * nf..2 * rows * nf];
    assert_eq!(z1[5], 1.0, "self flag on row 0");
    assert!(z1[nf..2 * nf].iter().all(|v| *v == 0.0) || w.sees(1, 0));
    assert!(
        z1[2 * nf..3 * nf].iter().all(|v| *v == 0.0),
        "red 0 is out of range of blue 1"
    );
    let enemy = &z1[3 * nf..4 * nf];
    assert!(
        (enemy[0] - 14.0 / 15.0).abs() < 1e-5 && enemy[1].abs() < 1e-5,
        "position in body frame / rho_o"
    );
    assert_eq!(&enemy[4..8], &[1.0, 0.0, 0.0, 1.0]);
}
