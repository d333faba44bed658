//! Static geometry through parry2d: wall pieces (and the arena border) as cuboids in
//! a BVH. Line of sight, wall contacts of a robot's disc, and wall distances for the
//! planner are all queries on that one structure.

use crate::map::Map;
use nalgebra::{Isometry2, Point2, Vector2};
use parry2d::bounding_volume::{Aabb, BoundingVolume};
use parry2d::partitioning::{Bvh, BvhBuildStrategy, TraversalAction};
use parry2d::query::{PointQuery, Ray, RayCast};
use parry2d::shape::Cuboid;

/// Thickness of the border walls placed just outside the arena (m).
const BORDER_THICKNESS: f32 = 2.0;

/// A wall near a point: distance from the point to the wall's surface, and the unit
/// normal pointing from the wall towards the point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallNear {
    pub distance: f32,
    pub normal: Vector2<f32>,
}

/// The walls of a map, queryable.
#[derive(Clone, Debug)]
pub struct Walls {
    shapes: Vec<(Isometry2<f32>, Cuboid)>,
    /// Number of map wall pieces (the border cuboids follow them in `shapes`).
    map_walls: usize,
    bvh: Bvh,
    half: Vector2<f32>,
}

impl Walls {
    /// Builds the geometry of a map. Each piece is a box of the wall's thickness whose
    /// ends extend by half the thickness, so that pieces meeting at a corner close it.
    pub fn new(map: &Map) -> Self {
        let t = map.wall_thickness;
        let half = map.half_extents();
        let mut shapes: Vec<(Isometry2<f32>, Cuboid)> = map
            .segments()
            .map(|(a, b)| {
                let d = b - a;
                let len = d.norm();
                let centre = nalgebra::center(&a, &b);
                let iso = Isometry2::new(centre.coords, d.y.atan2(d.x));
                (iso, Cuboid::new(Vector2::new(len / 2.0 + t / 2.0, t / 2.0)))
            })
            .collect();
        let map_walls = shapes.len();
        let bt = BORDER_THICKNESS / 2.0;
        for (cx, cy, hx, hy) in [
            (0.0, half.y + bt, half.x + 2.0 * bt, bt),
            (0.0, -half.y - bt, half.x + 2.0 * bt, bt),
            (half.x + bt, 0.0, bt, half.y + 2.0 * bt),
            (-half.x - bt, 0.0, bt, half.y + 2.0 * bt),
        ] {
            shapes.push((
                Isometry2::translation(cx, cy),
                Cuboid::new(Vector2::new(hx, hy)),
            ));
        }
        let aabbs: Vec<Aabb> = shapes.iter().map(|(iso, c)| c.aabb(iso)).collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
        Walls {
            shapes,
            map_walls,
            bvh,
            half,
        }
    }

    /// Half the arena's width and height.
    pub fn half_extents(&self) -> Vector2<f32> {
        self.half
    }

    /// The map's wall pieces as placed cuboids (without the border).
    pub fn map_shapes(&self) -> &[(Isometry2<f32>, Cuboid)] {
        &self.shapes[..self.map_walls]
    }

    /// Number of wall pieces of the map (without the border).
    pub fn map_wall_count(&self) -> usize {
        self.map_walls
    }

    /// True when the segment from `a` to `b` crosses no wall. Stops at the first hit.
    pub fn line_of_sight(&self, a: Point2<f32>, b: Point2<f32>) -> bool {
        let dir = b - a;
        if dir.norm_squared() < 1e-12 {
            return true;
        }
        let ray = Ray::new(a, dir);
        // The segment's box prunes most nodes before the (costlier) ray-box test.
        let seg_box = Aabb::new(a.inf(&b), a.sup(&b));
        let mut blocked = false;
        self.bvh.traverse(|node| {
            let node_box = node.aabb();
            if !node_box.intersects(&seg_box) || node_box.cast_local_ray(&ray, 1.0, true).is_none()
            {
                return TraversalAction::Prune;
            }
            if let Some(leaf) = node.leaf_data() {
                let (iso, shape) = &self.shapes[leaf as usize];
                if shape.intersects_ray(iso, &ray, 1.0) {
                    blocked = true;
                    return TraversalAction::EarlyExit;
                }
            }
            TraversalAction::Continue
        });
        !blocked
    }

    /// Distance along the ray from `origin` in direction `dir` (unit) to the first wall,
    /// up to `max`.
    pub fn cast(&self, origin: Point2<f32>, dir: Vector2<f32>, max: f32) -> Option<f32> {
        let ray = Ray::new(origin, dir);
        self.bvh
            .cast_ray(&ray, max, |leaf, best| {
                let (iso, shape) = &self.shapes[leaf as usize];
                shape.cast_ray(iso, &ray, best, true)
            })
            .map(|(_, toi)| toi)
    }

    /// Calls `f` for every wall whose surface is within `range` of `p`. A point inside a
    /// wall reports a negative distance (minus its depth) and the normal towards the
    /// nearest surface point, pointing out of the wall.
    pub fn for_each_near(&self, p: Point2<f32>, range: f32, mut f: impl FnMut(WallNear)) {
        let query = Aabb::new(p - Vector2::repeat(range), p + Vector2::repeat(range));
        for leaf in self.bvh.intersect_aabb(&query) {
            let (iso, shape) = &self.shapes[leaf as usize];
            let local = iso.inverse_transform_point(&p);
            let proj = shape.project_local_point(&local, false);
            let offset = local - proj.point;
            let dist = offset.norm();
            let (distance, local_normal) = if proj.is_inside {
                // Push out towards the nearest surface point.
                if dist < 1e-9 {
                    (0.0, Vector2::new(0.0, 1.0))
                } else {
                    (-dist, -offset / dist)
                }
            } else if dist < 1e-9 {
                (
                    0.0,
                    local
                        .coords
                        .try_normalize(1e-9)
                        .unwrap_or(Vector2::new(0.0, 1.0)),
                )
            } else {
                (dist, offset / dist)
            };
            if distance <= range {
                f(WallNear {
                    distance,
                    normal: iso.rotation * local_normal,
                });
            }
        }
    }

    /// Distance from `p` to the nearest wall surface (negative inside a wall), if any
    /// wall is within `range`.
    pub fn nearest(&self, p: Point2<f32>, range: f32) -> Option<WallNear> {
        let mut best: Option<WallNear> = None;
        self.for_each_near(p, range, |w| {
            if best.is_none_or(|b| w.distance < b.distance) {
                best = Some(w);
            }
        });
        best
    }

    /// True when a disc of `clearance` radius at `p` lies inside the arena and touches
    /// no wall.
    pub fn is_free(&self, p: Point2<f32>, clearance: f32) -> bool {
        p.x.abs() <= self.half.x - clearance
            && p.y.abs() <= self.half.y - clearance
            && self
                .nearest(p, clearance)
                .is_none_or(|w| w.distance > clearance)
    }
}
