// Unit tests of the arena's logic: interpolation, playback clocks, the event log.

import { describe as group, expect, it } from "vitest";
import type { Frame, RobotFrame } from "../api";
import { advanceLive, framesIn, ReplayClock } from "./clock";
import { describe, eventAt, extractEvents, recentShots } from "./events";
import { interpolateRobots, lerpAngle, robotsAt, wrapAngle } from "./interp";

function robot(x: number, y: number, extra: Partial<RobotFrame> = {}): RobotFrame {
  return { x, y, heading: 0, vitality: 6, alive: true, reload: 0, macro_action: "search", subgoal: [0, 0], ...extra };
}

function frame(step: number, robots: RobotFrame[], extra: Partial<Frame> = {}): Frame {
  return { step, robots, launches: [], hits: [], ...extra };
}

group("interpolation", () => {
  it("wraps angles to (-pi, pi]", () => {
    expect(wrapAngle(3 * Math.PI)).toBeCloseTo(Math.PI);
    expect(wrapAngle(-Math.PI)).toBeCloseTo(Math.PI);
    expect(wrapAngle(0.5)).toBeCloseTo(0.5);
    expect(wrapAngle(-7)).toBeCloseTo(-7 + 2 * Math.PI);
  });

  it("turns headings the shorter way across pi", () => {
    const a = Math.PI - 0.1;
    const b = -Math.PI + 0.1;
    // Halfway is pi, not 0.
    expect(Math.abs(lerpAngle(a, b, 0.5))).toBeCloseTo(Math.PI);
    expect(lerpAngle(0.2, 0.6, 0.25)).toBeCloseTo(0.3);
  });

  it("moves positions linearly and takes discrete state from the nearer frame", () => {
    const a = frame(0, [robot(0, 0, { vitality: 6, macro_action: "search" })]);
    const b = frame(1, [robot(2, -4, { vitality: 5, macro_action: "chase" })]);
    const q = interpolateRobots(a, b, 0.25)[0];
    expect(q.x).toBeCloseTo(0.5);
    expect(q.y).toBeCloseTo(-1);
    expect(q.vitality).toBe(6);
    expect(q.macro_action).toBe("search");
    const r = interpolateRobots(a, b, 0.75)[0];
    expect(r.vitality).toBe(5);
    expect(r.macro_action).toBe("chase");
  });

  it("keeps a dead robot where it was", () => {
    const a = frame(0, [robot(1, 1, { alive: false })]);
    const b = frame(1, [robot(9, 9, { alive: false })]);
    expect(interpolateRobots(a, b, 0.5)[0].x).toBe(1);
  });

  it("reads fractional positions of an episode, clamped to its ends", () => {
    const fs = [frame(0, [robot(0, 0)]), frame(1, [robot(1, 0)]), frame(2, [robot(3, 0)])];
    expect(robotsAt(fs, 1.5)[0].x).toBeCloseTo(2);
    expect(robotsAt(fs, -3)[0].x).toBe(0);
    expect(robotsAt(fs, 99)[0].x).toBe(3);
    expect(robotsAt([], 0)).toEqual([]);
  });
});

group("clocks", () => {
  it("counts frames by speed and dt", () => {
    expect(framesIn(1000, 1, 0.1)).toBeCloseTo(10);
    expect(framesIn(500, 4, 0.1)).toBeCloseTo(20);
  });

  it("plays a replay to its end and stops there", () => {
    const c = new ReplayClock(11, 0.1);
    c.play();
    c.tick(500);
    expect(c.pos).toBeCloseTo(5);
    c.speed = 2;
    c.tick(1000);
    expect(c.pos).toBe(10);
    expect(c.playing).toBe(false);
    c.play();
    expect(c.pos).toBe(0);
  });

  it("steps to whole frames and seeks within the episode", () => {
    const c = new ReplayClock(5, 0.1);
    c.seek(2.4);
    c.step(1);
    expect(c.pos).toBe(3);
    c.seek(2.4);
    c.step(-1);
    expect(c.pos).toBe(2);
    c.step(-1);
    c.step(-1);
    c.step(-1);
    expect(c.pos).toBe(0);
    c.seek(40);
    expect(c.frame).toBe(4);
  });

  it("keeps the live clock behind the newest frame, catching up when far behind", () => {
    // Moves at sim rate, never past the newest frame.
    expect(advanceLive(3, 50, 1, 0.1, 5)).toBeCloseTo(3.5);
    expect(advanceLive(4.9, 100, 1, 0.1, 5)).toBe(5);
    // Ten frames behind: jumps to one frame before the newest.
    expect(advanceLive(0, 16, 1, 0.1, 10)).toBe(9);
    expect(advanceLive(2, 16, 1, 0.1, -1)).toBe(0);
  });
});

group("event log", () => {
  const n = 1;
  const frames = [
    frame(0, [robot(0, 0), robot(5, 0, { macro_action: "chase" })]),
    frame(1, [robot(0, 0, { macro_action: "chase" }), robot(5, 0, { macro_action: "chase" })], { launches: [[0, 1]] }),
    frame(2, [robot(0, 0, { macro_action: "chase" }), robot(5, 0, { vitality: 0, alive: false })], { hits: [[0, 1]] }),
    // A dead robot's macro-action changing is no switch.
    frame(3, [robot(0, 0, { macro_action: "chase" }), robot(5, 0, { alive: false, macro_action: "search" })]),
  ];
  const events = extractEvents(frames);

  it("finds switches, launches, hits and kills at their frames", () => {
    expect(events.map((e) => [e.kind, e.frame, e.robot, e.other])).toEqual([
      ["switch", 1, 0, null],
      ["launch", 1, 0, 1],
      ["hit", 2, 0, 1],
      ["kill", 2, 1, 0],
    ]);
    expect(events.map((e) => describe(e, n))).toEqual([
      "B0 search -> chase",
      "B0 launches at R0",
      "B0 hits R0",
      "R0 killed by B0",
    ]);
  });

  it("finds the event shown at a frame", () => {
    expect(eventAt(events, 0)).toBe(-1);
    expect(eventAt(events, 1)).toBe(1);
    expect(eventAt(events, 2.5)).toBe(3);
    expect(eventAt(events, 99)).toBe(3);
  });

  it("fades launches and hits over a few frames", () => {
    const at1 = recentShots(frames, 1);
    expect(at1).toEqual([{ kind: "launch", from: 0, to: 1, fade: 1 }]);
    const later = recentShots(frames, 2.5, 3);
    expect(later.map((s) => s.kind)).toEqual(["hit", "launch"]);
    expect(later[1].fade).toBeCloseTo(0.5);
    expect(recentShots(frames, 9, 3)).toEqual([]);
  });
});
