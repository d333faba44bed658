//! The low level's interface: the planning reward of eqs. 12-13 on constructed steps
//! (the formula, the battle env and the navigation stage), the primitive observation in
//! a scripted situation, a pilot driving both teams instead of the planner, the
//! `lowlevel` switch refused or required where it must be, and the navigation stage's
//! goal chains that do not depend on how the robots drive.

mod common;
use common::*;
use std::sync::{Arc, Mutex};
use swarm_sim::dynamics::Command;
use swarm_sim::lowlevel::{
    command_from_unit, observe, planning_reward, steer_target, unit_from_command, ObsSpec, Pilot,
};
use swarm_sim::nav::{NavEnv, NavGoals, NavTask};
use swarm_sim::{scenario_from, Control, GameConfig, Layout, Map};

fn spec() -> ObsSpec {
    ObsSpec {
        rays: 8,
        ray_range: 4.0,
        neighbours: 2,
        neighbour_range: 4.0,
        goal_range: 10.0,
    }
}

fn task() -> NavTask {
    NavTask {
        steps: 60,
        goal_min: 3.0,
        goal_max: 8.0,
        arrive_radius: 1.0,
        goal_steps: 40,
    }
}

#[test]
fn planning_reward_is_eqs_12_13() {
    let cfg = GameConfig::paper().reward;
    assert_eq!(cfg.eps_p, 0.5);
    assert_eq!(cfg.collision_penalty, -10.0);
    let q = nalgebra::Point2::new(10.0, 0.0);
    let p0 = nalgebra::Point2::new(0.0, 0.0);
    // 10 m to go, then 8 m: r_pt = -0.8, no collision: r_p = 0.5 x -0.8.
    let r = planning_reward(&cfg, q, p0, nalgebra::Point2::new(2.0, 0.0), false);
    assert!((r - (-0.4)).abs() < 1e-6, "{r}");
    // Moving away: 10 m, then 12 m; with a collision: 0.5 x -1.2 + 0.5 x -10.
    let r = planning_reward(&cfg, q, p0, nalgebra::Point2::new(-2.0, 0.0), true);
    assert!((r - (-0.6 - 5.0)).abs() < 1e-5, "{r}");
    // Standing on the subgoal: r_pt = 0.
    let r = planning_reward(&cfg, q, q, q, false);
    assert_eq!(r, 0.0);
    // eps_p weighs the two terms.
    let mut c = cfg.clone();
    c.eps_p = 0.25;
    let r = planning_reward(&c, q, p0, nalgebra::Point2::new(5.0, 0.0), true);
    assert!((r - (0.25 * -0.5 + 0.75 * -10.0)).abs() < 1e-5, "{r}");
}

#[test]
fn the_battle_env_and_the_navigation_stage_pay_the_planning_reward() {
    // Two blue robots that overlap are pushed apart (a collision); a third drives freely.
    let sc = scenario(open_map(60.0, 40.0), 3, &[]);
    let layout = Layout {
        blue: vec![
            pose(-0.45, 0.0, 0.0),
            pose(0.45, 0.0, std::f32::consts::PI),
            pose(-20.0, 10.0, 0.0),
        ],
        red: vec![
            pose(20.0, -15.0, 0.0),
            pose(22.0, -15.0, 0.0),
            pose(24.0, -15.0, 0.0),
        ],
    };
    let mut env = env(&sc, Control::Expert, Control::Idle, &layout);
    let before: Vec<_> = env.world().robots.iter().map(|r| r.p).collect();
    let out = env.step(&[None, None, None]).unwrap();
    let w = env.world();
    for (i, p0) in before.iter().enumerate().take(3) {
        let r = &w.robots[i];
        let want = planning_reward(&sc.cfg.reward, r.subgoal, *p0, r.p, out.info.collisions[i]);
        assert_eq!(out.planning_rewards[i], want, "blue {i}");
    }
    assert!(out.info.collisions[0] && out.info.collisions[1]);
    assert!(
        out.planning_rewards[0] < -5.0,
        "a collision step costs 0.5 x 10"
    );

    // The navigation stage: the same formula towards the step's steering target.
    let sc = scenario_from("v4", "paper", None, &[]).unwrap();
    let mut nav = NavEnv::new(sc.clone(), task(), NavGoals::Random);
    nav.reset(3).unwrap();
    for _ in 0..20 {
        let targets: Vec<_> = (0..nav.robots())
            .map(|i| steer_target(nav.world(), i, nav.goals()[i]).0)
            .collect();
        let before: Vec<_> = nav.world().robots.iter().map(|r| r.p).collect();
        let cmds = nav.planner_commands();
        let out = nav.step(&cmds).unwrap();
        for i in 0..nav.robots() {
            let want = planning_reward(
                &sc.cfg.reward,
                targets[i],
                before[i],
                nav.world().robots[i].p,
                out.collisions[i],
            );
            assert_eq!(out.rewards[i], want);
        }
    }
}

#[test]
fn the_primitive_observation_sees_target_motion_walls_and_neighbours() {
    // Robot 0 at the origin facing +x; a wall 2 m to its left (+y) along x; robot 1
    // at 1.5 m ahead; the others far away.
    let map = Map::from_toml(
        "name = \"wall\"\nwidth = 60.0\nheight = 40.0\nwall_thickness = 0.4\nwalls = [[-10.0, 2.2, 10.0, 2.2]]\n",
        "wall",
    )
    .unwrap();
    let sc = scenario(map, 2, &[]);
    let layout = Layout {
        blue: vec![pose(0.0, 0.0, 0.0), pose(1.5, 0.0, 0.0)],
        red: vec![pose(25.0, -15.0, 0.0), pose(27.0, -15.0, 0.0)],
    };
    let env = env(&sc, Control::Idle, Control::Idle, &layout);
    let s = spec();
    let mut o = vec![f32::NAN; s.features()];
    // Target 5 m behind the robot (-x).
    observe(
        env.world(),
        0,
        nalgebra::Point2::new(-5.0, 0.0),
        true,
        &s,
        &mut o,
    );
    assert!(
        (o[0] + 1.0).abs() < 1e-6 && o[1].abs() < 1e-6,
        "bearing behind: {:?}",
        &o[..2]
    );
    assert!((o[2] - 0.5).abs() < 1e-6, "5 m of a 10 m scale");
    assert_eq!(o[3], 1.0, "the target is the goal");
    assert_eq!(&o[4..7], &[0.0, 0.0, 0.0], "standing still");
    // Rays: 8 around the body; ray 2 points left (+y) and meets the wall's face at
    // 2.2 - 0.2 = 2.0 m: 1 - 2/4 = 0.5. Ray 0 (ahead) sees nothing within 4 m.
    let rays = &o[7..15];
    assert!((rays[2] - 0.5).abs() < 1e-4, "{rays:?}");
    assert_eq!(rays[0], 0.0);
    assert_eq!(rays[6], 0.0, "nothing to the right");
    // Neighbour 1: robot 1, 1.5 m ahead: (0.375, 0) of a 4 m range, present.
    let nb = &o[15..20];
    assert!(
        (nb[0] - 0.375).abs() < 1e-6 && nb[1].abs() < 1e-6 && nb[4] == 1.0,
        "{nb:?}"
    );
    // The second neighbour slot is empty (the others are out of range).
    assert_eq!(&o[20..25], &[0.0; 5]);
}

/// A pilot that records how many robots it drove and commands full speed straight on.
#[derive(Debug)]
struct Straight {
    spec: ObsSpec,
    calls: Mutex<Vec<usize>>,
}

impl Pilot for Straight {
    fn spec(&self) -> &ObsSpec {
        &self.spec
    }
    fn commands(&self, obs: &[f32], out: &mut [Command]) {
        assert_eq!(obs.len(), out.len() * self.spec.features());
        self.calls.lock().unwrap().push(out.len());
        for c in out {
            *c = Command {
                v_bar: 100.0,
                omega_bar: 0.0,
            };
        }
    }
}

#[test]
fn a_pilot_drives_both_teams_within_the_bounds() {
    let sc = scenario(open_map(80.0, 60.0), 2, &["lowlevel=learned:/nowhere"]);
    // Without its pilot the scenario is refused, naming the folder.
    let err = swarm_sim::Env::new(sc.clone(), Default::default()).unwrap_err();
    assert!(err.to_string().contains("learned:/nowhere"), "{err}");
    let pilot = Arc::new(Straight {
        spec: spec(),
        calls: Mutex::new(Vec::new()),
    });
    let sc = sc.with_pilot(pilot.clone()).unwrap();
    let layout = Layout {
        blue: vec![pose(-30.0, -20.0, 0.0), pose(-30.0, 20.0, 0.0)],
        red: vec![
            pose(30.0, -20.0, std::f32::consts::PI),
            pose(30.0, 20.0, std::f32::consts::PI),
        ],
    };
    let mut env = env(&sc, Control::Expert, Control::Expert, &layout);
    for _ in 0..5 {
        env.step(&[None, None]).unwrap();
    }
    assert_eq!(
        *pilot.calls.lock().unwrap(),
        vec![4; 5],
        "all four robots, every step"
    );
    // Full speed straight on, clamped to v_max: the heading never changes and the
    // speed approaches v_max from below.
    for r in &env.world().robots {
        assert!(r.omega.abs() < 1e-6);
        let speed = r.v.norm();
        assert!(speed > 0.0 && speed <= sc.cfg.robot.v_max + 1e-6, "{speed}");
    }
}

#[test]
fn the_lowlevel_switch_is_checked() {
    for bad in ["lowlevel=learned:", "lowlevel=mlp", "lowlevel=learned:  "] {
        let err = GameConfig::load("paper", &[bad.to_string()]).unwrap_err();
        assert!(err.to_string().contains("lowlevel"), "{bad}: {err}");
    }
    assert_eq!(GameConfig::paper().lowlevel, "planner");
    // Configs stored before the switch existed read as the planner.
    let mut doc: toml::Table =
        toml::from_str(&toml::to_string(&GameConfig::paper()).unwrap()).unwrap();
    doc.remove("lowlevel");
    let old: GameConfig = toml::Value::Table(doc).try_into().unwrap();
    assert_eq!(old.lowlevel, "planner");
}

#[test]
fn unit_actions_map_into_the_command_bounds() {
    let robot = GameConfig::paper().robot;
    for (a0, a1) in [
        (-1.0, -1.0),
        (1.0, 1.0),
        (5.0, -7.0),
        (f32::NAN, f32::INFINITY),
        (0.0, 0.0),
    ] {
        let c = command_from_unit(a0, a1, &robot);
        assert!(
            (0.0..=robot.v_max).contains(&c.v_bar),
            "{a0} -> {}",
            c.v_bar
        );
        assert!(
            c.omega_bar.abs() <= robot.omega_max,
            "{a1} -> {}",
            c.omega_bar
        );
    }
    let c = command_from_unit(0.5, -0.25, &robot);
    let u = unit_from_command(c, &robot);
    assert!((u[0] - 0.5).abs() < 1e-6 && (u[1] + 0.25).abs() < 1e-6);
}

#[test]
fn goal_chains_do_not_depend_on_the_driving() {
    let sc = scenario_from("v4", "paper", None, &[]).unwrap();
    let drive = |planner: bool| {
        let mut nav = NavEnv::new(sc.clone(), task(), NavGoals::Random);
        nav.reset(11).unwrap();
        let first = nav.goals().to_vec();
        let mut seen: Vec<Vec<_>> = vec![vec![]; nav.robots()];
        loop {
            let cmds = if planner {
                nav.planner_commands()
            } else {
                vec![Command::default(); nav.robots()]
            };
            let out = nav.step(&cmds).unwrap();
            for (i, s) in seen.iter_mut().enumerate() {
                if out.arrived[i] || out.timed_out[i] {
                    s.push(nav.goals()[i]);
                }
            }
            if out.done {
                break;
            }
        }
        let stats = nav.take_stats();
        (first, seen, stats)
    };
    let (first_a, seen_a, stats_a) = drive(true);
    let (first_b, seen_b, stats_b) = drive(false);
    assert_eq!(first_a, first_b);
    // Standing still reaches nothing; every goal it passes on is a timeout, and the
    // planner's later goals are the same chain, only reached sooner.
    assert_eq!(stats_b.reached, 0);
    assert!(stats_a.reached > 0, "{stats_a:?}");
    for (a, b) in seen_a.iter().zip(&seen_b) {
        let k = a.len().min(b.len());
        assert_eq!(a[..k], b[..k]);
    }
    // Every goal lies goal_min..goal_max from the previous one.
    for (i, a) in seen_a.iter().enumerate() {
        let mut prev = first_a[i];
        for g in a {
            let d = (g - prev).norm();
            assert!((3.0 - 1e-4..=8.0 + 1e-4).contains(&d), "{d}");
            prev = *g;
        }
    }
    // The wrong number of commands is refused.
    let mut nav = NavEnv::new(sc, task(), NavGoals::Macro);
    nav.reset(1).unwrap();
    assert!(nav.step(&[Command::default()]).is_err());
}
