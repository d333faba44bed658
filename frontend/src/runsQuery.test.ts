// Unit tests of the runs table's query state and of the client-side routes.

import { describe, expect, it } from "vitest";
import { matchRoute } from "./router";
import { defaultState, groupRuns, parseState, stat, toggleSort, toQuery } from "./runsQuery";
import { duration, pct, progress } from "./format";

describe("runs query", () => {
  it("defaults to newest first", () => {
    expect(toQuery(defaultState())).toBe("sort=-created_at&limit=500");
  });

  it("round-trips filters and sort through the URL", () => {
    const s = { ...defaultState(), status: "running", method: "ours", seed: "3", sort: "win_rate", desc: false };
    const q = toQuery(s, 0);
    expect(q).toBe("status=running&method=ours&seed=3&sort=win_rate");
    expect(parseState(`?${q}`)).toEqual(s);
  });

  it("drops malformed values", () => {
    const s = parseState("?seed=abc&batch=-1&sort=-password");
    expect(s.seed).toBe("");
    expect(s.batch).toBe("");
    expect(s.sort).toBe("created_at");
  });

  it("flips the sort of the same column and sorts another ascending", () => {
    const s = defaultState();
    expect(toggleSort(s, "created_at").desc).toBe(false);
    const t = toggleSort(s, "seed");
    expect([t.sort, t.desc]).toEqual(["seed", false]);
    expect(toggleSort(t, "seed").desc).toBe(true);
  });
});

describe("routes", () => {
  it("matches views and their ids", () => {
    expect(matchRoute("/")).toEqual({ name: "runs", params: {} });
    expect(matchRoute("/runs/12/live")).toEqual({ name: "runLive", params: { id: "12" } });
    expect(matchRoute("/replays/3/")).toEqual({ name: "replay", params: { id: "3" } });
    expect(matchRoute("/battles/7/live")?.name).toBe("battleLive");
    expect(matchRoute("/runs/0")).toBeNull();
    expect(matchRoute("/runs/x")).toBeNull();
    expect(matchRoute("/nowhere")).toBeNull();
  });
});

describe("formatting", () => {
  it("reads durations, percentages and progress", () => {
    expect(duration(12.34)).toBe("12.3 s");
    expect(duration(245)).toBe("4 min 05 s");
    expect(duration(7380)).toBe("2 h 03 min");
    expect(pct(0.356)).toBe("36 %");
    expect(pct(null)).toBe("");
    expect(progress(5, 20)).toBe(0.25);
    expect(progress(3, 0)).toBe(0);
  });
});

describe("groups", () => {
  const run = (method: string, scenario: string, win_rate: number | null, return_recent: number | null) => ({ method, scenario, win_rate, return_recent });
  it("computes mean and sample std of the values present", () => {
    expect(stat([1, 3, null])).toEqual({ n: 2, mean: 2, std: Math.SQRT2 });
    expect(stat([5])).toEqual({ n: 1, mean: 5, std: null });
    expect(stat([null])).toEqual({ n: 0, mean: null, std: null });
  });

  it("groups by method and scale, scales in numeric order", () => {
    const rows = [run("ours", "v12", 0.5, 1), run("ours", "v4", 0.2, 2), run("qmix", "v4", null, null), run("ours", "v4", 0.4, 4)];
    const g = groupRuns(rows, "method,scenario");
    expect(g.map((x) => [x.key, x.rows.length])).toEqual([
      ["ours · v4", 2],
      ["ours · v12", 1],
      ["qmix · v4", 1],
    ]);
    expect(g[0].winRate.mean).toBeCloseTo(0.3);
    expect(g[0].ret.mean).toBe(3);
    expect(groupRuns(rows, "scenario").map((x) => x.key)).toEqual(["v4", "v12"]);
    expect(groupRuns(rows, "")).toHaveLength(1);
  });
});
