//! The collector on scripted episodes: ESS decision points, summed rewards, elapsed
//! steps and held observations are exactly as the scheme says; `per_step` keeps one
//! point per step with current observations; `per_agent` splits the episode into each
//! agent's own transitions, closed by its next decision, its death or the end.

use swarm_learn::config::Experience;
use swarm_learn::ess::{Collector, PointInput};

const N: usize = 3;
const LEN: usize = 4;
const D: usize = 2;
const A: usize = 4;

fn rows(tag: f32) -> Vec<f32> {
    (0..N * LEN)
        .map(|k| tag + (k / LEN) as f32 * 0.01)
        .collect()
}

/// One point: every agent's current rows tagged `tag`, avail `avail` for all.
fn point(
    c: &mut Collector,
    tag: f32,
    avail: [bool; A],
    chosen: &[Option<u16>],
    alive: &[bool],
    h: f32,
) {
    let obs = rows(tag);
    let av: Vec<bool> = (0..N).flat_map(|_| avail).collect();
    let state = vec![tag; 10];
    let advanced: Vec<bool> = if c.every_step() {
        alive.to_vec()
    } else {
        chosen.iter().map(Option::is_some).collect()
    };
    c.point(PointInput {
        obs: &obs,
        avail: &av,
        state: &state,
        chosen,
        advanced: &advanced,
        alive,
        h_in: &[h; N * D],
    });
}

#[test]
fn decision_points_hold_observations_and_sum_rewards() {
    let mut c = Collector::new(N, LEN, D, A, Experience::Ess);
    let alive = [true; N];
    // Step 0: everyone decides.
    point(
        &mut c,
        1.0,
        [true, false, false, false],
        &[Some(0), Some(0), Some(0)],
        &alive,
        0.0,
    );
    for r in [1.0, 2.0, 3.0] {
        c.step(r, &alive);
    }
    // Step 3: only agent 1 decides (chase).
    point(
        &mut c,
        2.0,
        [false, true, false, true],
        &[None, Some(3), None],
        &alive,
        0.5,
    );
    for r in [10.0, -4.0] {
        c.step(r, &alive);
    }
    // Step 5: agents 0 and 2 decide.
    point(
        &mut c,
        3.0,
        [false, true, true, true],
        &[Some(1), None, Some(2)],
        &alive,
        0.7,
    );
    c.step(0.5, &alive);
    let eps = c.finish();
    assert_eq!(eps.len(), 1);
    let ep = &eps[0];
    assert_eq!(ep.points.len(), 3);
    let (p0, p1, p2) = (&ep.points[0], &ep.points[1], &ep.points[2]);
    assert_eq!((p0.reward, p0.tau, p0.terminal), (6.0, 3, false));
    assert_eq!((p1.reward, p1.tau, p1.terminal), (6.0, 2, false));
    assert_eq!((p2.reward, p2.tau, p2.terminal), (0.5, 1, true));
    assert_eq!(p1.decided, vec![false, true, false]);
    assert_eq!(
        p1.advanced, p1.decided,
        "under ESS an agent advances at its decisions"
    );
    assert_eq!(p1.actions, vec![0, 3, 0], "held actions for agents 0 and 2");
    // Held observations: agents 0 and 2 keep their step-0 rows at point 1.
    assert_eq!(&p1.obs[0..LEN], &p0.obs[0..LEN]);
    assert_eq!(&p1.obs[LEN..2 * LEN], &rows(2.0)[LEN..2 * LEN]);
    assert_eq!(&p1.obs[2 * LEN..], &p0.obs[2 * LEN..]);
    assert_eq!(&p1.avail[0..A], &[true, false, false, false], "held avail");
    assert_eq!(&p1.avail[A..2 * A], &[false, true, false, true]);
    // At point 2, agent 1 holds its point-1 row, the others are fresh.
    assert_eq!(&p2.obs[LEN..2 * LEN], &p1.obs[LEN..2 * LEN]);
    assert_eq!(p2.actions, vec![1, 3, 2]);
    assert_eq!(
        p2.state,
        vec![3.0; 10],
        "the global state is always current"
    );
    assert_eq!(p2.h_in, vec![0.7; N * D]);
}

#[test]
fn per_step_keeps_every_step_with_current_observations() {
    let mut c = Collector::new(N, LEN, D, A, Experience::PerStep);
    assert!(c.every_step());
    let alive = [true, true, false];
    point(
        &mut c,
        1.0,
        [true; A],
        &[Some(0), Some(3), None],
        &alive,
        0.0,
    );
    c.step(1.0, &alive);
    point(&mut c, 2.0, [true; A], &[None, None, None], &alive, 0.1);
    c.step(2.0, &alive);
    let ep = &c.finish()[0];
    assert_eq!(ep.points.len(), 2);
    let p1 = &ep.points[1];
    assert_eq!((p1.reward, p1.tau, p1.terminal), (2.0, 1, true));
    assert_eq!(p1.decided, vec![false, false, false]);
    assert_eq!(
        p1.advanced,
        vec![true, true, false],
        "every live agent advances"
    );
    assert_eq!(
        p1.actions,
        vec![0, 3, 0],
        "the current (held) macro-actions"
    );
    assert_eq!(&p1.obs[..2 * LEN], &rows(2.0)[..2 * LEN], "current rows");
}

#[test]
fn per_agent_transitions_end_at_the_agents_own_next_decision_or_death() {
    let mut c = Collector::new(N, LEN, D, A, Experience::PerAgent);
    let all = [true; N];
    point(
        &mut c,
        1.0,
        [true; A],
        &[Some(0), Some(1), Some(2)],
        &all,
        0.0,
    );
    c.step(1.0, &all);
    c.step(2.0, &all);
    // Agent 0 decides again after two steps; agent 2 dies in the next step.
    point(&mut c, 2.0, [true; A], &[Some(3), None, None], &all, 0.3);
    c.step(4.0, &[true, true, false]);
    c.step(8.0, &[true, true, false]);
    let eps = c.finish();
    assert_eq!(eps.len(), 3, "one sequence per agent");
    let own = |i: usize| &eps[i].points;
    // Agent 0: two transitions, rewards of its own spans.
    assert_eq!(own(0).len(), 2);
    assert_eq!(
        (own(0)[0].reward, own(0)[0].tau, own(0)[0].terminal),
        (3.0, 2, false)
    );
    assert_eq!(
        (own(0)[1].reward, own(0)[1].tau, own(0)[1].terminal),
        (12.0, 2, true)
    );
    assert_eq!(own(0)[1].actions, vec![3]);
    assert_eq!(own(0)[1].obs, rows(2.0)[..LEN].to_vec());
    assert_eq!(own(0)[1].h_in, vec![0.3; D]);
    // Agent 1 held its macro-action to the end: one transition over all 4 steps.
    assert_eq!(own(1).len(), 1);
    assert_eq!(
        (own(1)[0].reward, own(1)[0].tau, own(1)[0].terminal),
        (15.0, 4, true)
    );
    // Agent 2 died in step 3: its transition ends there, with that step's reward.
    assert_eq!(
        (own(2)[0].reward, own(2)[0].tau, own(2)[0].terminal),
        (7.0, 3, true)
    );
}
