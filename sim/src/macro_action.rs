//! The four macro-actions, their subgoals, and the events that end them (EDM).
//!
//! Each macro-action sets a subgoal q_i that is recomputed every step while it runs,
//! and ends by its own event. An action whose end condition already holds is masked
//! when choosing, so `avail` is exactly "not `ends`".

use crate::state::World;
use nalgebra::{Point2, Vector2};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// A macro-action, in the paper's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MacroAction {
    Search = 0,
    Escape = 1,
    Support = 2,
    Chase = 3,
}

/// Number of macro-actions.
pub const N_MACRO: usize = 4;

impl MacroAction {
    pub const ALL: [MacroAction; N_MACRO] = [
        MacroAction::Search,
        MacroAction::Escape,
        MacroAction::Support,
        MacroAction::Chase,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn from_index(i: usize) -> Option<MacroAction> {
        Self::ALL.get(i).copied()
    }

    pub fn name(self) -> &'static str {
        match self {
            MacroAction::Search => "search",
            MacroAction::Escape => "escape",
            MacroAction::Support => "support",
            MacroAction::Chase => "chase",
        }
    }

    /// Chasing and escaping robots are "engaged": allies support them, and seeing one
    /// ends a search.
    pub fn is_engaging(self) -> bool {
        matches!(self, MacroAction::Chase | MacroAction::Escape)
    }
}

/// What the end events of robot i look at.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Sight {
    pub enemy_seen: bool,
    pub engaged_ally_seen: bool,
}

impl Sight {
    pub fn of(world: &World, i: usize) -> Sight {
        Sight {
            enemy_seen: world.seen_enemies(i).next().is_some(),
            engaged_ally_seen: world.seen_allies(i).any(|j| world.robots[j].engaged),
        }
    }
}

/// The end event of each macro-action.
pub fn ends(action: MacroAction, sight: Sight) -> bool {
    match action {
        MacroAction::Search => sight.enemy_seen || sight.engaged_ally_seen,
        MacroAction::Escape | MacroAction::Chase => !sight.enemy_seen,
        MacroAction::Support => !sight.engaged_ally_seen,
    }
}

/// The avail mask: the actions whose end condition does not already hold. At least one
/// action is always available (search when nothing is seen).
pub fn avail(sight: Sight) -> [bool; N_MACRO] {
    MacroAction::ALL.map(|a| !ends(a, sight))
}

/// Among `candidates`, the robot with the lowest vitality, ties broken by distance
/// from robot i (then by index).
fn weakest_nearest(
    world: &World,
    i: usize,
    candidates: impl Iterator<Item = usize>,
) -> Option<usize> {
    candidates.min_by(|&a, &b| {
        let (ra, rb) = (&world.robots[a], &world.robots[b]);
        ra.vitality
            .cmp(&rb.vitality)
            .then(world.dist(i, a).total_cmp(&world.dist(i, b)))
    })
}

/// The seen enemy with the lowest vitality, ties broken by distance.
pub fn chase_target(world: &World, i: usize) -> Option<usize> {
    weakest_nearest(world, i, world.seen_enemies(i))
}

/// The seen engaged ally with the lowest vitality, ties broken by distance.
pub fn support_target(world: &World, i: usize) -> Option<usize> {
    weakest_nearest(
        world,
        i,
        world.seen_allies(i).filter(|&j| world.robots[j].engaged),
    )
}

/// Targeted macro-actions (`macro_actions.targeted`, paper eq. 21): the macro-action
/// that targeting robot `j` means for robot `i`, chase for an enemy and support for an
/// ally, when `i` may choose it now: `j` seen and, for an ally, engaged.
pub fn targeted_action(world: &World, i: usize, j: usize) -> Option<MacroAction> {
    if j == i || !world.sees(i, j) {
        return None;
    }
    let other = &world.robots[j];
    if other.team != world.robots[i].team {
        Some(MacroAction::Chase)
    } else if other.engaged {
        Some(MacroAction::Support)
    } else {
        None
    }
}

/// The targeted avail mask of robot `i`, one entry per observation row (the
/// perception's row order): true where [`targeted_action`] allows that row's robot.
pub fn target_avail(world: &World, i: usize, out: &mut [bool]) {
    for (slot, j) in out.iter_mut().zip(crate::perception::row_order(world, i)) {
        *slot = targeted_action(world, i, j).is_some();
    }
}

/// The end event of a targeted macro-action: its target is no longer seen (dead
/// robots are never seen) or, when supporting, no longer engaged. False without a
/// target.
pub fn target_lost(world: &World, i: usize) -> bool {
    let me = &world.robots[i];
    match me.target {
        None => false,
        Some(t) => {
            !world.sees(i, t)
                || (me.macro_action == MacroAction::Support && !world.robots[t].engaged)
        }
    }
}

/// The escape subgoal: p_i plus the look-ahead along the proximity-weighted sum of unit
/// vectors away from the seen enemies (weight 1/d), pushed back from walls and the
/// border within `escape_wall_range` (weight 1/d as well). None when no enemy is seen.
pub fn escape_subgoal(world: &World, i: usize) -> Option<Point2<f32>> {
    let cfg = &world.cfg().macro_actions;
    let me = &world.robots[i];
    let mut dir = Vector2::zeros();
    let mut any = false;
    for j in world.seen_enemies(i) {
        let away = me.p - world.robots[j].p;
        let d = away.norm().max(1e-3);
        dir += away / (d * d);
        any = true;
    }
    if !any {
        return None;
    }
    let r = world.cfg().robot.radius;
    let range = cfg.escape_wall_range;
    if range > 0.0 {
        let scale = dir.norm();
        world.walls().for_each_near(me.p, range + r, |w| {
            let d = (w.distance - r).max(0.05);
            dir += w.normal * scale * (1.0 / d - 1.0 / range).max(0.0);
        });
    }
    let dir = dir.try_normalize(1e-9).unwrap_or_else(|| me.forward());
    Some(clamp_inside(world, me.p + dir * cfg.escape_lookahead))
}

/// Keeps a subgoal inside the arena, one radius away from the border.
pub fn clamp_inside(world: &World, q: Point2<f32>) -> Point2<f32> {
    let h = world.walls().half_extents();
    let m = world.cfg().robot.radius * 1.5;
    Point2::new(q.x.clamp(-h.x + m, h.x - m), q.y.clamp(-h.y + m, h.y - m))
}

/// A uniformly random free point of the arena (a disc of twice the robot radius fits).
/// Falls back to `fallback` after a bounded number of tries.
pub fn random_free_point(world: &World, rng: &mut impl Rng, fallback: Point2<f32>) -> Point2<f32> {
    let h = world.walls().half_extents();
    let clearance = 2.0 * world.cfg().robot.radius;
    for _ in 0..1000 {
        let q = Point2::new(rng.random_range(-h.x..h.x), rng.random_range(-h.y..h.y));
        if world.walls().is_free(q, clearance) {
            return q;
        }
    }
    fallback
}

/// The subgoal of robot i's running macro-action this step: a targeted chase or
/// support follows its own target, a plain one the rule's. A macro-action whose target
/// is gone (only possible under `sync` timing) keeps its last subgoal.
pub fn macro_subgoal(
    world: &World,
    i: usize,
    rng: &mut impl Rng,
) -> (Point2<f32>, Option<Point2<f32>>) {
    let me = &world.robots[i];
    match me.macro_action {
        MacroAction::Search => {
            let reach = world.cfg().macro_actions.search_reach;
            let point = match me.search_point {
                Some(q) if (q - me.p).norm() > reach => q,
                _ => random_free_point(world, rng, me.p),
            };
            (point, Some(point))
        }
        MacroAction::Escape => (escape_subgoal(world, i).unwrap_or(me.subgoal), None),
        MacroAction::Support | MacroAction::Chase => {
            let target = match me.target {
                Some(t) => world.sees(i, t).then_some(t),
                None if me.macro_action == MacroAction::Chase => chase_target(world, i),
                None => support_target(world, i),
            };
            (target.map_or(me.subgoal, |j| world.robots[j].p), None)
        }
    }
}
