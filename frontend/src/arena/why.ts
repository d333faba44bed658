// The Why panel's logic: a blue agent's latest decision at or before the frame shown
// (its Q per action and attention), and the action names to label the bars with.

import type { Decision, Frame } from "../api";

/** The macro-actions in index order (`MacroAction::ALL`). */
export const MACRO_ACTIONS = ["search", "escape", "support", "chase"];

/** The last decision `agent` took at a frame at or before `pos`, with that frame's index. */
export function lastDecision(frames: Frame[], pos: number, agent: number): { frame: number; decision: Decision } | null {
  for (let k = Math.min(frames.length - 1, Math.floor(pos + 1e-9)); k >= 0; k--) {
    const d = frames[k].decisions?.find((x) => x.agent === agent);
    if (d) return { frame: k, decision: d };
  }
  return null;
}

/**
 * Names of a decision's actions: the macro-actions; with targeted macro-actions
 * (`macro_actions.targeted`, the four then one per observation row: self, allies by
 * index, enemies by index) "support B<j>" or "chase R<j>" for agent `agent` of `n`
 * per team; otherwise command indices under primitive timing.
 */
export function actionNames(count: number, actions: string[] = MACRO_ACTIONS, agent?: number, n?: number): string[] {
  if (count === actions.length) return actions;
  if (agent !== undefined && n !== undefined && count === actions.length + 2 * n) {
    const allies = Array.from({ length: n }, (_, j) => j).filter((j) => j !== agent);
    const rows = [
      "self",
      ...allies.map((j) => `support B${j}`),
      ...Array.from({ length: n }, (_, j) => `chase R${j}`),
    ];
    return [...actions, ...rows];
  }
  return Array.from({ length: count }, (_, i) => `a${i}`);
}

/** Bar lengths 0..1 for Q-values: the span from the lowest to the highest available one. */
export function qBars(q: number[], avail: boolean[]): number[] {
  const ok = q.filter((_, i) => avail[i] !== false);
  if (ok.length === 0) return q.map(() => 0);
  const lo = Math.min(...ok);
  const hi = Math.max(...ok);
  return q.map((v, i) => (avail[i] === false ? 0 : hi > lo ? 0.1 + (0.9 * (v - lo)) / (hi - lo) : 1));
}
