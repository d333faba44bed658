// The compare view's choice of runs and its panels, kept in the page's URL
// (`/compare?batch=3`, `?method=ours,no_edm&scenario=v4`, `?runs=1,2,3`), and how runs
// split into panels: per scale one of ours with the baselines (the paper's Fig. 2) and,
// when ablations are present, one of ours with them (Fig. 3).

export interface Selection {
  batch: string;
  methods: string[];
  scenarios: string[];
  runs: number[];
}

const list = (v: string | null) => (v ?? "").split(",").map((s) => s.trim()).filter((s) => /^[a-z0-9_]+$/.test(s));

export function parseSelection(search: string): Selection {
  const q = new URLSearchParams(search);
  const batch = q.get("batch") ?? "";
  return {
    batch: /^[1-9][0-9]*$/.test(batch) ? batch : "",
    methods: list(q.get("method")),
    scenarios: list(q.get("scenario")),
    runs: list(q.get("runs")).filter((s) => /^[1-9][0-9]*$/.test(s)).map(Number),
  };
}

export function selectionQuery(s: Selection): string {
  const q = new URLSearchParams();
  if (s.batch) q.set("batch", s.batch);
  if (s.methods.length) q.set("method", s.methods.join(","));
  if (s.scenarios.length) q.set("scenario", s.scenarios.join(","));
  if (s.runs.length) q.set("runs", s.runs.join(","));
  return q.toString();
}

/** Fig. 2's methods (ours first) and Fig. 3's ablations, as in the report (learn/src/report.rs). */
export const BASELINES = ["ours", "smarl", "fc_hmarl", "fd_hmarl", "ctde_hmarl"];
export const ABLATIONS = ["ours", "no_edm", "no_ess", "no_ta", "no_tc"];
const ORDER = ["ours", "smarl", "fc_hmarl", "fd_hmarl", "ctde_hmarl", "no_edm", "no_ess", "no_ta", "no_tc"];

/** The report's colour of each method; others get one from a hash. */
const COLOURS: Record<string, string> = {
  ours: "rgb(214,39,40)",
  smarl: "rgb(31,119,180)",
  fc_hmarl: "rgb(44,160,44)",
  fd_hmarl: "rgb(148,103,189)",
  ctde_hmarl: "rgb(255,127,14)",
  no_edm: "rgb(23,190,207)",
  no_ess: "rgb(140,86,75)",
  no_ta: "rgb(227,119,194)",
  no_tc: "rgb(188,189,34)",
};
const EXTRA = ["rgb(57,59,121)", "rgb(99,121,57)", "rgb(140,109,49)", "rgb(132,60,57)", "rgb(123,65,115)", "rgb(49,130,189)"];

export function methodColour(m: string): string {
  if (COLOURS[m]) return COLOURS[m];
  let h = 2166136261;
  for (const c of new TextEncoder().encode(m)) h = Math.imul(h ^ c, 16777619) >>> 0;
  return EXTRA[h % EXTRA.length];
}

export function methodOrder(a: string, b: string): number {
  const i = ORDER.indexOf(a);
  const j = ORDER.indexOf(b);
  if (i >= 0 && j >= 0) return i - j;
  if (i >= 0) return -1;
  if (j >= 0) return 1;
  return a.localeCompare(b);
}

export function scaleOrder(a: string, b: string): number {
  const n = (s: string) => Number(/^v(\d+)$/.exec(s)?.[1] ?? Infinity);
  return n(a) - n(b) || a.localeCompare(b);
}

export interface Panel {
  scenario: string;
  figure: 2 | 3;
  methods: string[];
}

/**
 * The panels for the methods present at each scale: Fig. 2 with every method that is
 * not an ablation (ours, baselines, others), Fig. 3 with ours and the ablations when
 * any ablation is there; a scale with only ablations (with or without ours) gets only
 * Fig. 3.
 */
export function panels(present: { method: string; scenario: string }[]): Panel[] {
  const by = new Map<string, Set<string>>();
  for (const p of present) by.set(p.scenario, (by.get(p.scenario) ?? new Set()).add(p.method));
  const out: Panel[] = [];
  for (const scenario of [...by.keys()].sort(scaleOrder)) {
    const ms = [...by.get(scenario)!].sort(methodOrder);
    const abl = ms.filter((m) => ABLATIONS.includes(m) && m !== "ours");
    const fig2 = ms.filter((m) => !abl.includes(m));
    // Ours alone beside ablations is Fig. 3's, not a panel of its own.
    if (fig2.some((m) => m !== "ours") || (fig2.length && !abl.length)) out.push({ scenario, figure: 2, methods: fig2 });
    if (abl.length) out.push({ scenario, figure: 3, methods: ms.filter((m) => m === "ours" || abl.includes(m)) });
  }
  return out;
}

/** Whether a yardstick was played in the game without EDM (`chase_sync`, `rule_sync`). */
export function isSyncYardstick(name: string): boolean {
  return name.endsWith("_sync");
}

/** The yardstick's name in the event-driven game: `chase_sync` -> `chase`. */
export function yardstickBase(name: string): string {
  return isSyncYardstick(name) ? name.slice(0, -"_sync".length) : name;
}

/**
 * The yardsticks a panel draws, as the report's figures do: those of the game without
 * EDM only beside a method whose preset plays that game (`timing` "sync", `no_edm`);
 * `timingOf` gives a method's preset timing, undefined for a name with no preset.
 */
export function panelYardsticks<Y extends { name: string }>(yardsticks: Y[], methods: string[], timingOf: (method: string) => string | undefined): Y[] {
  const syncShown = methods.some((m) => timingOf(m) === "sync");
  return yardsticks.filter((y) => syncShown || !isSyncYardstick(y.name));
}
