//! The low level: the planner reaches subgoals in the open and, with waypoint routes,
//! leaves a room by its door to reach a subgoal behind the room's wall.

mod common;
use common::*;
use nalgebra::Point2;
use swarm_sim::dynamics::{integrate, resolve_contacts};
use swarm_sim::{Control, Layout, Map};

/// Steps robot 0 (everything else idle far away) towards `goal`; the step it arrives.
fn drive(
    overrides: &[&str],
    start: (f32, f32, f32),
    goal: (f32, f32),
    steps: usize,
) -> Option<usize> {
    let sc = scenario(Map::load("five-rooms").unwrap(), 1, overrides);
    let layout = Layout {
        blue: vec![pose(start.0, start.1, start.2)],
        red: vec![pose(28.0, 15.0, 0.0)],
    };
    let env = env(&sc, Control::Idle, Control::Idle, &layout);
    let mut w = env.world().clone();
    let goal = Point2::new(goal.0, goal.1);
    for k in 0..steps {
        let cmd = swarm_sim::planner::plan(&w, 0, goal);
        integrate(&mut w.robots[0], cmd, &sc.cfg.robot, sc.cfg.world.dt);
        let mut hit = vec![false; 2];
        resolve_contacts(&mut w, &mut hit);
        if (w.robots[0].p - goal).norm() < 1.0 {
            return Some(k);
        }
    }
    None
}

#[test]
fn reaches_a_goal_in_the_open_at_about_top_speed() {
    // 20 m with a 90 degree initial turn: at 1.5 m/s, 13.3 s plus the turn and the lags.
    let k = drive(&[], (-25.0, -14.0, 1.57), (-5.0, -14.0), 400).expect("reached");
    assert!(k < 200, "took {k} steps");
}

#[test]
fn routes_lead_out_of_a_room_through_its_door() {
    // Inside the left-lower room (x -17.8..-9.8, y -9..-3.2), goal straight below its
    // bottom wall piece; the door of that wall is at x in [-13.8, -10.8].
    let start = (-16.0, -5.0, 0.0);
    let goal = (-16.0, -12.0);
    let routed = drive(&[], start, goal, 600);
    assert!(routed.is_some(), "with routes the robot reaches the goal");
    let reactive = drive(&["planner.route=false"], start, goal, 600);
    assert!(
        reactive.is_none(),
        "the reactive field alone is stuck at the wall (reached at {reactive:?})"
    );
}

#[test]
fn waypoints_stand_in_free_space() {
    let sc = scenario(Map::load("five-rooms").unwrap(), 1, &[]);
    let roadmap = sc
        .roadmap
        .as_ref()
        .expect("routes are on in the paper profile");
    assert!(roadmap.waypoints().len() > 40);
    for p in roadmap.waypoints() {
        assert!(sc.walls.is_free(*p, sc.cfg.robot.radius));
    }
}
