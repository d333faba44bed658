// Unit tests of the Why panel's logic.

import { describe, expect, it } from "vitest";
import type { Frame } from "../api";
import { actionNames, lastDecision, qBars } from "./why";

const d = (agent: number, action: number) => ({ agent, action, q: [0, 1, 2, 3], avail: [true, true, true, true], attention: null });
const frames: Frame[] = [
  { step: 0, robots: [], launches: [], hits: [], decisions: [d(0, 1), d(1, 2)] },
  { step: 1, robots: [], launches: [], hits: [] },
  { step: 2, robots: [], launches: [], hits: [], decisions: [d(1, 3)] },
];

describe("why", () => {
  it("finds an agent's latest decision at or before the frame", () => {
    expect(lastDecision(frames, 1.7, 0)?.frame).toBe(0);
    expect(lastDecision(frames, 2, 1)?.decision.action).toBe(3);
    expect(lastDecision(frames, 1.9, 1)?.decision.action).toBe(2);
    expect(lastDecision(frames, 2, 5)).toBeNull();
  });

  it("labels macro-actions, and commands by index", () => {
    expect(actionNames(4)).toEqual(["search", "escape", "support", "chase"]);
    expect(actionNames(15)[14]).toBe("a14");
  });

  it("labels targeted macro-actions by the robot of each row", () => {
    // Agent 1 of 3 per team: rows self, B0, B2, R0, R1, R2.
    expect(actionNames(10, undefined, 1, 3)).toEqual([
      "search", "escape", "support", "chase", "self", "support B0", "support B2", "chase R0", "chase R1", "chase R2",
    ]);
    expect(actionNames(10)[9]).toBe("a9");
  });

  it("scales Q bars over the available actions", () => {
    expect(qBars([1, 3, 100, 2], [true, true, false, true])).toEqual([0.1, 1, 0, 0.55]);
    expect(qBars([2, 2], [true, true])).toEqual([1, 1]);
  });
});
