// Band statistics of the compare view: runs' bucketed curves (GET /runs/{id}/metrics
// ?downsample=bucket) put on one grid of episode buckets, and per bucket the mean across
// seeds with a band of one sample std or a t-based 95 % confidence interval
// (mean ± t(0.975, n-1) · s / √n; no bootstrap). Pure functions, unit-tested.

import { ema } from "./curve";

/** One run's bucketed series as the server sends it. */
export interface RunBuckets {
  /** Bucket width in episodes (the answer's `bucket`). */
  width: number;
  /** First episode of each bucket (multiples of `width`). */
  episode: number[];
  /** Mean of the series in each bucket. */
  mean: number[];
  /** Episodes the run has done: the last bucket may be partial. */
  done: number;
}

export function mean(v: number[]): number | null {
  return v.length ? v.reduce((a, b) => a + b, 0) / v.length : null;
}

/** Sample standard deviation (n - 1); null below two values. */
export function sampleStd(v: number[]): number | null {
  if (v.length < 2) return null;
  const m = mean(v)!;
  return Math.sqrt(v.reduce((a, b) => a + (b - m) ** 2, 0) / (v.length - 1));
}

// t(0.975, df) for df 1..30; above, the Cornish-Fisher expansion (error < 1e-4).
const T975 = [
  12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.306, 2.2622, 2.2281, 2.201, 2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.093, 2.086,
  2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423,
];

/** The 97.5 % quantile of Student's t with `df` degrees of freedom (two-sided 95 %). */
export function t975(df: number): number {
  if (!(df >= 1)) return NaN;
  const d = Math.floor(df);
  if (d <= 30) return T975[d - 1];
  const z = 1.959963985;
  const g1 = (z ** 3 + z) / 4;
  const g2 = (5 * z ** 5 + 16 * z ** 3 + 3 * z) / 96;
  const g3 = (3 * z ** 7 + 19 * z ** 5 + 17 * z ** 3 - 15 * z) / 384;
  return z + g1 / d + g2 / d ** 2 + g3 / d ** 3;
}

export type BandKind = "std" | "ci";

export interface BandPoint {
  n: number;
  mean: number | null;
  lo: number | null;
  hi: number | null;
}

/** Mean and band of the values across runs at one bucket; no band below two values. */
export function bandOf(values: number[], kind: BandKind): BandPoint {
  const v = values.filter((x) => Number.isFinite(x));
  const m = mean(v);
  const s = sampleStd(v);
  if (m === null) return { n: 0, mean: null, lo: null, hi: null };
  if (s === null) return { n: v.length, mean: m, lo: null, hi: null };
  const half = kind === "std" ? s : (t975(v.length - 1) * s) / Math.sqrt(v.length);
  return { n: v.length, mean: m, lo: m - half, hi: m + half };
}

/**
 * A run's curve on buckets of `width` episodes (a multiple of its own width): each
 * target bucket is the episode-weighted mean of the run's buckets that start in it
 * (a bucket counts its `width` episodes, the last only those done). Index i is the
 * bucket starting at episode i * width.
 */
export function rebucket(run: RunBuckets, width: number): (number | null)[] {
  const bins = run.episode.length ? Math.floor(run.episode[run.episode.length - 1] / width) + 1 : 0;
  const sum = new Array<number>(bins).fill(0);
  const cnt = new Array<number>(bins).fill(0);
  run.episode.forEach((e, i) => {
    const k = Math.floor(e / width);
    const w = Math.max(1, Math.min(run.width, run.done - e));
    if (!Number.isFinite(run.mean[i])) return;
    sum[k] += run.mean[i] * w;
    cnt[k] += w;
  });
  return sum.map((s, k) => (cnt[k] > 0 ? s / cnt[k] : null));
}

/** The common bucket width: at least every run's own, aiming at `points` buckets over the longest run. */
export function commonWidth(runs: RunBuckets[], points: number): number {
  const longest = Math.max(1, ...runs.map((r) => r.done));
  const own = Math.max(1, ...runs.map((r) => r.width));
  const want = Math.max(own, Math.ceil(longest / Math.max(1, points)));
  // A multiple of the widest run's width, so its buckets are not split.
  return Math.ceil(want / own) * own;
}

export interface Aligned {
  width: number;
  /** First episode of each common bucket. */
  episode: number[];
  /** values[run][bucket]; null where the run has no episode (a shorter run ends early). */
  values: (number | null)[][];
}

/**
 * Runs of different lengths on one grid of buckets, each smoothed by an EMA (weight
 * `alpha` on the past) over its own buckets. `width` fixes the grid (a panel's methods
 * share one, from `commonWidth` over all their runs); else it is these runs' own.
 */
export function align(runs: RunBuckets[], points: number, alpha = 0, width = commonWidth(runs, points)): Aligned {
  const per = runs.map((r) => rebucket(r, width));
  const len = Math.max(0, ...per.map((p) => p.length));
  const values = per.map((p) => {
    const out: (number | null)[] = new Array(len).fill(null);
    const idx: number[] = [];
    const vals: number[] = [];
    p.forEach((v, i) => {
      if (v !== null) {
        idx.push(i);
        vals.push(v);
      }
    });
    const s = alpha > 0 ? ema(vals, alpha) : vals;
    idx.forEach((i, j) => (out[i] = s[j]));
    return out;
  });
  return { width, episode: Array.from({ length: len }, (_, i) => i * width), values };
}

/** Per bucket of an alignment: the mean across runs and its band. */
export function bands(a: Aligned, kind: BandKind): BandPoint[] {
  return a.episode.map((_, i) => bandOf(a.values.map((v) => v[i]).filter((x): x is number => x !== null), kind));
}

/** CSV text of plotted curves: one row per method, scale and bucket. */
export function toCsv(
  rows: { method: string; scenario: string; metric: string; kind: BandKind; width: number; episode: number[]; band: BandPoint[] }[],
): string {
  const f = (x: number | null) => (x === null ? "" : String(Number(x.toPrecision(10))));
  const out = ["method,scenario,metric,band,bucket_width,episode,n,mean,lo,hi"];
  for (const r of rows) {
    r.episode.forEach((e, i) => {
      const b = r.band[i];
      if (b.n === 0) return;
      out.push([r.method, r.scenario, r.metric, r.kind, r.width, e, b.n, f(b.mean), f(b.lo), f(b.hi)].join(","));
    });
  }
  return out.join("\n") + "\n";
}
