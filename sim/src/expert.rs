//! The red expert system: a rule-based controller that re-plans every step with the
//! same low level as blue. Written for any team, so that expert-vs-expert battles
//! (the symmetry calibration) run the same code on both sides.

use crate::macro_action::{clamp_inside, escape_subgoal, MacroAction};
use crate::state::{Team, World};
use nalgebra::Point2;

/// Centres of the groups of `team`'s live robots, extrapolated `extrapolate_s` ahead at
/// constant velocity and grouped by single linkage at `group_distance`.
pub fn group_centres(world: &World, team: Team) -> Vec<Point2<f32>> {
    let cfg = &world.cfg().expert;
    let pts: Vec<Point2<f32>> = world
        .team_range(team)
        .filter(|&j| world.robots[j].alive)
        .map(|j| {
            let r = &world.robots[j];
            r.p + r.v * cfg.extrapolate_s
        })
        .collect();
    // Union-find over the points; pairs within the linkage distance are joined.
    let mut parent: Vec<usize> = (0..pts.len()).collect();
    fn find(parent: &mut [usize], mut a: usize) -> usize {
        while parent[a] != a {
            parent[a] = parent[parent[a]];
            a = parent[a];
        }
        a
    }
    let link2 = cfg.group_distance * cfg.group_distance;
    for a in 0..pts.len() {
        for b in (a + 1)..pts.len() {
            if (pts[a] - pts[b]).norm_squared() <= link2 {
                let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                if ra != rb {
                    parent[ra.max(rb)] = ra.min(rb);
                }
            }
        }
    }
    let mut sums: Vec<(nalgebra::Vector2<f32>, f32)> =
        vec![(nalgebra::Vector2::zeros(), 0.0); pts.len()];
    for (a, p) in pts.iter().enumerate() {
        let root = find(&mut parent, a);
        sums[root].0 += p.coords;
        sums[root].1 += 1.0;
    }
    sums.into_iter()
        .filter(|(_, n)| *n > 0.0)
        .map(|(s, n)| Point2::from(s / n))
        .collect()
}

/// The expert's decision for robot i: its mode (shown as a macro-action) and subgoal.
/// `groups` are the opponents' group centres of this step.
pub fn decide(world: &World, i: usize, groups: &[Point2<f32>]) -> (MacroAction, Point2<f32>) {
    let me = &world.robots[i];
    let weight = world.cfg().expert.target_vitality_weight;
    let score = |j: usize| world.dist(i, j) + weight * world.robots[j].vitality as f32;
    let nearest_enemy = world
        .seen_enemies(i)
        .min_by(|&a, &b| score(a).total_cmp(&score(b)));
    // 1. Reloading: escape from the seen opponents when at least `min_seen` of them are
    //    within the escape range; keep the last subgoal when none is seen.
    if me.reload > 0 {
        let cfg = &world.cfg().expert;
        let close = world
            .seen_enemies(i)
            .filter(|&j| world.dist(i, j) <= cfg.reload_escape_range)
            .count();
        if nearest_enemy.is_none() {
            return (me.macro_action, me.subgoal);
        }
        if close >= cfg.reload_escape_min_seen as usize {
            let q = escape_subgoal(world, i).unwrap_or(me.subgoal);
            return (MacroAction::Escape, q);
        }
    }
    // 2. An opponent is seen (loaded, or reloading with none close): chase the nearest
    //    one if i points at it at least as directly as it points at i, else escape.
    if let Some(c) = nearest_enemy {
        let target = &world.robots[c];
        let to_c = (target.p - me.p)
            .try_normalize(1e-9)
            .unwrap_or(me.forward());
        let cos_i = me.forward().dot(&to_c);
        let cos_c = target.forward().dot(&-to_c);
        if cos_i >= cos_c - world.cfg().expert.cos_margin {
            return (MacroAction::Chase, target.p);
        }
        let q = escape_subgoal(world, i).unwrap_or(me.subgoal);
        return (MacroAction::Escape, q);
    }
    // 3. A seen ally is chasing or escaping: support the nearest one.
    if let Some(a) = world
        .seen_allies(i)
        .filter(|&j| world.robots[j].engaged)
        .min_by(|&a, &b| world.dist(i, a).total_cmp(&world.dist(i, b)))
    {
        return (MacroAction::Support, world.robots[a].p);
    }
    // 4. Search: head for the nearest group of opponents (privileged information).
    let q = groups
        .iter()
        .min_by(|a, b| {
            (**a - me.p)
                .norm_squared()
                .total_cmp(&(**b - me.p).norm_squared())
        })
        .copied()
        .unwrap_or(me.subgoal);
    (MacroAction::Search, clamp_inside(world, q))
}
