// The replays view: the saved episodes (training, evaluation, battle), filtered by run
// or battle from the page's query, each opening the replay player.

import { ApiError, get, type Page, type ReplayInfo } from "../api";
import { fill, h } from "../dom";

export function replaysView(root: HTMLElement): void {
  const q = new URLSearchParams(location.search);
  const filter = new URLSearchParams();
  for (const k of ["run", "battle", "evaluation", "kind"]) {
    const v = q.get(k);
    if (v && /^[a-z0-9]+$/.test(v)) filter.set(k, v);
  }
  filter.set("limit", "200");
  const what = [...filter.entries()].filter(([k]) => k !== "limit").map(([k, v]) => `${k} ${v}`).join(", ");
  const note = h("p.muted", {}, "Loading…");
  const table = h("table", { "data-testid": "replays" });
  root.append(h("h1", {}, what ? `Replays of ${what}` : "Replays"), note, table);
  get<Page<ReplayInfo>>(`/replays?${filter}`)
    .then((page) => {
      note.textContent = page.total ? `${page.items.length} of ${page.total} replays` : "No replays yet: a run saves every k-th training episode, a battle every episode.";
      table.hidden = page.items.length === 0;
      fill(
        table,
        h("thead", {}, h("tr", {}, ["id", "kind", "of", "episode", "scale", "seed", "steps", "outcome", "size"].map((t) => h("th", {}, t)))),
        h(
          "tbody",
          {},
          page.items.map((r) =>
            h(
              "tr",
              { "data-replay": r.id },
              h("td", {}, h("a", { href: `/replays/${r.id}` }, `#${r.id}`)),
              h("td", {}, r.kind),
              h(
                "td",
                {},
                r.run_id ? h("a", { href: `/runs/${r.run_id}` }, `run #${r.run_id}`) : r.battle_id ? `battle #${r.battle_id}` : r.evaluation_id ? `evaluation #${r.evaluation_id}` : "",
              ),
              h("td.num", {}, r.episode),
              h("td", {}, r.scenario),
              h("td.num", {}, r.seed),
              h("td.num", {}, r.steps),
              h("td", {}, r.outcome),
              h("td.num", {}, `${(r.stored_bytes / 1024).toFixed(0)} KiB`),
            ),
          ),
        ),
      );
    })
    .catch((e) => {
      note.textContent = e instanceof ApiError ? `${e.code}: ${e.message}` : String(e);
      note.className = "error";
    });
}
