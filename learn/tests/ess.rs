//! ESS on a scripted episode: the decision points, summed rewards, elapsed steps and
//! held observations are exactly as the scheme says.

use swarm_learn::ess::Collector;
use swarm_sim::Observation;

fn obs(n: usize, len: usize, tag: f32, avail: [bool; 4]) -> Observation {
    Observation {
        obs: (0..n * len)
            .map(|k| tag + (k / len) as f32 * 0.01)
            .collect(),
        state: vec![tag; 10],
        avail: vec![avail; n],
        must_decide: vec![false; n],
    }
}

#[test]
fn decision_points_hold_observations_and_sum_rewards() {
    let (n, len, d) = (3, 4, 2);
    let mut c = Collector::new(n, len, d);
    let alive = vec![true; n];
    // Step 0: everyone decides.
    c.decision_point(
        &obs(n, len, 1.0, [true, false, false, false]),
        &[Some(0), Some(0), Some(0)],
        &alive,
        &[0.0; 6],
    );
    for r in [1.0, 2.0, 3.0] {
        c.step(r);
    }
    // Step 3: only agent 1 decides (chase).
    c.decision_point(
        &obs(n, len, 2.0, [false, true, false, true]),
        &[None, Some(3), None],
        &alive,
        &[0.5; 6],
    );
    for r in [10.0, -4.0] {
        c.step(r);
    }
    // Step 5: agents 0 and 2 decide.
    c.decision_point(
        &obs(n, len, 3.0, [false, true, true, true]),
        &[Some(1), None, Some(2)],
        &alive,
        &[0.7; 6],
    );
    c.step(0.5);
    let ep = c.finish();
    assert_eq!(ep.points.len(), 3);
    let (p0, p1, p2) = (&ep.points[0], &ep.points[1], &ep.points[2]);
    assert_eq!((p0.reward, p0.tau, p0.terminal), (6.0, 3, false));
    assert_eq!((p1.reward, p1.tau, p1.terminal), (6.0, 2, false));
    assert_eq!((p2.reward, p2.tau, p2.terminal), (0.5, 1, true));
    assert_eq!(p1.decided, vec![false, true, false]);
    assert_eq!(p1.actions, vec![0, 3, 0], "held actions for agents 0 and 2");
    // Held observations: agents 0 and 2 keep their step-0 rows at point 1.
    assert_eq!(&p1.obs[0..len], &p0.obs[0..len]);
    assert_eq!(
        &p1.obs[len..2 * len],
        &obs(n, len, 2.0, [true; 4]).obs[len..2 * len]
    );
    assert_eq!(&p1.obs[2 * len..], &p0.obs[2 * len..]);
    assert_eq!(p1.avail[0], [true, false, false, false], "held avail");
    assert_eq!(p1.avail[1], [false, true, false, true]);
    // At point 2, agent 1 holds its point-1 row, the others are fresh.
    assert_eq!(&p2.obs[len..2 * len], &p1.obs[len..2 * len]);
    assert_eq!(p2.actions, vec![1, 3, 2]);
    assert_eq!(
        p2.state,
        vec![3.0; 10],
        "the global state is always current"
    );
    assert_eq!(p2.h_in, vec![0.7; 6]);
}
