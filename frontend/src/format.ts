// How numbers read in the tables: percentages, returns, durations, progress.

export function pct(x: number | null | undefined): string {
  return x === null || x === undefined ? "" : `${(100 * x).toFixed(0)} %`;
}

export function num(x: number | null | undefined, digits = 1): string {
  return x === null || x === undefined || !Number.isFinite(x) ? "" : x.toFixed(digits);
}

/** Seconds as `12.3 s`, `4 min 05 s`, `2 h 03 min`. */
export function duration(s: number | null | undefined): string {
  if (s === null || s === undefined || !Number.isFinite(s)) return "";
  if (s < 60) return `${s.toFixed(1)} s`;
  const m = Math.floor(s / 60);
  if (m < 60) return `${m} min ${String(Math.floor(s % 60)).padStart(2, "0")} s`;
  return `${Math.floor(m / 60)} h ${String(m % 60).padStart(2, "0")} min`;
}

/** Episodes done of all, as a fraction 0..1. */
export function progress(done: number, total: number): number {
  return total > 0 ? Math.min(1, Math.max(0, done / total)) : 0;
}
