//! Initial layouts: team zones (paper) or a mixed integer grid (authors' code), with a
//! bounded number of tries and an error that names the scenario.

use crate::config::SpawnMode;
use crate::error::{MapError, SimError};
use crate::geometry::Walls;
use crate::map::Map;
use crate::state::{Layout, Pose, Scenario};
use nalgebra::Point2;
use rand::seq::SliceRandom;
use rand::Rng;

/// Refuses a map on which no robot of this radius fits anywhere.
pub fn check_free_space(map: &Map, walls: &Walls, radius: f32) -> Result<(), MapError> {
    let h = map.half_extents();
    let step = (radius / 2.0).max(0.05);
    let (nx, ny) = (
        (map.width / step) as usize + 1,
        (map.height / step) as usize + 1,
    );
    let free = (0..nx.min(4000)).any(|ix| {
        (0..ny.min(4000)).any(|iy| {
            let p = Point2::new(-h.x + ix as f32 * step, -h.y + iy as f32 * step);
            walls.is_free(p, radius)
        })
    });
    if free {
        Ok(())
    } else {
        Err(MapError::Invalid {
            source_name: map.name.clone(),
            reason: format!("no free space to spawn a robot of radius {radius} m"),
        })
    }
}

/// Draws a layout for the scenario.
pub fn draw_layout(sc: &Scenario, rng: &mut impl Rng) -> Result<Layout, SimError> {
    match sc.cfg.spawn.mode {
        SpawnMode::Zones => zones(sc, rng),
        SpawnMode::Grid => grid(sc, rng),
    }
}

fn spawn_error(sc: &Scenario, tries: u32, reason: &str) -> SimError {
    SimError::Spawn {
        scenario: sc.name.clone(),
        map: sc.map.name.clone(),
        n: sc.n,
        tries,
        reason: reason.to_string(),
    }
}

fn zones(sc: &Scenario, rng: &mut impl Rng) -> Result<Layout, SimError> {
    let s = &sc.cfg.spawn;
    let r = sc.cfg.robot.radius;
    let h = sc.walls.half_extents();
    let clear = r + s.wall_margin;
    let zone_w = s.zone_fraction * sc.map.width;
    let left = (-h.x + clear, -h.x + zone_w - clear);
    let right = (h.x - zone_w + clear, h.x - clear);
    let (blue_zone, red_zone) = if s.swap_sides {
        (right, left)
    } else {
        (left, right)
    };
    let y_range = (-h.y + clear, h.y - clear);
    if blue_zone.0 >= blue_zone.1 || y_range.0 >= y_range.1 {
        return Err(spawn_error(
            sc,
            0,
            "the spawn zone is narrower than a robot",
        ));
    }
    let team_gap = s.team_spacing_radii * r;
    let mut placed: Vec<(Point2<f32>, bool)> = Vec::with_capacity(2 * sc.n);
    let mut poses = Vec::with_capacity(2 * sc.n);
    for k in 0..2 * sc.n {
        let is_blue = k < sc.n;
        let zone = if is_blue { blue_zone } else { red_zone };
        let mut ok = None;
        for _ in 0..s.max_tries {
            let p = Point2::new(
                rng.random_range(zone.0..zone.1),
                rng.random_range(y_range.0..y_range.1),
            );
            if !sc.walls.is_free(p, clear) {
                continue;
            }
            let fits = placed.iter().all(|&(q, blue)| {
                let d = (q - p).norm();
                if blue == is_blue {
                    d >= team_gap
                } else {
                    d >= s.d_min
                }
            });
            if fits {
                ok = Some(p);
                break;
            }
        }
        let p = ok.ok_or_else(|| {
            spawn_error(
                sc,
                s.max_tries,
                &format!(
                    "robot {k} fits nowhere in its zone (d_min {} m, team spacing {} m)",
                    s.d_min, team_gap
                ),
            )
        })?;
        placed.push((p, is_blue));
        let phi = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
        poses.push(Pose {
            x: p.x,
            y: p.y,
            phi,
        });
    }
    let red = poses.split_off(sc.n);
    Ok(Layout { blue: poses, red })
}

fn grid(sc: &Scenario, rng: &mut impl Rng) -> Result<Layout, SimError> {
    let s = &sc.cfg.spawn;
    let r = sc.cfg.robot.radius;
    let h = sc.walls.half_extents();
    let clear = r + s.wall_margin;
    let mut cells: Vec<Point2<f32>> = Vec::new();
    for ix in (-h.x.floor() as i64)..=(h.x.floor() as i64) {
        for iy in (-h.y.floor() as i64)..=(h.y.floor() as i64) {
            let p = Point2::new(ix as f32, iy as f32);
            if sc.walls.is_free(p, clear) {
                cells.push(p);
            }
        }
    }
    cells.shuffle(rng);
    let mut chosen: Vec<Point2<f32>> = Vec::with_capacity(2 * sc.n);
    let mut tries = 0u32;
    for p in cells {
        if chosen.len() == 2 * sc.n || tries >= s.max_tries {
            break;
        }
        tries += 1;
        if chosen.iter().all(|q| (q - p).norm() >= s.grid_min_distance) {
            chosen.push(p);
        }
    }
    if chosen.len() < 2 * sc.n {
        return Err(spawn_error(
            sc,
            tries,
            &format!(
                "only {} free grid points at least {} m apart",
                chosen.len(),
                s.grid_min_distance
            ),
        ));
    }
    let mut poses: Vec<Pose> = chosen
        .into_iter()
        .map(|p| Pose {
            x: p.x,
            y: p.y,
            phi: rng.random_range(-std::f32::consts::PI..std::f32::consts::PI),
        })
        .collect();
    let red = poses.split_off(sc.n);
    Ok(Layout { blue: poses, red })
}
