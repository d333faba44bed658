// The learning curve's data: per-episode returns with an exponential moving average
// (debiased, as TensorBoard's smoothing) and the evaluation win rates, on one x axis
// of episodes, in the columnar form uPlot draws.

export interface Point {
  episode: number;
  value: number;
}

/** EMA with weight `alpha` on the past (0: none), debiased so the start is not pulled to 0. */
export function ema(values: number[], alpha: number): number[] {
  let m = 0;
  let w = 0;
  return values.map((v) => {
    m = alpha * m + (1 - alpha) * v;
    w = alpha * w + (1 - alpha);
    return w > 0 ? m / w : v;
  });
}

/** Columns `[episode, return, smoothed return, eval win rate]` over the union of episodes. */
export function curveColumns(returns: Point[], evals: Point[], alpha: number): [number[], (number | null)[], (number | null)[], (number | null)[]] {
  const sorted = [...returns].sort((a, b) => a.episode - b.episode);
  const smooth = ema(
    sorted.map((p) => p.value),
    alpha,
  );
  const byEp = new Map<number, { r: number | null; s: number | null; w: number | null }>();
  sorted.forEach((p, i) => byEp.set(p.episode, { r: p.value, s: smooth[i], w: null }));
  for (const e of evals) {
    const cur = byEp.get(e.episode) ?? { r: null, s: null, w: null };
    cur.w = e.value;
    byEp.set(e.episode, cur);
  }
  const xs = [...byEp.keys()].sort((a, b) => a - b);
  return [xs, xs.map((x) => byEp.get(x)!.r), xs.map((x) => byEp.get(x)!.s), xs.map((x) => byEp.get(x)!.w)];
}

/** Appends rows to a curve, keeping one point per episode (a re-sent row replaces). */
export function appendPoints(points: Point[], rows: Point[]): Point[] {
  const last = points.length ? points[points.length - 1].episode : -Infinity;
  const fresh = rows.filter((r) => r.episode > last);
  const older = rows.filter((r) => r.episode <= last);
  if (older.length === 0) return points.concat(fresh);
  const map = new Map(points.map((p) => [p.episode, p]));
  for (const r of rows) map.set(r.episode, r);
  return [...map.values()].sort((a, b) => a.episode - b.episode);
}
