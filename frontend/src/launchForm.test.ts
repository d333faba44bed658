// Unit tests of the launch forms' logic.

import { describe, expect, it } from "vitest";
import { budgetHint, fieldTarget, gridCells, intValue, parseOverrides } from "./launchForm";

describe("launch form", () => {
  it("keeps the line of each override, skipping blanks and comments", () => {
    const p = parseOverrides("train.lr=0.001\n\n  # a note\n train.batch=4 \n");
    expect(p.values).toEqual(["train.lr=0.001", "train.batch=4"]);
    expect(p.lines).toEqual([0, 3]);
  });

  it("maps error fields to controls and entries", () => {
    expect(fieldTarget("episodes")).toEqual({ control: "episodes", index: null });
    expect(fieldTarget("overrides[2]")).toEqual({ control: "overrides", index: 2 });
    expect(fieldTarget("methods[1]")).toEqual({ control: "methods", index: 1 });
    expect(fieldTarget("budget.seconds")).toEqual({ control: "budget.seconds", index: null });
    expect(fieldTarget(null)).toBeNull();
  });

  it("counts the cells of a grid", () => {
    expect(gridCells(3, 2, 5)).toBe(30);
    expect(gridCells(0, 2, 5)).toBe(0);
  });

  it("reads integers only", () => {
    expect(intValue(" 20 ")).toBe(20);
    expect(intValue("2.5")).toBeNull();
    expect(intValue("-1")).toBeNull();
    expect(intValue("")).toBeNull();
  });

  it("describes a budget by what its file sets", () => {
    const long = { name: "long", description: "the longer recipe", sets: { "train.episodes": 600, "train.fixed_layout": false }, episodes: 600 };
    expect(budgetHint(long)).toBe("the longer recipe; train.episodes=600, train.fixed_layout=false (600 episodes unless given)");
    expect(budgetHint({ name: "paper", description: "learning.md's", sets: {}, episodes: 90 })).toBe("learning.md's; the defaults (90 episodes unless given)");
    expect(budgetHint(undefined)).toBe("");
  });
});
