//! Second-order differential-drive dynamics (paper eqs. 1-10) and contact resolution.

use crate::config::RobotConfig;
use crate::state::{Robot, World};
use nalgebra::Vector2;

/// A primitive action u = (v_bar, omega_bar): desired body speed along the heading
/// (no lateral motion) and desired angular velocity.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Command {
    pub v_bar: f32,
    pub omega_bar: f32,
}

impl Command {
    /// Clamps the command to v_bar in [0, v_max], omega_bar in [-omega_max, omega_max].
    pub fn clamped(self, cfg: &RobotConfig) -> Command {
        Command {
            v_bar: self.v_bar.clamp(0.0, cfg.v_max),
            omega_bar: self.omega_bar.clamp(-cfg.omega_max, cfg.omega_max),
        }
    }
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f32) -> f32 {
    use std::f32::consts::PI;
    let mut a = a % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// One explicit Euler step of eqs. 1-4 with the inputs of eqs. 9-10:
/// a_f = eps_v (R v_bar_b - v_f), alpha_b = eps_omega (omega_bar - omega);
/// p += v_f dt, v_f += a_f dt, phi += omega dt, omega += alpha_b dt.
/// The heading is integrated as an angle, so R(phi) stays an exact rotation.
pub fn integrate(robot: &mut Robot, cmd: Command, cfg: &RobotConfig, dt: f32) {
    let cmd = cmd.clamped(cfg);
    let a_f = cfg.eps_v * (robot.forward() * cmd.v_bar - robot.v);
    let alpha_b = cfg.eps_omega * (cmd.omega_bar - robot.omega);
    robot.p += robot.v * dt;
    robot.v += a_f * dt;
    robot.phi = wrap_angle(robot.phi + robot.omega * dt);
    robot.omega += alpha_b * dt;
}

/// Removes the velocity component that points into a contact (`normal` points away
/// from the obstacle).
fn remove_inward(v: &mut Vector2<f32>, normal: Vector2<f32>) {
    let vn = v.dot(&normal);
    if vn < 0.0 {
        *v -= normal * vn;
    }
}

/// Pushes live robots out of each other and out of walls along the contact normals,
/// removing the velocity into each contact. Walls are resolved last in every pass, so a
/// robot never ends inside a wall. Sets `collided[i]` for every robot with a contact.
pub fn resolve_contacts(world: &mut World, collided: &mut [bool]) {
    let r = world.cfg().robot.radius;
    let passes = world.cfg().world.collision_iterations;
    let scenario = world.scenario.clone();
    let walls = &scenario.walls;
    let m = world.robots.len();
    for _ in 0..passes {
        let mut any = false;
        for i in 0..m {
            if !world.robots[i].alive {
                continue;
            }
            for j in (i + 1)..m {
                if !world.robots[j].alive {
                    continue;
                }
                let d = world.robots[j].p - world.robots[i].p;
                let dist2 = d.norm_squared();
                if dist2 >= (2.0 * r) * (2.0 * r) {
                    continue;
                }
                let dist = dist2.sqrt();
                // Coincident centres: separate along x, lower index to the left.
                let n = if dist > 1e-6 {
                    d / dist
                } else {
                    Vector2::new(1.0, 0.0)
                };
                let push = n * ((2.0 * r - dist) / 2.0 + 1e-5);
                world.robots[i].p -= push;
                world.robots[j].p += push;
                remove_inward(&mut world.robots[i].v, -n);
                remove_inward(&mut world.robots[j].v, n);
                collided[i] = true;
                collided[j] = true;
                any = true;
            }
        }
        for (i, robot) in world.robots.iter_mut().enumerate() {
            if !robot.alive {
                continue;
            }
            // Resolve the deepest contact first, then look again: corners take two.
            for _ in 0..3 {
                let Some(w) = walls.nearest(robot.p, r) else {
                    break;
                };
                if w.distance >= r {
                    break;
                }
                robot.p += w.normal * (r - w.distance + 1e-5);
                remove_inward(&mut robot.v, w.normal);
                collided[i] = true;
                any = true;
            }
        }
        if !any {
            break;
        }
    }
}
