// One run: its status and settings, its learning curve (uPlot; read from /metrics,
// then growing over /ws/runs/{id} as episodes are committed), and links to its live
// battle, replays, config and CSV.

import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import { ApiError, get, wsUrl, type Curve, type EpisodeRow, type Run } from "../api";
import { appendPoints, curveColumns, type Point } from "../curve";
import { fill, h } from "../dom";
import { duration, num, pct, progress } from "../format";

interface EvalRow {
  episode: number;
  win_rate: number;
}

export function runView(root: HTMLElement, params: Record<string, string>): () => void {
  const id = Number(params.id);
  let alive = true;
  let ws: WebSocket | null = null;
  let plot: uPlot | null = null;
  let returns: Point[] = [];
  let evals: Point[] = [];
  let alpha = 0.9;
  let pending = 0;
  let runFetched = 0;
  let resize: ResizeObserver | null = null;

  const title = h("h1", {}, `Run #${id}`);
  const facts = h("div.facts", { "data-testid": "run-facts" });
  const chartBox = h("div.chart", { "data-testid": "curve" });
  const curveNote = h("p.muted", {});
  const smooth = h("input", { type: "range", min: 0, max: 0.99, step: 0.01, value: alpha, "aria-label": "smoothing" });
  const smoothLabel = h("span", {}, `smoothing ${alpha.toFixed(2)}`);
  smooth.addEventListener("input", () => {
    alpha = Number(smooth.value);
    smoothLabel.textContent = `smoothing ${alpha.toFixed(2)}`;
    redraw();
  });
  const links = h(
    "p.links",
    {},
    h("a", { href: `/runs/${id}/live` }, "live battle"),
    h("a", { href: `/replays?run=${id}` }, "replays"),
    h("a", { href: `/api/v1/runs/${id}/config`, target: "_blank" }, "config"),
    h("a", { href: `/api/v1/runs/${id}/metrics.csv`, download: `run-${id}-metrics.csv` }, "metrics.csv"),
  );
  root.append(title, facts, links, h("h2", {}, "Learning curve"), h("div.controls", {}, smoothLabel, smooth), chartBox, curveNote);

  function showRun(r: Run): void {
    title.textContent = `Run #${r.id}: ${r.method} on ${r.scenario}, seed ${r.seed}`;
    const row = (k: string, v: string | Node) => [h("dt", {}, k), h("dd", {}, v)];
    fill(
      facts,
      h(
        "dl",
        {},
        row("status", h(`span.status.${r.status}`, { "data-testid": "run-status" }, r.status)),
        row("progress", `${r.episodes_done}/${r.episodes} episodes (${(100 * progress(r.episodes_done, r.episodes)).toFixed(0)} %)`),
        row("win rate", r.win_rate === null ? "not evaluated yet" : `${pct(r.win_rate)} at episode ${r.win_rate_episode}`),
        row("return (recent)", num(r.return_recent)),
        row("training time", duration(r.train_seconds)),
        row("env steps", String(r.env_steps)),
        row("profile", r.profile),
        row("budget", r.budget?.name ?? "paper"),
        row("overrides", r.overrides.length ? r.overrides.join(", ") : "none"),
        r.batch_id ? row("batch", h("a", { href: `/runs?batch=${r.batch_id}` }, `#${r.batch_id}`)) : null,
        r.error ? row("error", h("span.error", {}, r.error)) : null,
      ),
    );
  }

  function redraw(): void {
    if (!alive) return;
    const data = curveColumns(returns, evals, alpha);
    curveNote.textContent = `${returns.length} episodes${evals.length ? `, ${evals.length} evaluations` : ""}`;
    chartBox.dataset.points = String(returns.length);
    if (!plot) {
      const width = Math.max(320, (chartBox.clientWidth || 816) - 16);
      plot = new uPlot(
        {
          width,
          height: 320,
          scales: { x: { time: false }, win: { range: [0, 1] } },
          axes: [{ label: "episode" }, { label: "return" }, { side: 1, scale: "win", label: "eval win rate", grid: { show: false } }],
          series: [
            { label: "episode" },
            { label: "return", stroke: "rgba(59,130,246,0.35)", width: 1, points: { show: false } },
            { label: "return (EMA)", stroke: "#2563eb", width: 2, points: { show: false } },
            { label: "eval win rate", stroke: "#16a34a", width: 2, scale: "win", spanGaps: true, points: { show: true, size: 6 } },
          ],
        },
        data as uPlot.AlignedData,
        chartBox,
      );
      resize = new ResizeObserver(() => plot?.setSize({ width: Math.max(320, chartBox.clientWidth - 16), height: 320 }));
      resize.observe(chartBox);
    } else {
      plot.setData(data as uPlot.AlignedData);
    }
  }

  /** Coalesces redraws of a burst of socket messages into one per frame. */
  function schedule(): void {
    if (pending) return;
    pending = requestAnimationFrame(() => {
      pending = 0;
      redraw();
    });
  }

  async function start(): Promise<void> {
    const run = await get<Run>(`/runs/${id}`);
    if (!alive) return;
    showRun(run);
    const mode = run.episodes_done <= 10000 ? "downsample=none" : "downsample=lttb&points=2000";
    const [curve, ev] = await Promise.all([get<Curve>(`/runs/${id}/metrics?series=return&${mode}`), get<EvalRow[]>(`/runs/${id}/evals`)]);
    if (!alive) return;
    const s = curve.series.return ?? { episode: [], value: [] };
    returns = s.episode.map((e, i) => ({ episode: e, value: s.value[i] }));
    evals = ev.map((e) => ({ episode: e.episode, value: e.win_rate }));
    redraw();
    const since = returns.length ? returns[returns.length - 1].episode : -1;
    ws = new WebSocket(wsUrl(`/ws/runs/${id}?since=${since}`));
    ws.onmessage = (m) => {
      const msg = JSON.parse(m.data as string) as
        | { type: "run"; run: Run }
        | { type: "episodes"; rows: EpisodeRow[] }
        | { type: "evals"; rows: EvalRow[] }
        | { type: "closed"; reason: string };
      if (msg.type === "run") showRun(msg.run);
      else if (msg.type === "episodes") {
        returns = appendPoints(
          returns,
          msg.rows.map((r) => ({ episode: r.episode, value: r.return })),
        );
        schedule();
        // The run object comes only at status changes: refresh its counters too, once a second at most.
        if (performance.now() - runFetched > 1000) {
          runFetched = performance.now();
          void get<Run>(`/runs/${id}`).then((r) => alive && showRun(r)).catch(() => undefined);
        }
      } else if (msg.type === "evals") {
        evals = appendPoints(
          evals,
          msg.rows.map((r) => ({ episode: r.episode, value: r.win_rate })),
        );
        schedule();
      } else if (msg.type === "closed") {
        curveNote.textContent += ` (${msg.reason})`;
      }
    };
  }

  start().catch((e) => {
    fill(facts, h("p.error", {}, e instanceof ApiError ? `${e.code}: ${e.message}` : String(e)));
  });
  return () => {
    alive = false;
    if (pending) cancelAnimationFrame(pending);
    ws?.close();
    resize?.disconnect();
    plot?.destroy();
  };
}
