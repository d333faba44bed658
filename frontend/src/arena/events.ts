// The event log of an episode read from its frames: macro-action switches, launches,
// hits and kills, each at the frame it shows in, so the log can jump the player there.

import type { Frame } from "../api";

export type EventKind = "switch" | "launch" | "hit" | "kill";

export interface ArenaEvent {
  kind: EventKind;
  /** Index of the frame in the episode. */
  frame: number;
  step: number;
  /** The robot that switched, shot or died. */
  robot: number;
  /** Target of a launch or hit; the shooter of the last hit on a killed robot. */
  other: number | null;
  /** Macro-actions of a switch. */
  from?: string;
  to?: string;
}

/** The events of step `i` (from frame `i - 1` to frame `i`). */
export function eventsBetween(prev: Frame | undefined, cur: Frame, i: number): ArenaEvent[] {
  const out: ArenaEvent[] = [];
  if (prev) {
    cur.robots.forEach((r, k) => {
      const p = prev.robots[k];
      if (p && p.alive && r.alive && p.macro_action !== r.macro_action) {
        out.push({ kind: "switch", frame: i, step: cur.step, robot: k, other: null, from: p.macro_action, to: r.macro_action });
      }
    });
  }
  for (const [s, t] of cur.launches) out.push({ kind: "launch", frame: i, step: cur.step, robot: s, other: t });
  for (const [s, t] of cur.hits) out.push({ kind: "hit", frame: i, step: cur.step, robot: s, other: t });
  if (prev) {
    cur.robots.forEach((r, k) => {
      const p = prev.robots[k];
      if (p && p.alive && !r.alive) {
        const by = [...cur.hits].reverse().find(([, t]) => t === k);
        out.push({ kind: "kill", frame: i, step: cur.step, robot: k, other: by ? by[0] : null });
      }
    });
  }
  return out;
}

/** Every event of an episode, in frame order. */
export function extractEvents(frames: Frame[]): ArenaEvent[] {
  return frames.flatMap((f, i) => eventsBetween(frames[i - 1], f, i));
}

/** A robot's name: B0.. for blue (`0..n`), R0.. for red (`n..2n`). */
export function robotName(i: number, n: number): string {
  return i < n ? `B${i}` : `R${i - n}`;
}

/** One line of the log. */
export function describe(e: ArenaEvent, n: number): string {
  const who = robotName(e.robot, n);
  const other = e.other === null ? "" : robotName(e.other, n);
  switch (e.kind) {
    case "switch":
      return `${who} ${e.from} -> ${e.to}`;
    case "launch":
      return `${who} launches at ${other}`;
    case "hit":
      return `${who} hits ${other}`;
    case "kill":
      return e.other === null ? `${who} is out` : `${who} killed by ${other}`;
  }
}

/** The index of the last event at or before `frame` (-1 when none). */
export function eventAt(events: ArenaEvent[], frame: number): number {
  let lo = 0;
  let hi = events.length - 1;
  let found = -1;
  while (lo <= hi) {
    const mid = (lo + hi) >> 1;
    if (events[mid].frame <= frame) {
      found = mid;
      lo = mid + 1;
    } else hi = mid - 1;
  }
  return found;
}

/** A launch or hit shown for a while after its frame, fading. */
export interface Shot {
  kind: "launch" | "hit";
  from: number;
  to: number;
  /** 1 at its frame, 0 when `window` frames have passed. */
  fade: number;
}

/** The launches and hits of the frames in the last `window` frames before `pos`. */
export function recentShots(frames: Frame[], pos: number, window = 3): Shot[] {
  const out: Shot[] = [];
  const last = Math.min(frames.length - 1, Math.floor(pos + 1e-9));
  for (let k = last; k >= 0 && pos - k < window; k--) {
    const fade = 1 - (pos - k) / window;
    for (const [s, t] of frames[k].launches) out.push({ kind: "launch", from: s, to: t, fade });
    for (const [s, t] of frames[k].hits) out.push({ kind: "hit", from: s, to: t, fade });
  }
  return out;
}
