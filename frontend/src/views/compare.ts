// The compare view: learning curves of chosen runs (a batch, methods x scales, or run
// ids from the runs table) per method, the mean across seeds with a band of one std or a
// t-based 95 % CI, EMA smoothing, one panel per scale (ours with the baselines as the
// paper's Fig. 2, with the ablations as Fig. 3), a batch's yardsticks as reference
// lines, and its Table II with the paired differences to `ours`; CSV and PNG export.

import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import { ApiError, get, type Batch, type Page, type Preset, type Run, type Scenarios } from "../api";
import { align, bands, commonWidth, toCsv, type BandKind, type BandPoint, type RunBuckets } from "../bands";
import { methodColour, methodOrder, panels, panelYardsticks, parseSelection, scaleOrder, selectionQuery, yardstickBase, type Panel, type Selection } from "../compareSel";
import { fill, h } from "../dom";
import { num, pct } from "../format";

interface BucketAnswer {
  bucket: number;
  episode: number[];
  episodes_done: number;
  series: Record<string, { episode: number[]; mean: number[] }>;
}

interface ReportRow {
  kind: "method" | "yardstick" | "bound";
  method: string;
  scenario: string;
  seeds: number | null;
  return_mean: number | null;
  return_std: number | null;
  train_minutes_mean: number | null;
  train_minutes_std: number | null;
  win_rate_mean: number | null;
  win_rate_std: number | null;
}

interface Difference {
  method: string;
  kind: string;
  scenario: string;
  seeds: number;
  layouts: number;
  win_rate_diff: number;
  ci_low: number;
  ci_high: number;
  excludes_zero: boolean;
}

/** A method minus always chase or the rule of its own game (`chase_sync` beside no_edm). */
interface OwnGameDifference extends Difference {
  yardstick: string;
}

interface Report {
  rows: ReportRow[];
  differences: Difference[];
  /** Absent from an older server. */
  own_game_differences?: OwnGameDifference[];
  yardsticks: { name: string; scenario: string; win_rate: number | null; return: number | null }[];
  /** `bound` in the event-driven game, `bound_sync` in the game without EDM (absent: `bound`, an older server). */
  bounds: { name?: string; scenario: string; tries: number; win_rate: number }[];
  cells: number;
  cells_done: number;
  files: string[];
}

/** Buckets across the longest run on each panel. */
const POINTS = 300;
const METRICS: [string, string][] = [
  ["return", "training return"],
  ["win", "training win rate"],
];

/** Whole-episode tick steps for the x axis. */
const EPISODE_INCRS = [1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 2500, 5000, 10000, 20000, 50000, 100000, 200000, 500000, 1000000];

/** The report's yardstick lines (learn/src/report.rs, `yardstick_style`): the game without EDM's in teal. */
const YARD_STYLE: Record<string, { colour: string; dash: number[] }> = {
  random: { colour: "#475569", dash: [4, 4] },
  chase: { colour: "#475569", dash: [10, 6] },
  rule: { colour: "#475569", dash: [18, 6] },
  chase_sync: { colour: "rgb(23,150,165)", dash: [10, 6] },
  rule_sync: { colour: "rgb(10,95,105)", dash: [18, 6] },
  bound: { colour: "#475569", dash: [6, 3] },
  bound_sync: { colour: "rgb(10,95,105)", dash: [6, 3] },
};
const yardStyle = (name: string) => YARD_STYLE[name] ?? { colour: "#475569", dash: [2, 4] };

export function compareView(root: HTMLElement): () => void {
  let alive = true;
  let sel: Selection = parseSelection(location.search);
  const q = new URLSearchParams(location.search);
  let metric = q.get("metric") === "win" ? "win" : "return";
  let kind: BandKind = q.get("band") === "ci" ? "ci" : "std";
  let alpha = Math.min(0.99, Math.max(0, Number(q.get("smooth") ?? "0.6") || 0));
  let runs: Run[] = [];
  let curves = new Map<number, Record<string, RunBuckets>>();
  let report: Report | null = null;
  // Each preset's timing, for the yardsticks of the game a panel's methods play.
  let timings = new Map<string, string>();
  const presets = get<Preset[]>("/presets");
  let plots: uPlot[] = [];
  let plotted: Parameters<typeof toCsv>[0] = [];
  let load = 0;

  const pick = h("form.card.compare-pick", { "data-testid": "compare-pick" });
  const note = h("p.muted", { "data-testid": "compare-note" });
  const controls = h("div.controls", {});
  const charts = h("div.compare-charts", { "data-testid": "compare-charts" });
  const table = h("div", { "data-testid": "table2" });
  root.append(h("h1", {}, "Compare"), pick, controls, note, charts, table);

  // Metric, band, smoothing, export.
  const metricSel = h("select", { name: "metric", "aria-label": "metric" }, METRICS.map(([v, l]) => h("option", { value: v }, l)));
  metricSel.value = metric;
  const bandSel = h("select", { name: "band", "aria-label": "band" }, h("option", { value: "std" }, "band: ± 1 std across seeds"), h("option", { value: "ci" }, "band: 95 % CI (t-based)"));
  bandSel.value = kind;
  const smooth = h("input", { type: "range", name: "smooth", min: 0, max: 0.99, step: 0.01, value: alpha, "aria-label": "smoothing" });
  const smoothLabel = h("span", {}, `EMA ${alpha.toFixed(2)}`);
  const csvBtn = h("button", { type: "button", "data-testid": "export-csv" }, "export CSV");
  metricSel.addEventListener("change", () => ((metric = metricSel.value), keepUrl(), draw()));
  bandSel.addEventListener("change", () => ((kind = bandSel.value as BandKind), keepUrl(), draw()));
  smooth.addEventListener("input", () => {
    alpha = Number(smooth.value);
    smoothLabel.textContent = `EMA ${alpha.toFixed(2)}`;
    draw();
  });
  smooth.addEventListener("change", keepUrl);
  csvBtn.addEventListener("click", () => download(new Blob([toCsv(plotted)], { type: "text/csv" }), `compare-${metric}-${kind}.csv`));
  controls.append(h("label", {}, metricSel), h("label", {}, bandSel), h("label", {}, smoothLabel, " ", smooth), csvBtn);

  function keepUrl(): void {
    const s = selectionQuery(sel);
    const extra = new URLSearchParams({ metric, band: kind, smooth: alpha.toFixed(2) });
    history.replaceState(null, "", `/compare?${s ? `${s}&` : ""}${extra}`);
  }

  async function setupPick(): Promise<void> {
    const [ps, sc, batches] = await Promise.all([presets, get<Scenarios>("/scenarios"), get<Page<Batch>>("/batches?limit=100")]);
    if (!alive) return;
    const batch = h("select", { name: "batch", "aria-label": "batch" }, h("option", { value: "" }, "no batch"), batches.items.map((b) => h("option", { value: b.id }, `batch #${b.id} (${b.cells_done}/${b.cells} cells, ${b.status})`)));
    batch.value = sel.batch;
    const checks = (name: string, items: string[], chosen: string[]) =>
      h("span.checks", {}, items.map((v) => h("label.check", {}, h("input", { type: "checkbox", name, value: v, checked: chosen.includes(v) }), v)));
    const scales = [...new Set([...sc.scenarios.map((s) => s.name), ...sel.scenarios])].sort(scaleOrder);
    fill(
      pick,
      h("div.row", {}, h("label", {}, h("span", {}, "batch"), batch), h("span.muted", {}, "or")),
      h("div.row", {}, h("label", {}, h("span", {}, "methods")), checks("method", ps.map((p) => p.name), sel.methods)),
      h("div.row", {}, h("label", {}, h("span", {}, "scales")), checks("scenario", scales, sel.scenarios)),
      sel.runs.length ? h("p.small", {}, `runs ${sel.runs.map((r) => `#${r}`).join(", ")} (from the runs table)`) : null,
      h("button", { type: "submit" }, "Compare"),
    );
    pick.onsubmit = (e) => {
      e.preventDefault();
      const chosen = (name: string) => [...pick.querySelectorAll<HTMLInputElement>(`input[name=${name}]:checked`)].map((c) => c.value);
      sel = { batch: batch.value, methods: chosen("method"), scenarios: chosen("scenario"), runs: [] };
      keepUrl();
      void loadRuns();
    };
  }

  /** The runs of the selection: by id, by batch, or every run of each chosen method and scale. */
  async function chooseRuns(): Promise<Run[]> {
    if (sel.runs.length) return Promise.all(sel.runs.map((id) => get<Run>(`/runs/${id}`)));
    if (sel.batch) {
      const page = await get<Page<Run>>(`/runs?batch=${sel.batch}&limit=500`);
      return page.items.filter((r) => (!sel.methods.length || sel.methods.includes(r.method)) && (!sel.scenarios.length || sel.scenarios.includes(r.scenario)));
    }
    if (!sel.methods.length && !sel.scenarios.length) return [];
    const ms = sel.methods.length ? sel.methods : [""];
    const ss = sel.scenarios.length ? sel.scenarios : [""];
    const pages = await Promise.all(
      ms.flatMap((m) =>
        ss.map((s) => {
          const p = new URLSearchParams({ limit: "500" });
          if (m) p.set("method", m);
          if (s) p.set("scenario", s);
          return get<Page<Run>>(`/runs?${p}`);
        }),
      ),
    );
    return pages.flatMap((p) => p.items);
  }

  async function loadRuns(): Promise<void> {
    const mine = ++load;
    plots.forEach((p) => p.destroy());
    plots = [];
    fill(charts);
    fill(table);
    note.textContent = "Loading…";
    const chosen = (await chooseRuns()).filter((r) => r.episodes_done > 0);
    if (!alive || mine !== load) return;
    if (!chosen.length) {
      note.textContent = sel.batch || sel.methods.length || sel.scenarios.length || sel.runs.length ? "No runs with episodes in this choice." : "Choose a batch, or methods and scales, to compare their runs across seeds.";
      return;
    }
    // Width 1 buckets (every episode) up to 10,000 episodes: the view re-buckets exactly.
    const answers = await Promise.all(
      chosen.map((r) => {
        const points = Math.min(10000, Math.max(2, r.episodes, r.episodes_done));
        return get<BucketAnswer>(`/runs/${r.id}/metrics?downsample=bucket&points=${points}&series=return,win`);
      }),
    );
    report = null;
    if (sel.batch) {
      try {
        report = await get<Report>(`/batches/${sel.batch}/report`);
        timings = new Map((await presets).map((p) => [p.name, p.timing]));
      } catch (e) {
        note.dataset.reportError = e instanceof ApiError ? e.message : String(e);
      }
    }
    if (!alive || mine !== load) return;
    runs = chosen;
    curves = new Map(
      chosen.map((r, i) => {
        const a = answers[i];
        const out: Record<string, RunBuckets> = {};
        for (const [name, s] of Object.entries(a.series)) out[name] = { width: a.bucket, episode: s.episode, mean: s.mean, done: a.episodes_done };
        return [r.id, out];
      }),
    );
    draw();
    drawTable();
  }

  function panelData(p: Panel): { method: string; width: number; episode: number[]; band: BandPoint[]; seeds: number }[] {
    const of = (m: string) =>
      runs
        .filter((r) => r.method === m && r.scenario === p.scenario)
        .map((r) => curves.get(r.id)?.[metric])
        .filter((s): s is RunBuckets => !!s && s.episode.length > 0);
    // One grid for the whole panel, so every method's line has a value at every bucket it reached.
    const width = commonWidth(p.methods.flatMap(of), POINTS);
    return p.methods.map((m) => {
      const series = of(m);
      const a = align(series, POINTS, alpha, width);
      return { method: m, width: a.width, episode: a.episode, band: bands(a, kind), seeds: series.length };
    });
  }

  function draw(): void {
    if (!alive || !runs.length) return;
    plots.forEach((p) => p.destroy());
    plots = [];
    plotted = [];
    fill(charts);
    const ps = panels(runs.map((r) => ({ method: r.method, scenario: r.scenario })));
    const label = METRICS.find(([v]) => v === metric)![1];
    let bandsDrawn = 0;
    for (const p of ps) {
      const data = panelData(p);
      // One x axis: the union of the methods' bucket starts (their widths may differ).
      const xs = [...new Set(data.flatMap((d) => d.episode))].sort((a, b) => a - b);
      const cols: (number | null)[][] = [];
      const series: uPlot.Series[] = [{ label: "episode" }];
      const bandOpts: uPlot.Band[] = [];
      for (const d of data) {
        const at = new Map(d.episode.map((e, i) => [e, d.band[i]]));
        const col = (f: (b: BandPoint) => number | null) => xs.map((x) => (at.has(x) ? f(at.get(x)!) : null));
        const colour = methodColour(d.method);
        const base = series.length;
        cols.push(col((b) => b.mean), col((b) => b.lo), col((b) => b.hi));
        series.push(
          { label: `${d.method} (${d.seeds} seed${d.seeds === 1 ? "" : "s"})`, stroke: colour, width: 2, points: { show: false } },
          { label: `${d.method} lo`, stroke: "transparent", points: { show: false } },
          { label: `${d.method} hi`, stroke: "transparent", points: { show: false } },
        );
        const hasBand = d.band.some((b) => b.lo !== null);
        if (hasBand) {
          bandOpts.push({ series: [base + 2, base + 1], fill: colour.replace("rgb(", "rgba(").replace(")", ",0.18)") });
          bandsDrawn++;
        }
        plotted.push({ method: d.method, scenario: p.scenario, metric, kind, width: d.width, episode: d.episode, band: d.band });
      }
      // Reference lines: the batch's yardsticks of the games this panel's methods play
      // (and the winnable bound for the win rate) at this scale.
      const refs: { name: string; value: number }[] = [];
      if (report) {
        const shown = <Y extends { name: string; scenario: string }>(ys: Y[]) => panelYardsticks(ys.filter((y) => y.scenario === p.scenario), p.methods, (m) => timings.get(m));
        for (const y of shown(report.yardsticks)) {
          const v = metric === "win" ? y.win_rate : y.return;
          if (v !== null && Number.isFinite(v)) refs.push({ name: y.name, value: v });
        }
        if (metric === "win") for (const b of shown(report.bounds.map((b) => ({ ...b, name: b.name ?? "bound" })))) refs.push({ name: b.name, value: b.win_rate });
      }
      for (const r of refs) {
        cols.push(xs.map(() => r.value));
        const st = yardStyle(r.name);
        series.push({ label: `${r.name} ${metric === "win" ? pct(r.value) : num(r.value)}`, stroke: st.colour, width: 1.5, dash: st.dash, points: { show: false } });
      }
      const title = `Fig. ${p.figure} · ${p.scenario}: ${p.figure === 2 ? "methods" : "ablations"} (${label}, ${kind === "std" ? "± 1 std" : "95 % CI"}, EMA ${alpha.toFixed(2)})`;
      const box = h("div.chart", { "data-testid": "compare-chart", "data-scenario": p.scenario, "data-figure": p.figure, "data-methods": data.length, "data-bands": bandOpts.length, "data-refs": refs.length });
      const png = h("button.small", { type: "button", "data-testid": "export-png" }, "PNG");
      const card = h("div.compare-panel", {}, h("div.panel-head", {}, h("h3", {}, title), png), box);
      charts.append(card);
      const width = Math.max(320, (charts.clientWidth || 1000) / (ps.length > 1 ? 2 : 1) - 40);
      const plot = new uPlot(
        {
          width,
          height: 300,
          scales: { x: { time: false }, ...(metric === "win" ? { y: { range: [0, 1] } } : {}) },
          axes: [{ label: "episode", incrs: EPISODE_INCRS }, { label }],
          series,
          bands: bandOpts,
          legend: { live: false },
        },
        [xs, ...cols] as uPlot.AlignedData,
        box,
      );
      // Hide the lo/hi helper entries from the legend.
      box.querySelectorAll<HTMLElement>(".u-legend tr.u-series").forEach((tr) => {
        if (/ (lo|hi)$/.test(tr.textContent?.trim() ?? "")) tr.style.display = "none";
      });
      const legend = [
        ...data.map((d) => ({ label: `${d.method} (${d.seeds} seed${d.seeds === 1 ? "" : "s"})`, colour: methodColour(d.method) })),
        ...refs.map((r) => ({ label: `${r.name} ${metric === "win" ? pct(r.value) : num(r.value)}`, ...yardStyle(r.name) })),
      ];
      png.addEventListener("click", () => exportPng(plot, title, legend, `${p.scenario}-fig${p.figure}-${metric}.png`));
      plots.push(plot);
    }
    charts.dataset.bands = String(bandsDrawn);
    charts.dataset.panels = String(ps.length);
    const seeds = new Set(runs.map((r) => `${r.method}·${r.scenario}`)).size;
    note.textContent = `${runs.length} runs in ${seeds} method × scale groups${report ? `, batch #${sel.batch}: ${report.cells_done}/${report.cells} cells` : ""}${note.dataset.reportError ? ` (no report: ${note.dataset.reportError})` : ""}. Band statistics per bucket over the seeds that reached it; CI = mean ± t(0.975, n-1)·s/√n.`;
  }

  function drawTable(): void {
    if (!report) return;
    const rows = [...report.rows].sort((a, b) => scaleOrder(a.scenario, b.scenario) || kindOrder(a.kind) - kindOrder(b.kind) || methodOrder(a.method, b.method));
    const diff = new Map(report.differences.map((d) => [`${d.method}|${d.scenario}`, d]));
    // Keyed by the yardstick's base name: chase_sync is no_edm's chase.
    const own = new Map((report.own_game_differences ?? []).map((d) => [`${d.method}|${d.scenario}|${yardstickBase(d.yardstick)}`, d]));
    const ms = (m: number | null, s: number | null, f: (x: number) => string) => (m === null ? "" : `${f(m)}${s === null ? "" : ` ± ${f(s)}`}`);
    const pp = (x: number) => `${x >= 0 ? "+" : ""}${(100 * x).toFixed(1)}`;
    const ownCell = (r: ReportRow, base: string) => {
      const d = r.kind === "method" ? own.get(`${r.method}|${r.scenario}|${base}`) : undefined;
      if (!d) return h("td.num", {}, "");
      const text = `${pp(d.win_rate_diff)} [${pp(d.ci_low)}, ${pp(d.ci_high)}]${d.yardstick === base ? "" : ` vs ${d.yardstick}`}`;
      return h("td.num", { "data-own": `${base}|${d.yardstick}` }, d.excludes_zero ? h("b", {}, text) : text);
    };
    fill(
      table,
      h("h2", {}, `Table II · batch #${sel.batch}`),
      h(
        "table.table2",
        {},
        h("thead", {}, h("tr", {}, ["scale", "method", "kind", "seeds", "win rate", "return", "train minutes", "Δ win vs ours (pp)", "95 % CI (pp)", "excludes 0", "Δ vs chase of its game (pp, 95 % CI)", "Δ vs the rule of its game"].map((t) => h("th", {}, t)))),
        h(
          "tbody",
          {},
          rows.map((r) => {
            const d = diff.get(`${r.method}|${r.scenario}`);
            return h(
              "tr",
              { "data-row": `${r.method}|${r.scenario}` },
              h("td", {}, r.scenario),
              h("td", {}, r.method === "ours" ? h("b", {}, r.method) : r.method),
              h("td", {}, r.kind),
              h("td.num", {}, r.seeds ?? ""),
              h("td.num", {}, ms(r.win_rate_mean, r.win_rate_std, (x) => pct(x))),
              h("td.num", {}, ms(r.return_mean, r.return_std, (x) => num(x))),
              h("td.num", {}, ms(r.train_minutes_mean, r.train_minutes_std, (x) => num(x))),
              h("td.num", {}, d ? pp(d.win_rate_diff) : ""),
              h("td.num", {}, d ? `[${pp(d.ci_low)}, ${pp(d.ci_high)}]` : ""),
              h("td", {}, d ? (d.excludes_zero ? h("b", {}, "yes") : "no") : ""),
              ownCell(r, "chase"),
              ownCell(r, "rule"),
            );
          }),
        ),
      ),
      h("p.small.muted", {}, "Win rates are the protocol's evaluation; the differences pair seeds and layouts with ours, and each method with always chase and the rule played in its own game (no_edm: chase_sync, rule_sync; bootstrap CI, from the batch's report; bold: the interval excludes 0)."),
      report.files.length ? h("p.links.small", {}, report.files.map((f) => h("a", { href: `/api/v1/batches/${sel.batch}/report/${f}`, download: f }, f))) : null,
    );
  }

  void setupPick().catch((e) => (note.textContent = String(e)));
  void loadRuns().catch((e) => (note.textContent = e instanceof ApiError ? `${e.code}: ${e.message}` : String(e)));
  return () => {
    alive = false;
    plots.forEach((p) => p.destroy());
  };
}

function kindOrder(k: string): number {
  return k === "method" ? 0 : k === "yardstick" ? 1 : 2;
}

function download(blob: Blob, name: string): void {
  const url = URL.createObjectURL(blob);
  const a = h("a", { href: url, download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

/** The chart's canvas on white with its title and legend, as a PNG download. */
function exportPng(plot: uPlot, title: string, items: { label: string; colour: string; dash?: number[] }[], name: string): void {
  const src = plot.ctx.canvas;
  const dpr = src.width / Math.max(1, plot.width);
  const lineH = 16 * dpr;
  const out = document.createElement("canvas");
  out.width = src.width;
  out.height = src.height + 28 * dpr + lineH * Math.ceil(items.length / 3);
  const ctx = out.getContext("2d")!;
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, out.width, out.height);
  ctx.fillStyle = "#0f172a";
  ctx.font = `${13 * dpr}px system-ui, sans-serif`;
  ctx.fillText(title, 8 * dpr, 18 * dpr);
  ctx.drawImage(src, 0, 28 * dpr);
  ctx.font = `${12 * dpr}px system-ui, sans-serif`;
  items.forEach((s, i) => {
    const x = 8 * dpr + (i % 3) * (out.width / 3);
    const y = src.height + 28 * dpr + Math.floor(i / 3) * lineH + 12 * dpr;
    ctx.strokeStyle = s.colour;
    ctx.lineWidth = 2 * dpr;
    ctx.setLineDash((s.dash ?? []).map((d) => d * dpr));
    ctx.beginPath();
    ctx.moveTo(x, y - 4 * dpr);
    ctx.lineTo(x + 18 * dpr, y - 4 * dpr);
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = "#0f172a";
    ctx.fillText(s.label, x + 24 * dpr, y);
  });
  out.toBlob((b) => b && download(b, name), "image/png");
}
