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
