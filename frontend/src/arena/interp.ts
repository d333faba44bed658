// Interpolation between two sim frames, so the arena moves smoothly at 60 fps while
// the sim steps at 1/dt (10 Hz): positions linearly, headings along the shorter arc,
// and the discrete state (vitality, alive, macro-action, subgoal) from the nearer frame.

import type { Frame, RobotFrame } from "../api";

/** Wraps an angle to (-pi, pi]. */
export function wrapAngle(a: number): number {
  const t = 2 * Math.PI;
  let w = ((a + Math.PI) % t + t) % t - Math.PI;
  if (w <= -Math.PI) w += t;
  return w;
}

/** The heading a fraction `f` of the way from `a` to `b`, turning the shorter way. */
export function lerpAngle(a: number, b: number, f: number): number {
  return wrapAngle(a + wrapAngle(b - a) * f);
}

/** The robots `f` (0..1) of the way from frame `a` to frame `b`. */
export function interpolateRobots(a: Frame, b: Frame, f: number): RobotFrame[] {
  const t = Math.min(1, Math.max(0, f));
  return a.robots.map((ra, i) => {
    const rb = b.robots[i] ?? ra;
    const near = t < 0.5 ? ra : rb;
    // A robot that died in this step stays where it fell.
    const moving = ra.alive;
    return {
      x: moving ? ra.x + (rb.x - ra.x) * t : ra.x,
      y: moving ? ra.y + (rb.y - ra.y) * t : ra.y,
      heading: moving ? lerpAngle(ra.heading, rb.heading, t) : ra.heading,
      vitality: near.vitality,
      alive: near.alive,
      reload: near.reload,
      macro_action: near.macro_action,
      subgoal: near.subgoal,
    };
  });
}

/** The robots at fractional frame position `pos` of `frames` (clamped to its ends). */
export function robotsAt(frames: Frame[], pos: number): RobotFrame[] {
  if (frames.length === 0) return [];
  const p = Math.min(frames.length - 1, Math.max(0, pos));
  const i = Math.floor(p);
  if (i >= frames.length - 1) return frames[frames.length - 1].robots;
  return interpolateRobots(frames[i], frames[i + 1], p - i);
}
