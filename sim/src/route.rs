//! Global routes for the low level: a roadmap of waypoints just off the walls'
//! corners, their visibility graph and all-pairs shortest paths, computed once per
//! scenario. When a robot does not see its subgoal, the planner steers towards the
//! first waypoint of the shortest route instead, so a robot in a room leaves by a
//! door rather than pressing against the wall that faces its subgoal.

use crate::geometry::Walls;
use nalgebra::{Point2, Vector2};
use std::sync::OnceLock;

/// Side of the grid cells that cache which waypoints are visible (m).
const CELL: f32 = 1.0;
/// Waypoints kept per cell: the nearest visible ones. A route leaves through a near
/// waypoint at little extra length, and this bounds the search to 16 x 16 pairs.
const NEAREST: usize = 16;

#[derive(Debug)]
pub struct Roadmap {
    points: Vec<Point2<f32>>,
    /// Shortest-path lengths between waypoints (K x K, infinite when unconnected).
    dist: Vec<f32>,
    /// Clearance of a robot's path from the walls (m).
    clearance: f32,
    origin: Point2<f32>,
    nx: usize,
    ny: usize,
    /// Per grid cell, the waypoints visible from its centre, computed on first use.
    visible: Vec<OnceLock<Vec<u16>>>,
}

impl Clone for Roadmap {
    fn clone(&self) -> Self {
        Roadmap {
            points: self.points.clone(),
            dist: self.dist.clone(),
            clearance: self.clearance,
            origin: self.origin,
            nx: self.nx,
            ny: self.ny,
            visible: self
                .visible
                .iter()
                .map(|c| {
                    c.get()
                        .map_or_else(OnceLock::new, |v| OnceLock::from(v.clone()))
                })
                .collect(),
        }
    }
}

/// True when a disc of radius `clearance` can travel from `a` to `b`: the centre line
/// and both edges of the swept band are clear.
pub fn band_clear(walls: &Walls, a: Point2<f32>, b: Point2<f32>, clearance: f32) -> bool {
    let d = b - a;
    let len = d.norm();
    if len < 1e-6 {
        return true;
    }
    let side = Vector2::new(-d.y, d.x) / len * clearance;
    walls.line_of_sight(a, b)
        && walls.line_of_sight(a + side, b + side)
        && walls.line_of_sight(a - side, b - side)
}

impl Roadmap {
    /// Waypoints at `offset` diagonally off every wall corner that a robot of radius
    /// `radius` can stand on; edges where a robot can drive straight between them.
    pub fn new(walls: &Walls, radius: f32, offset: f32) -> Roadmap {
        let mut points: Vec<Point2<f32>> = Vec::new();
        for (iso, cuboid) in walls.map_shapes() {
            let h = cuboid.half_extents;
            for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                let local = Point2::new(sx * (h.x + offset), sy * (h.y + offset));
                let p = iso * local;
                if walls.is_free(p, radius + 0.05) && points.iter().all(|q| (q - p).norm() > 0.3) {
                    points.push(p);
                }
            }
        }
        let k = points.len();
        let mut dist = vec![f32::INFINITY; k * k];
        for a in 0..k {
            dist[a * k + a] = 0.0;
            for b in (a + 1)..k {
                if band_clear(walls, points[a], points[b], radius) {
                    let d = (points[b] - points[a]).norm();
                    dist[a * k + b] = d;
                    dist[b * k + a] = d;
                }
            }
        }
        // Floyd-Warshall: K is about 150 for the five-rooms map.
        for m in 0..k {
            for a in 0..k {
                let am = dist[a * k + m];
                if !am.is_finite() {
                    continue;
                }
                for b in 0..k {
                    let via = am + dist[m * k + b];
                    if via < dist[a * k + b] {
                        dist[a * k + b] = via;
                    }
                }
            }
        }
        let half = walls.half_extents();
        let nx = (2.0 * half.x / CELL).ceil() as usize;
        let ny = (2.0 * half.y / CELL).ceil() as usize;
        Roadmap {
            points,
            dist,
            clearance: radius,
            origin: Point2::new(-half.x, -half.y),
            nx,
            ny,
            visible: (0..nx * ny).map(|_| OnceLock::new()).collect(),
        }
    }

    pub fn waypoints(&self) -> &[Point2<f32>] {
        &self.points
    }

    fn cell_of(&self, p: Point2<f32>) -> usize {
        let ix = (((p.x - self.origin.x) / CELL) as usize).min(self.nx - 1);
        let iy = (((p.y - self.origin.y) / CELL) as usize).min(self.ny - 1);
        iy * self.nx + ix
    }

    /// The nearest waypoints visible from the centre of p's cell.
    fn visible_from(&self, walls: &Walls, p: Point2<f32>) -> &[u16] {
        let c = self.cell_of(p);
        self.visible[c].get_or_init(|| {
            let centre = Point2::new(
                self.origin.x + ((c % self.nx) as f32 + 0.5) * CELL,
                self.origin.y + ((c / self.nx) as f32 + 0.5) * CELL,
            );
            let mut seen: Vec<u16> = (0..self.points.len() as u16)
                .filter(|&w| walls.line_of_sight(centre, self.points[w as usize]))
                .collect();
            seen.sort_by(|&a, &b| {
                let da = (self.points[a as usize] - centre).norm_squared();
                let db = (self.points[b as usize] - centre).norm_squared();
                da.total_cmp(&db).then(a.cmp(&b))
            });
            seen.truncate(NEAREST);
            seen
        })
    }

    /// Where a robot at `p` should head to reach `goal`: the goal itself when it is in
    /// sight, otherwise the first waypoint (farther than `reach`) of the shortest route.
    pub fn next_target(
        &self,
        walls: &Walls,
        p: Point2<f32>,
        goal: Point2<f32>,
        reach: f32,
    ) -> Point2<f32> {
        if self.points.is_empty() || walls.line_of_sight(p, goal) {
            return goal;
        }
        let k = self.points.len();
        let from = self.visible_from(walls, p);
        let to = self.visible_from(walls, goal);
        let mut best: Option<(f32, usize)> = None;
        for &a in from {
            let a = a as usize;
            let pa = (self.points[a] - p).norm();
            if pa <= reach {
                continue;
            }
            for &b in to {
                let b = b as usize;
                let cost = pa + self.dist[a * k + b] + (goal - self.points[b]).norm();
                if best.is_none_or(|(c, _)| cost < c) {
                    best = Some((cost, a));
                }
            }
        }
        best.map_or(goal, |(_, a)| self.points[a])
    }
}
