// Unit tests of the learning curve's smoothing and columns.

import { describe, expect, it } from "vitest";
import { appendPoints, curveColumns, ema } from "./curve";

describe("curve", () => {
  it("smooths with a debiased EMA", () => {
    expect(ema([4, 4, 4], 0.9)).toEqual([4, 4, 4].map(() => expect.closeTo(4, 10)));
    const s = ema([0, 10], 0.5);
    expect(s[0]).toBe(0);
    // (0.5*0.5*0 + 0.5*10) / (0.5*0.5 + 0.5) = 5 / 0.75
    expect(s[1]).toBeCloseTo(10 / 1.5);
    expect(ema([1, 2, 3], 0)).toEqual([1, 2, 3]);
  });

  it("puts returns and evaluations on one axis of episodes", () => {
    const [x, r, s, w] = curveColumns(
      [
        { episode: 1, value: 2 },
        { episode: 0, value: 1 },
      ],
      [{ episode: 2, value: 0.5 }],
      0,
    );
    expect(x).toEqual([0, 1, 2]);
    expect(r).toEqual([1, 2, null]);
    expect(s).toEqual([1, 2, null]);
    expect(w).toEqual([null, null, 0.5]);
  });

  it("appends new rows and replaces re-sent ones", () => {
    const a = [{ episode: 0, value: 1 }];
    expect(appendPoints(a, [{ episode: 1, value: 2 }]).map((p) => p.episode)).toEqual([0, 1]);
    expect(appendPoints(a, [{ episode: 0, value: 9 }])).toEqual([{ episode: 0, value: 9 }]);
  });
});
