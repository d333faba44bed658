// The runs view: every run of the store in a table (method, scale, seed, status,
// progress, win rate, return, training time), filtered and sorted by the server,
// refreshed every 1.5 s while the page is visible.

import { ApiError, get, post, type Page, type Preset, type Run, type Scenarios } from "../api";
import { fill, h } from "../dom";
import { duration, num, pct, progress } from "../format";
import { navigate } from "../router";
import { COLUMNS, groupRuns, parseState, STATUSES, toggleSort, toQuery, type GroupBy, type RunsState, type Stat } from "../runsQuery";

const GROUPS: [GroupBy, string][] = [
  ["", "no grouping"],
  ["method", "group by method"],
  ["scenario", "group by scale"],
  ["method,scenario", "group by method and scale"],
];

/** A group's statistic across its runs: mean ± std (n). */
function across(s: Stat, f: (x: number) => string): string {
  if (s.mean === null) return "";
  return `${f(s.mean)}${s.std === null ? "" : ` ± ${f(s.std)}`} (n=${s.n})`;
}

export function runsView(root: HTMLElement): () => void {
  let state: RunsState = parseState(location.search);
  let group: GroupBy = GROUPS.find(([g]) => g === new URLSearchParams(location.search).get("group"))?.[0] ?? "";
  let timer = 0;
  let alive = true;
  // Runs ticked for the compare view; kept across the table's refreshes.
  const picked = new Set<number>();
  const compareBtn = h("button.small", { type: "button", "data-testid": "compare-selected", disabled: true }, "compare selected");
  compareBtn.addEventListener("click", () => navigate(`/compare?runs=${[...picked].sort((a, b) => a - b).join(",")}`));
  const showPicked = () => {
    compareBtn.disabled = picked.size === 0;
    compareBtn.textContent = picked.size ? `compare ${picked.size} selected` : "compare selected";
  };
  const table = h("table.runs", { "data-testid": "runs" });
  const status = h("p.muted", {});
  const filters = h("div.filters", {});
  root.append(h("h1", {}, "Runs"), filters, status, table);

  const select = (name: keyof RunsState, options: string[], label: string) => {
    const s = h("select", { name, "aria-label": label }, h("option", { value: "" }, `any ${label}`), options.map((o) => h("option", { value: o }, o)));
    s.value = String(state[name]);
    s.addEventListener("change", () => {
      state = { ...state, [name]: s.value };
      update();
    });
    return s;
  };
  const input = (name: "seed" | "batch", label: string) => {
    const i = h("input", { name, placeholder: label, inputmode: "numeric", size: 6, value: state[name] });
    i.addEventListener("change", () => {
      state = { ...state, [name]: /^[0-9]+$/.test(i.value.trim()) ? i.value.trim() : "" };
      i.value = state[name];
      update();
    });
    return i;
  };

  function groupSelect(): HTMLSelectElement {
    const s = h("select", { name: "group", "aria-label": "group" }, GROUPS.map(([g, label]) => h("option", { value: g }, label)));
    s.value = group;
    s.addEventListener("change", () => {
      group = s.value as GroupBy;
      update();
    });
    return s;
  }

  async function loadFilters(): Promise<void> {
    const [presets, sc] = await Promise.all([get<Preset[]>("/presets"), get<Scenarios>("/scenarios")]);
    if (!alive) return;
    fill(
      filters,
      select("status", STATUSES, "status"),
      select("method", presets.map((p) => p.name), "method"),
      select("scenario", sc.scenarios.map((s) => s.name), "scale"),
      input("seed", "seed"),
      input("batch", "batch"),
      groupSelect(),
      compareBtn,
    );
  }

  function header(): HTMLElement {
    return h(
      "thead",
      {},
      h(
        "tr",
        {},
        COLUMNS.map((c) => {
          if (!c.key) return h("th", {}, c.title);
          const key = c.key;
          const mark = state.sort === key ? (state.desc ? " ▼" : " ▲") : "";
          return h(c.num ? "th.sortable.num" : "th.sortable", { onclick: () => ((state = toggleSort(state, key)), update()) }, c.title + mark);
        }),
      ),
    );
  }

  function row(r: Run): HTMLElement {
    const p = progress(r.episodes_done, r.episodes);
    const active = r.status === "queued" || r.status === "running";
    return h(
      `tr${location.hash === `#run-${r.id}` ? ".new" : ""}`,
      { "data-run": r.id, "data-status": r.status },
      h("td", {}, h("a", { href: `/runs/${r.id}` }, `#${r.id}`)),
      h("td", {}, r.method),
      h("td", {}, r.scenario),
      h("td.num", {}, r.seed),
      h("td", {}, h(`span.status.${r.status}`, {}, r.stop_requested && active ? "stopping" : r.status)),
      h(
        "td",
        { title: `${r.episodes_done} of ${r.episodes} episodes` },
        h("div.bar", {}, h("div", { style: `width:${(100 * p).toFixed(1)}%` })),
        h("span.small", {}, `${r.episodes_done}/${r.episodes}`),
      ),
      h("td.num", { title: r.win_rate_episode === null ? "" : `evaluated at episode ${r.win_rate_episode}` }, pct(r.win_rate)),
      h("td.num", {}, num(r.return_recent)),
      h("td.num", {}, duration(r.train_seconds)),
      h(
        "td.actions",
        {},
        h("a", { href: `/runs/${r.id}/live` }, "live"),
        " ",
        h("a", { href: `/replays?run=${r.id}` }, "replays"),
        active ? [" ", h("button.small", { onclick: () => void stopRun(r.id) }, "stop")] : null,
        " ",
        pickBox(r.id),
      ),
    );
  }

  function pickBox(id: number): HTMLElement {
    const c = h("input", { type: "checkbox", name: "pick", value: id, checked: picked.has(id), "aria-label": `select run ${id} to compare` });
    c.addEventListener("change", () => {
      if (c.checked) picked.add(id);
      else picked.delete(id);
      showPicked();
    });
    return h("label.check", { title: "select to compare" }, c, "cmp");
  }

  /** The compare view of a group: its method and/or scale, within the table's batch filter. */
  function compareHref(g: { rows: Run[] }): string {
    const q = new URLSearchParams();
    if (state.batch) q.set("batch", state.batch);
    if (group.includes("method")) q.set("method", g.rows[0].method);
    if (group.includes("scenario")) q.set("scenario", g.rows[0].scenario);
    return `/compare?${q}`;
  }

  async function stopRun(id: number): Promise<void> {
    try {
      await post(`/runs/${id}/stop`, {});
    } catch (e) {
      status.textContent = (e as Error).message;
    }
    void refresh();
  }

  async function refresh(): Promise<void> {
    window.clearTimeout(timer);
    try {
      const page = await get<Page<Run>>(`/runs?${toQuery(state)}`);
      if (!alive) return;
      const groups = groupRuns(page.items, group);
      fill(
        table,
        header(),
        groups.map((g) =>
          h(
            "tbody",
            {},
            group
              ? h(
                  "tr.group",
                  { "data-group": g.key },
                  h("td", { colspan: 6 }, h("b", {}, g.key), ` ${g.rows.length} runs`),
                  h("td.num", { title: "mean ± std across the group's runs" }, across(g.winRate, (x) => pct(x))),
                  h("td.num", { title: "mean ± std across the group's runs" }, across(g.ret, (x) => num(x))),
                  h("td", { colspan: 2 }, g.rows.length ? h("a", { href: compareHref(g), "data-testid": "compare-group" }, "compare") : null),
                )
              : null,
            g.rows.map(row),
          ),
        ),
      );
      table.hidden = page.total === 0 && !state.status && !state.method && !state.scenario && !state.seed && !state.batch;
      status.textContent = page.total === 0 ? "No runs yet: launch one." : `${page.items.length} of ${page.total} runs`;
    } catch (e) {
      if (!alive) return;
      status.textContent = e instanceof ApiError ? `${e.code}: ${e.message}` : String(e);
    }
    if (alive) timer = window.setTimeout(() => void refresh(), document.hidden ? 5000 : 1500);
  }

  function update(): void {
    history.replaceState(null, "", `/runs?${toQuery(state, 0)}${group ? `&group=${group}` : ""}`);
    void refresh();
  }

  void loadFilters().catch((e) => (status.textContent = String(e)));
  void refresh();
  return () => {
    alive = false;
    window.clearTimeout(timer);
  };
}
