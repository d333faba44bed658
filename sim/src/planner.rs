//! The default low level: a deterministic reactive planner from p_i to q_i.
//!
//! An artificial potential field (attraction to the subgoal, repulsion from walls via
//! parry distance queries and from nearby robots, plus a tangential term that slides
//! along walls instead of stopping at them) gives a desired direction; a heading
//! controller with a short prediction horizon (damping the slow rotational dynamics)
//! turns it into (v_bar, omega_bar), slowing down for sharp turns and near the subgoal.

use crate::dynamics::{wrap_angle, Command};
use crate::state::World;
use nalgebra::{Point2, Vector2};

/// The command that drives robot i towards `goal`.
pub fn plan(world: &World, i: usize, goal: Point2<f32>) -> Command {
    let cfg = world.cfg();
    let pc = &cfg.planner;
    let r = cfg.robot.radius;
    let me = &world.robots[i];
    // The same target a learned pilot steers to: the goal, or the route's next waypoint.
    let (target, is_goal) = crate::lowlevel::steer_target(world, i, goal);
    // Slow down near the subgoal only, not at the waypoints on the way.
    let slow_dist = if is_goal {
        (goal - me.p).norm()
    } else {
        f32::INFINITY
    };
    let to_goal = target - me.p;
    let dist = to_goal.norm();
    let mut dir = if dist > 1e-6 {
        to_goal / dist
    } else {
        Vector2::zeros()
    };
    let attraction = dir;

    if pc.wall_influence > 0.0 {
        world
            .walls()
            .for_each_near(me.p, r + pc.wall_influence, |w| {
                let gap = (w.distance - r).max(0.02);
                let strength = pc.wall_gain * (1.0 / gap - 1.0 / pc.wall_influence).max(0.0);
                if strength <= 0.0 {
                    return;
                }
                let n = w.normal;
                // Only walls the robot is heading into push; the tangent keeps it moving.
                let into = -attraction.dot(&n);
                if into <= 0.0 {
                    return;
                }
                let mut t = Vector2::new(-n.y, n.x);
                if t.dot(&attraction) < 0.0 {
                    t = -t;
                }
                dir += (n * into + t * pc.tangential_gain * into) * strength.min(10.0);
            });
    }
    if pc.robot_influence > 0.0 {
        let reach = 2.0 * r + pc.robot_influence;
        for (j, other) in world.robots.iter().enumerate() {
            if j == i || !other.alive {
                continue;
            }
            let away = me.p - other.p;
            let d2 = away.norm_squared();
            if d2 >= reach * reach || d2 < 1e-12 {
                continue;
            }
            let d = d2.sqrt();
            let gap = (d - 2.0 * r).max(0.02);
            let strength = pc.robot_gain * (1.0 / gap - 1.0 / pc.robot_influence).max(0.0);
            dir += away / d * strength.min(10.0);
        }
    }
    if dir.norm_squared() < 1e-12 {
        return Command {
            v_bar: 0.0,
            omega_bar: -me.omega,
        };
    }
    let desired = dir.y.atan2(dir.x);
    let predicted = me.phi + me.omega * pc.heading_lookahead;
    let err = wrap_angle(desired - predicted);
    let heading_err = wrap_angle(desired - me.phi);
    let omega_bar = pc.heading_gain * err;
    let near = if pc.slow_radius > 0.0 {
        (slow_dist / pc.slow_radius).min(1.0)
    } else {
        1.0
    };
    let v_bar = cfg.robot.v_max * heading_err.cos().max(0.0) * near;
    Command { v_bar, omega_bar }.clamped(&cfg.robot)
}
