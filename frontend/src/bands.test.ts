// Unit tests of the compare view's band statistics: mean, sample std, the t quantile
// and CI, and the alignment of bucketed runs of different lengths and widths.

import { describe, expect, it } from "vitest";
import { align, bandOf, bands, commonWidth, mean, rebucket, sampleStd, t975, toCsv, type RunBuckets } from "./bands";

const run = (width: number, means: number[], done: number): RunBuckets => ({ width, episode: means.map((_, i) => i * width), mean: means, done });

describe("bands", () => {
  it("takes the mean and the sample std (n - 1)", () => {
    expect(mean([])).toBeNull();
    expect(mean([1, 2, 3, 6])).toBe(3);
    expect(sampleStd([5])).toBeNull();
    // Deviations -2, -1, 0, 3: squares 14 over 3.
    expect(sampleStd([1, 2, 3, 6])).toBeCloseTo(Math.sqrt(14 / 3), 12);
  });

  it("knows Student's t quantile", () => {
    expect(t975(1)).toBeCloseTo(12.706, 3);
    expect(t975(2)).toBeCloseTo(4.303, 3);
    expect(t975(10)).toBeCloseTo(2.228, 3);
    expect(t975(30)).toBeCloseTo(2.042, 3);
    expect(t975(40)).toBeCloseTo(2.021, 3);
    expect(t975(100)).toBeCloseTo(1.984, 3);
    expect(t975(1e9)).toBeCloseTo(1.96, 3);
    expect(t975(0)).toBeNaN();
  });

  it("gives a std band and a t-based 95 % CI", () => {
    const v = [1, 2, 3];
    const s = bandOf(v, "std");
    expect(s).toEqual({ n: 3, mean: 2, lo: 1, hi: 3 });
    const c = bandOf(v, "ci");
    const half = (4.3027 * 1) / Math.sqrt(3);
    expect(c.lo).toBeCloseTo(2 - half, 10);
    expect(c.hi).toBeCloseTo(2 + half, 10);
    expect(bandOf([4], "ci")).toEqual({ n: 1, mean: 4, lo: null, hi: null });
    expect(bandOf([], "std").n).toBe(0);
  });

  it("rebuckets a run to a wider grid, weighting the partial last bucket", () => {
    // Width 1: episodes 0..4 with values 1..5, into width 2: [1.5, 3.5, 5].
    expect(rebucket(run(1, [1, 2, 3, 4, 5], 5), 2)).toEqual([1.5, 3.5, 5]);
    // Width 2, 5 episodes done: the last bucket holds one episode.
    // Into width 4: (2*a + 2*b)/4 and then the single-episode bucket.
    expect(rebucket(run(2, [1, 3, 10], 5), 4)).toEqual([2, 10]);
    // The last bucket (1 episode) weighs half of a full one in a wider bin.
    expect(rebucket(run(2, [1, 3, 10], 5), 6)).toEqual([(2 * 1 + 2 * 3 + 1 * 10) / 5]);
  });

  it("picks a common width that is a multiple of every run's", () => {
    expect(commonWidth([run(1, [0], 10), run(1, [0], 4)], 100)).toBe(1);
    expect(commonWidth([run(1, [0], 1000), run(3, [0], 30)], 100)).toBe(12);
    expect(commonWidth([run(2, [0], 10)], 100)).toBe(2);
  });

  it("aligns runs of different lengths: the shorter one leaves the later buckets", () => {
    const a = align([run(1, [0, 2, 4, 6], 4), run(1, [2, 4], 2), run(1, [4, 6, 8], 3)], 100);
    expect(a.width).toBe(1);
    expect(a.episode).toEqual([0, 1, 2, 3]);
    expect(a.values[1]).toEqual([2, 4, null, null]);
    const b = bands(a, "std");
    expect(b.map((p) => p.n)).toEqual([3, 3, 2, 1]);
    expect(b[0].mean).toBe(2);
    expect(b[0].lo).toBeCloseTo(0, 12);
    expect(b[0].hi).toBeCloseTo(4, 12);
    expect(b[3]).toEqual({ n: 1, mean: 6, lo: null, hi: null });
  });

  it("puts methods of different lengths on one shared grid", () => {
    const long = run(1, Array.from({ length: 1000 }, (_, i) => i), 1000);
    const short = run(1, [1, 1, 1, 1], 4);
    const w = commonWidth([long, short], 100);
    expect(w).toBe(10);
    const a = align([short], 100, 0, w);
    expect(a.width).toBe(10);
    expect(a.episode).toEqual([0]);
    expect(a.values[0]).toEqual([1]);
    expect(align([long], 100, 0, w).values[0][1]).toBe(14.5);
  });

  it("smooths each run by an EMA before the statistics", () => {
    const a = align([run(1, [0, 10], 2)], 100, 0.5);
    expect(a.values[0][0]).toBe(0);
    expect(a.values[0][1]).toBeCloseTo(10 / 1.5, 10);
  });

  it("writes the plotted rows as CSV", () => {
    const a = align([run(1, [1, 3], 2), run(1, [3], 1)], 100);
    const csv = toCsv([{ method: "ours", scenario: "v4", metric: "return", kind: "std", width: a.width, episode: a.episode, band: bands(a, "std") }]);
    const lines = csv.trim().split("\n");
    expect(lines[0]).toBe("method,scenario,metric,band,bucket_width,episode,n,mean,lo,hi");
    expect(lines.slice(1)).toEqual([`ours,v4,return,std,1,0,2,2,${2 - Math.SQRT2},${2 + Math.SQRT2}`.replace(/(\d\.\d{9})\d+/g, (m) => String(Number(Number(m).toPrecision(10)))), "ours,v4,return,std,1,1,1,3,,"]);
  });
});
