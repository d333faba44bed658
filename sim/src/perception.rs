//! Perception: who sees whom (range and line of sight, computed once per step),
//! the observation matrices O_i / Z_i (eq. 7) and the global state S (eq. 8).

use crate::config::PerceptionConfig;
use crate::state::World;
use nalgebra::Vector2;
use rand::Rng;
use rand_distr::StandardNormal;

/// Features per observation row without optional extras: relative position (2),
/// velocity (2), vitality, is_self, is_ally, is_enemy.
pub const BASE_FEATURES: usize = 8;
/// Features per global-state row: x, y, vx, vy, vitality.
pub const STATE_FEATURES: usize = 5;

/// The visibility matrix of one step.
#[derive(Clone, Debug, Default)]
pub struct Perception {
    m: usize,
    visible: Vec<bool>,
}

impl Perception {
    /// Computes who sees whom: j alive, within `rho_o` of i, and no wall on the segment.
    /// Symmetric, so each pair's line of sight is cast once.
    pub fn compute(world: &World) -> Perception {
        let mut p = Perception {
            m: world.robots.len(),
            visible: Vec::new(),
        };
        p.update(world);
        p
    }

    pub fn update(&mut self, world: &World) {
        let m = world.robots.len();
        let rho2 = world.cfg().perception.rho_o * world.cfg().perception.rho_o;
        self.m = m;
        self.visible.clear();
        self.visible.resize(m * m, false);
        let walls = world.walls();
        for i in 0..m {
            let a = &world.robots[i];
            if !a.alive {
                continue;
            }
            for j in (i + 1)..m {
                let b = &world.robots[j];
                if !b.alive || (b.p - a.p).norm_squared() > rho2 {
                    continue;
                }
                if walls.line_of_sight(a.p, b.p) {
                    self.visible[i * m + j] = true;
                    self.visible[j * m + i] = true;
                }
            }
        }
    }

    /// True when robot `i` sees robot `j` (never itself).
    #[inline]
    pub fn sees(&self, i: usize, j: usize) -> bool {
        self.visible[i * self.m + j]
    }
}

/// Features per observation row for this config.
pub fn obs_features(world: &World) -> usize {
    let p = &world.cfg().perception;
    BASE_FEATURES + usize::from(p.obs_reload) + usize::from(p.obs_time)
}

/// Index of the elapsed-share feature in an observation row (`perception.obs_time`),
/// after the reload feature; None when the time is not observed.
pub fn time_feature(p: &PerceptionConfig) -> Option<usize> {
    p.obs_time
        .then(|| BASE_FEATURES + usize::from(p.obs_reload))
}

/// Order of the rows of robot `i`'s observation: self, allies by index, enemies by index.
pub fn row_order(world: &World, i: usize) -> impl Iterator<Item = usize> + '_ {
    let team = world.robots[i].team;
    let allies = world.team_range(team).filter(move |&j| j != i);
    std::iter::once(i)
        .chain(allies)
        .chain(world.team_range(team.other()))
}

/// Writes robot `i`'s observation matrix (I rows x n_f features, row-major) into `out`.
/// Rows that `i` does not see are zero. Positions and velocities are in i's body frame,
/// scaled by rho_o and v_max. `elapsed` is the episode's elapsed share (step /
/// episode_steps), written on the robot's own row with `perception.obs_time`.
pub fn observe(world: &World, i: usize, elapsed: f32, rng: &mut impl Rng, out: &mut [f32]) {
    let cfg = world.cfg();
    let nf = obs_features(world);
    let me = &world.robots[i];
    out.fill(0.0);
    if !me.alive {
        return;
    }
    let (s, c) = me.phi.sin_cos();
    let to_body = |v: Vector2<f32>| Vector2::new(c * v.x + s * v.y, -s * v.x + c * v.y);
    let sigma = cfg.perception.noise_sigma;
    let inv_rho = 1.0 / cfg.perception.rho_o;
    let inv_v = 1.0 / cfg.robot.v_max;
    let inv_vit = 1.0 / cfg.robot.vitality as f32;
    let time = time_feature(&cfg.perception);
    for (row, j) in row_order(world, i).enumerate() {
        if j != i && !world.sees(i, j) {
            continue;
        }
        let other = &world.robots[j];
        let mut rel = other.p - me.p;
        if j != i && sigma > 0.0 {
            let nx: f32 = rng.sample(StandardNormal);
            let ny: f32 = rng.sample(StandardNormal);
            rel += Vector2::new(nx, ny) * sigma;
        }
        let rel = to_body(rel) * inv_rho;
        let vel = to_body(other.v) * inv_v;
        let f = &mut out[row * nf..(row + 1) * nf];
        f[0] = rel.x;
        f[1] = rel.y;
        f[2] = vel.x;
        f[3] = vel.y;
        f[4] = other.vitality as f32 * inv_vit;
        f[5] = f32::from(j == i);
        f[6] = f32::from(j != i && other.team == me.team);
        f[7] = f32::from(other.team != me.team);
        if cfg.perception.obs_reload && j == i {
            f[8] = if cfg.combat.k_r == 0 {
                0.0
            } else {
                me.reload as f32 / cfg.combat.k_r as f32
            };
        }
        if let Some(t) = time.filter(|_| j == i) {
            f[t] = elapsed;
        }
    }
}

/// Writes the global state S (I rows x 5, blue rows first): position scaled by the
/// arena half sizes, velocity / v_max, vitality / initial vitality. Dead rows keep
/// their last position with zero velocity and vitality.
pub fn global_state(world: &World, out: &mut [f32]) {
    let cfg = world.cfg();
    let h = world.walls().half_extents();
    let inv_v = 1.0 / cfg.robot.v_max;
    let inv_vit = 1.0 / cfg.robot.vitality as f32;
    for (row, r) in world.robots.iter().enumerate() {
        let f = &mut out[row * STATE_FEATURES..(row + 1) * STATE_FEATURES];
        f[0] = r.p.x / h.x;
        f[1] = r.p.y / h.y;
        if r.alive {
            f[2] = r.v.x * inv_v;
            f[3] = r.v.y * inv_v;
        } else {
            f[2] = 0.0;
            f[3] = 0.0;
        }
        f[4] = r.vitality as f32 * inv_vit;
    }
}
