// The launch forms' logic: overrides typed one per line, an API error's `field`
// mapped to the control (and override line) it names, the size of a batch grid, and
// the hint of a training budget.

import type { Budget } from "./api";

/** Overrides from a textarea: one `key=value` per non-blank line; `lines[i]` is the line of `values[i]`. */
export function parseOverrides(text: string): { values: string[]; lines: number[] } {
  const values: string[] = [];
  const lines: number[] = [];
  text.split("\n").forEach((raw, i) => {
    const v = raw.trim();
    if (v && !v.startsWith("#")) {
      values.push(v);
      lines.push(i);
    }
  });
  return { values, lines };
}

/** Where an error's field points: a control's name and, for a list, the entry. */
export function fieldTarget(field: string | null): { control: string; index: number | null } | null {
  if (!field) return null;
  const m = /\[(\d+)\]/.exec(field);
  return { control: field.replace(/\[\d+\]/g, ""), index: m ? Number(m[1]) : null };
}

/** Cells of a grid: methods x scales x seeds. */
export function gridCells(methods: number, scales: number, seeds: number): number {
  return Math.max(0, methods) * Math.max(0, scales) * Math.max(0, Math.floor(seeds));
}

/** A number field's value: an integer, or null when it is not one. */
export function intValue(text: string): number | null {
  const t = text.trim();
  return /^[0-9]+$/.test(t) ? Number(t) : null;
}

/** The hint under a budget select: what it is, what its file sets, and its episodes. */
export function budgetHint(b: Budget | undefined): string {
  if (!b) return "";
  const sets = Object.entries(b.sets).map(([k, v]) => `${k}=${String(v)}`);
  return `${b.description}; ${sets.length ? sets.join(", ") : "the defaults"} (${b.episodes} episodes unless given)`;
}
