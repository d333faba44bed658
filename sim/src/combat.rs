//! Combat: launches at the nearest seen enemy in the attack sector, reload in whole
//! steps, and the hit test of eq. 26, all resolved from one snapshot so that index
//! order never gives either team first strike.

use crate::dynamics::wrap_angle;
use crate::state::World;
use nalgebra::Point2;

/// A missile launched this step, with the snapshot positions the hit test needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Launch {
    pub shooter: usize,
    pub target: usize,
    /// p_i[k]
    pub from: Point2<f32>,
    /// p_j[k]
    pub target_at: Point2<f32>,
}

/// True when robot i has robot j inside its attack sector: distance <= rho_a and
/// bearing within psi_a of its heading.
pub fn in_sector(world: &World, i: usize, j: usize) -> bool {
    let c = &world.cfg().combat;
    let (a, b) = (&world.robots[i], &world.robots[j]);
    let d = b.p - a.p;
    let dist2 = d.norm_squared();
    if dist2 > c.rho_a * c.rho_a {
        return false;
    }
    if dist2 < 1e-12 {
        return true;
    }
    wrap_angle(d.y.atan2(d.x) - a.phi).abs() <= c.psi_a
}

/// Decides every launch of this step from the current snapshot and updates reload:
/// a loaded robot launches at the nearest seen enemy in its sector and then reloads
/// for exactly `k_r` steps (it can launch again `k_r + 1` steps later).
pub fn fire(world: &mut World) -> Vec<Launch> {
    let mut launches = Vec::new();
    fire_into(world, &mut launches);
    launches
}

/// [`fire`] into a reused buffer.
pub fn fire_into(world: &mut World, launches: &mut Vec<Launch>) {
    launches.clear();
    let k_r = world.cfg().combat.k_r;
    for i in 0..world.robots.len() {
        if !world.robots[i].alive {
            continue;
        }
        if world.robots[i].reload > 0 {
            world.robots[i].reload -= 1;
            continue;
        }
        let target = world
            .seen_enemies(i)
            .filter(|&j| in_sector(world, i, j))
            .min_by(|&a, &b| world.dist(i, a).total_cmp(&world.dist(i, b)));
        if let Some(j) = target {
            launches.push(Launch {
                shooter: i,
                target: j,
                from: world.robots[i].p,
                target_at: world.robots[j].p,
            });
        }
    }
    for l in launches.iter() {
        world.robots[l.shooter].reload = k_r;
    }
}

/// Eq. 26: with d = |p_j[k] - p_i[k]|, the missile hits when the angle between
/// p_j[k] - p_i[k] and p_j[k+1] - p_i[k] is at most atan(rho_c / d).
pub fn hits(launch: &Launch, target_now: Point2<f32>, rho_c: f32) -> bool {
    let u = launch.target_at - launch.from;
    let w = target_now - launch.from;
    let d = u.norm();
    if d < 1e-9 {
        return true;
    }
    let angle = (u.x * w.y - u.y * w.x).abs().atan2(u.dot(&w));
    angle <= (rho_c / d).atan()
}
