// The runs table's state (filters and sort) and the `GET /runs` query it maps to;
// kept in the page's URL so a filtered table can be linked.

export interface RunsState {
  status: string;
  method: string;
  scenario: string;
  seed: string;
  batch: string;
  /** A sort key of `GET /runs`. */
  sort: string;
  desc: boolean;
}

/** The table's columns: heading and the server's sort key. */
export const COLUMNS: { title: string; key: string | null; num?: boolean }[] = [
  { title: "id", key: "created_at" },
  { title: "method", key: "method" },
  { title: "scale", key: "scenario" },
  { title: "seed", key: "seed", num: true },
  { title: "status", key: "status" },
  { title: "progress", key: "episodes_done" },
  { title: "win rate", key: "win_rate", num: true },
  { title: "return", key: "return_recent", num: true },
  { title: "training time", key: "train_seconds", num: true },
  { title: "", key: null },
];

export const STATUSES = ["queued", "running", "finished", "stopped", "interrupted", "failed"];

export function defaultState(): RunsState {
  return { status: "", method: "", scenario: "", seed: "", batch: "", sort: "created_at", desc: true };
}

/** Reads the state from a query string (unknown or malformed values are left out). */
export function parseState(search: string): RunsState {
  const q = new URLSearchParams(search);
  const s = defaultState();
  for (const k of ["status", "method", "scenario"] as const) s[k] = q.get(k) ?? "";
  for (const k of ["seed", "batch"] as const) {
    const v = q.get(k) ?? "";
    s[k] = /^[0-9]+$/.test(v) ? v : "";
  }
  const sort = q.get("sort");
  if (sort) {
    const key = sort.replace(/^-/, "");
    if (COLUMNS.some((c) => c.key === key)) {
      s.sort = key;
      s.desc = sort.startsWith("-");
    }
  }
  return s;
}

/** The query of `GET /runs` (and of the page's URL) for a state. */
export function toQuery(s: RunsState, limit = 500): string {
  const q = new URLSearchParams();
  for (const k of ["status", "method", "scenario", "seed", "batch"] as const) if (s[k]) q.set(k, s[k]);
  q.set("sort", `${s.desc ? "-" : ""}${s.sort}`);
  if (limit) q.set("limit", String(limit));
  return q.toString();
}

/** A click on a column heading: the same column flips, another sorts ascending. */
export function toggleSort(s: RunsState, key: string): RunsState {
  return s.sort === key ? { ...s, desc: !s.desc } : { ...s, sort: key, desc: false };
}

/** How the table groups its rows. */
export type GroupBy = "" | "method" | "scenario" | "method,scenario";

export interface Stat {
  n: number;
  mean: number | null;
  /** Sample standard deviation (n - 1); null below two values. */
  std: number | null;
}

/** Mean and sample std of the non-null values. */
export function stat(values: (number | null)[]): Stat {
  const v = values.filter((x): x is number => x !== null && Number.isFinite(x));
  if (v.length === 0) return { n: 0, mean: null, std: null };
  const mean = v.reduce((a, b) => a + b, 0) / v.length;
  const std = v.length > 1 ? Math.sqrt(v.reduce((a, b) => a + (b - mean) ** 2, 0) / (v.length - 1)) : null;
  return { n: v.length, mean, std };
}

export interface Group<R> {
  key: string;
  rows: R[];
  winRate: Stat;
  ret: Stat;
}

/** Rows grouped by method and/or scale (groups in key order, rows in their order), with per-group statistics across seeds. */
export function groupRuns<R extends { method: string; scenario: string; win_rate: number | null; return_recent: number | null }>(rows: R[], by: GroupBy): Group<R>[] {
  if (!by) return [{ key: "", rows, winRate: stat(rows.map((r) => r.win_rate)), ret: stat(rows.map((r) => r.return_recent)) }];
  const keyOf = (r: R) => by.split(",").map((k) => r[k as "method" | "scenario"]).join(" · ");
  const groups = new Map<string, R[]>();
  for (const r of rows) {
    const k = keyOf(r);
    groups.set(k, [...(groups.get(k) ?? []), r]);
  }
  const scaleOrder = (k: string) => k.replace(/v(\d+)/g, (_, d: string) => `v${d.padStart(3, "0")}`);
  return [...groups.entries()]
    .sort(([a], [b]) => scaleOrder(a).localeCompare(scaleOrder(b)))
    .map(([key, rs]) => ({ key, rows: rs, winRate: stat(rs.map((r) => r.win_rate)), ret: stat(rs.map((r) => r.return_recent)) }));
}
