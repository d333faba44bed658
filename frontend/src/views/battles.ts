// The battles view: start a battle (the expert, a yardstick or a run's policy as blue,
// against red) and list the battles with links to their live view and replays.

import { ApiError, get, post, type Battle, type Page, type Scenarios } from "../api";
import { fill, h } from "../dom";
import { intValue } from "../launchForm";
import { navigate } from "../router";

export function battlesView(root: HTMLElement): () => void {
  let alive = true;
  let timer = 0;
  const form = h("form.card", { "data-testid": "battle-form" });
  const table = h("table", {});
  const note = h("p.muted", {});
  root.append(h("h1", {}, "Battles"), form, note, table);

  async function setup(): Promise<void> {
    const sc = await get<Scenarios>("/scenarios");
    if (!alive) return;
    const blue = h("select", { name: "blue" }, ["expert", "rule", "chase", "random", "run"].map((b) => h("option", { value: b }, b === "run" ? "a run's policy" : b)));
    const run = h("input", { name: "blue.run", placeholder: "run id", inputmode: "numeric", size: 6, disabled: true });
    blue.addEventListener("change", () => (run.disabled = blue.value !== "run"));
    const scenario = h("input", { name: "scenario", list: "battle-scales", value: sc.scenarios[sc.scenarios.length - 1]?.name ?? "v12", size: 6 });
    const seed = h("input", { name: "seed", value: "0", inputmode: "numeric", size: 8 });
    const episodes = h("input", { name: "episodes", value: "3", inputmode: "numeric", size: 6 });
    const pace = h("input", { type: "checkbox", name: "pace", checked: true });
    const error = h("div.form-error-slot", {});
    fill(
      form,
      h("datalist", { id: "battle-scales" }, sc.scenarios.map((s) => h("option", { value: s.name }))),
      h(
        "div.row",
        {},
        h("label", {}, h("span", {}, "blue"), blue, run),
        h("label", {}, h("span", {}, "scale"), scenario),
        h("label", {}, h("span", {}, "seed"), seed),
        h("label", {}, h("span", {}, "episodes"), episodes),
        h("label.check", {}, pace, "at sim rate"),
        h("button", { type: "submit" }, "Start battle"),
      ),
      error,
    );
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      form.querySelectorAll(".field-error").forEach((el) => el.remove());
      const body: Record<string, unknown> = {
        blue: blue.value === "run" ? { run: intValue(run.value) ?? run.value } : blue.value,
        seed: intValue(seed.value) ?? seed.value,
        episodes: intValue(episodes.value) ?? episodes.value,
        pace: pace.checked,
      };
      if (blue.value !== "run" || scenario.value.trim()) body.scenario = scenario.value.trim();
      try {
        const b = await post<Battle>("/battles", body);
        navigate(`/battles/${b.id}/live`);
      } catch (e) {
        const err = e instanceof ApiError ? e : null;
        error.after(h("div.field-error", { role: "alert" }, err?.field ? `${err.field}: ${err.message}` : String((e as Error).message)));
      }
    });
  }

  async function refresh(): Promise<void> {
    try {
      const page = await get<Page<Battle>>("/battles?limit=100");
      if (!alive) return;
      note.textContent = page.total ? `${page.total} battles` : "No battles yet.";
      table.hidden = page.total === 0;
      fill(
        table,
        h("thead", {}, h("tr", {}, ["id", "blue", "scale", "seed", "status", "episodes", ""].map((t) => h("th", {}, t)))),
        h(
          "tbody",
          {},
          page.items.map((b) =>
            h(
              "tr",
              { "data-battle": b.id },
              h("td", {}, `#${b.id}`),
              h("td", {}, b.run_id ? h("a", { href: `/runs/${b.run_id}` }, `run #${b.run_id}`) : b.blue),
              h("td", {}, b.scenario),
              h("td.num", {}, b.seed),
              h("td", {}, h(`span.status.${b.status}`, {}, b.status)),
              h("td.num", {}, `${b.episodes_done}/${b.episodes}`),
              h("td.actions", {}, h("a", { href: `/battles/${b.id}/live` }, "live"), " ", h("a", { href: `/replays?battle=${b.id}` }, "replays")),
            ),
          ),
        ),
      );
    } catch (e) {
      if (alive) note.textContent = String((e as Error).message);
    }
    if (alive) timer = window.setTimeout(() => void refresh(), 2000);
  }

  void setup().catch((e) => (note.textContent = String(e)));
  void refresh();
  return () => {
    alive = false;
    window.clearTimeout(timer);
  };
}
