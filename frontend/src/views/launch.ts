// The launch view: a form for one training run (preset, scale, seed, budget,
// episodes, overrides with the config keys as hints) and one for a batch grid
// (methods x scales x seeds at a budget), each showing the API's validation message
// at the field it names; and the queue.

import { ApiError, get, post, type Batch, type Budget, type ConfigKey, type Preset, type Queue, type Run, type Scenarios } from "../api";
import { fill, h } from "../dom";
import { budgetHint, fieldTarget, gridCells, intValue, parseOverrides } from "../launchForm";
import { navigate } from "../router";

/** Clears a form's error marks, then marks the control an API error names. */
function showError(form: HTMLElement, e: unknown, overrideLines?: number[]): void {
  form.querySelectorAll(".field-error").forEach((el) => el.remove());
  form.querySelectorAll(".invalid").forEach((el) => el.classList.remove("invalid"));
  if (!e) return;
  const err = e instanceof ApiError ? e : new ApiError(0, "network", String(e), null);
  const t = fieldTarget(err.field);
  let where = form.querySelector<HTMLElement>(".form-error-slot")!;
  const control = t ? form.querySelector<HTMLElement>(`[name="${t.control}"]`) : null;
  if (control) {
    control.classList.add("invalid");
    where = control.closest("label") ?? control;
  }
  let text = err.message;
  if (t && t.index !== null && overrideLines && t.control === "overrides") {
    text = `line ${overrideLines[t.index] + 1}: ${err.message}`;
  }
  const msg = h("div.field-error", { role: "alert", "data-field": err.field ?? "", "data-code": err.code }, err.field ? `${err.field}: ${text}` : text);
  where.after(msg);
}

function labelled(title: string, control: HTMLElement, hint?: string | HTMLElement): HTMLElement {
  const note = typeof hint === "string" ? h("small.muted", {}, hint) : (hint ?? null);
  return h("label", {}, h("span", {}, title), control, note);
}

/** A budget select, its hint, and an episodes field whose placeholder is the budget's episodes (blank: the budget's). */
function budgetControls(budgets: Budget[]): { select: HTMLSelectElement; hint: HTMLElement; episodes: HTMLInputElement } {
  const select = h("select", { name: "budget" }, budgets.map((b) => h("option", { value: b.name }, b.name)));
  const hint = h("small.muted", {});
  const episodes = h("input", { name: "episodes", value: "", inputmode: "numeric", size: 8 });
  const show = () => {
    const b = budgets.find((x) => x.name === select.value);
    hint.textContent = budgetHint(b);
    episodes.placeholder = b ? String(b.episodes) : "";
  };
  select.addEventListener("change", show);
  show();
  return { select, hint, episodes };
}

export function launchView(root: HTMLElement): () => void {
  let alive = true;
  let timer = 0;
  const runForm = h("form.card", { "data-testid": "run-form" });
  const batchForm = h("form.card", { "data-testid": "batch-form" });
  const queue = h("div.card", {});
  root.append(h("h1", {}, "Launch"), h("div.grid2", {}, runForm, batchForm), h("h2", {}, "Queue"), queue);

  async function setup(): Promise<void> {
    const [presets, sc, keys, budgets] = await Promise.all([
      get<Preset[]>("/presets"),
      get<Scenarios>("/scenarios"),
      get<ConfigKey[]>("/config/keys"),
      get<Budget[]>("/budgets"),
    ]);
    if (!alive) return;
    const datalist = h(
      "datalist",
      { id: "config-keys" },
      keys.map((k) => h("option", { value: `${k.key}=${String(k.default)}` }, `${k.meaning} (${k.allowed})`)),
    );
    const scaleOptions = sc.scenarios.map((s) => h("option", { value: s.name }, `${s.name} (${s.n} vs ${s.n})`));

    // One run.
    const method = h("select", { name: "method" }, presets.map((p) => h("option", { value: p.name }, p.name)));
    const presetInfo = h("small.muted", {});
    const describe = () => {
      const p = presets.find((x) => x.name === method.value);
      presetInfo.textContent = p ? `timing ${p.timing}, experience ${p.experience}, actor ${p.actor}, mixer ${p.mixer}` : "";
    };
    method.addEventListener("change", describe);
    describe();
    const scenario = h("input", { name: "scenario", list: "scales", value: sc.scenarios[0]?.name ?? "v4", size: 6 });
    const seed = h("input", { name: "seed", value: "0", inputmode: "numeric", size: 8 });
    const runBudget = budgetControls(budgets);
    const episodes = runBudget.episodes;
    const overrides = h("textarea", { name: "overrides", rows: 4, placeholder: "key=value, one per line (e.g. train.lr=0.0005)" });
    const oneKey = h("input", { list: "config-keys", placeholder: "add a config key…", size: 30 });
    oneKey.addEventListener("change", () => {
      if (!oneKey.value.includes("=")) return;
      overrides.value = `${overrides.value.trimEnd()}${overrides.value.trim() ? "\n" : ""}${oneKey.value}`;
      oneKey.value = "";
    });
    const result = h("p.result", {});
    fill(
      runForm,
      h("h2", {}, "Training run"),
      datalist,
      h("datalist", { id: "scales" }, scaleOptions),
      labelled("preset", method),
      presetInfo,
      labelled("scale", scenario, `v4, v8, v12 or vN up to v${sc.n_max}`),
      labelled("seed", seed),
      labelled("budget", runBudget.select, runBudget.hint),
      labelled("episodes", episodes, "blank: the budget's"),
      labelled("overrides", overrides),
      oneKey,
      h("div.form-error-slot", {}),
      h("button", { type: "submit" }, "Launch run"),
      result,
    );
    runForm.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const ov = parseOverrides(overrides.value);
      const body: Record<string, unknown> = {
        method: method.value,
        scenario: scenario.value.trim(),
        seed: intValue(seed.value) ?? seed.value,
        budget: runBudget.select.value,
      };
      if (episodes.value.trim()) body.episodes = intValue(episodes.value) ?? episodes.value;
      if (ov.values.length) body.overrides = ov.values;
      showError(runForm, null);
      result.textContent = "";
      try {
        const run = await post<Run>("/runs", body);
        navigate(`/runs?sort=-created_at#run-${run.id}`);
      } catch (e) {
        showError(runForm, e, ov.lines);
      }
    });

    // A batch grid.
    const checks = (name: string, values: string[], on: string[]) =>
      h(
        "div.checks",
        { name },
        values.map((v) => h("label.check", {}, h("input", { type: "checkbox", value: v, checked: on.includes(v) }), v)),
      );
    const methods = checks("methods", presets.map((p) => p.name), ["ours"]);
    const scales = checks("scenarios", sc.scenarios.map((s) => s.name), ["v4"]);
    const seeds = h("input", { name: "seeds", value: "3", inputmode: "numeric", size: 6 });
    const batchBudget = budgetControls(budgets);
    const bEpisodes = batchBudget.episodes;
    const bOverrides = h("textarea", { name: "overrides", rows: 2, placeholder: "key=value, one per line" });
    const cells = h("p.muted", {});
    const picked = (el: HTMLElement) => [...el.querySelectorAll<HTMLInputElement>("input:checked")].map((i) => i.value);
    const count = () => {
      const n = gridCells(picked(methods).length, picked(scales).length, intValue(seeds.value) ?? 0);
      cells.textContent = `${n} runs (methods x scales x seeds), each trained then evaluated, and a yardsticks job per scale`;
    };
    [methods, scales, seeds].forEach((el) => el.addEventListener("input", count));
    count();
    const bResult = h("p.result", {});
    fill(
      batchForm,
      h("h2", {}, "Batch grid"),
      labelled("methods", methods),
      labelled("scales", scales),
      labelled("seeds", seeds, "seeds 0..K-1 of every cell"),
      labelled("budget", batchBudget.select, batchBudget.hint),
      labelled("episodes", bEpisodes, "per cell; blank: the budget's"),
      labelled("overrides", bOverrides),
      cells,
      h("div.form-error-slot", {}),
      h("button", { type: "submit" }, "Launch batch"),
      bResult,
    );
    batchForm.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const ov = parseOverrides(bOverrides.value);
      const body: Record<string, unknown> = {
        methods: picked(methods),
        scenarios: picked(scales),
        seeds: intValue(seeds.value) ?? seeds.value,
        budget: batchBudget.select.value,
      };
      if (bEpisodes.value.trim()) body.episodes = intValue(bEpisodes.value) ?? bEpisodes.value;
      if (ov.values.length) body.overrides = ov.values;
      showError(batchForm, null);
      bResult.textContent = "";
      try {
        const b = await post<Batch>("/batches", body);
        fill(bResult, `Batch ${b.id}: ${b.runs.length} runs queued. `, h("a", { href: `/runs?batch=${b.id}` }, "See its runs"));
      } catch (e) {
        showError(batchForm, e, ov.lines);
      }
    });
  }

  async function refreshQueue(): Promise<void> {
    try {
      const q = await get<Queue>("/queue");
      if (!alive) return;
      fill(
        queue,
        h("p", {}, `${q.queued} queued, ${q.leased} running`),
        q.items.length
          ? h(
              "table",
              {},
              h("thead", {}, h("tr", {}, ["job", "kind", "run", "batch", "state", "priority"].map((t) => h("th", {}, t)))),
              h(
                "tbody",
                {},
                q.items.map((j) =>
                  h(
                    "tr",
                    {},
                    h("td", {}, j.job_id),
                    h("td", {}, j.kind),
                    h("td", {}, j.run_id ? h("a", { href: `/runs/${j.run_id}` }, `#${j.run_id}`) : ""),
                    h("td", {}, j.batch_id ?? ""),
                    h("td", {}, j.state),
                    h("td", {}, j.priority),
                  ),
                ),
              ),
            )
          : null,
      );
    } catch (e) {
      if (alive) queue.textContent = String(e);
    }
    if (alive) timer = window.setTimeout(() => void refreshQueue(), 2000);
  }

  void setup().catch((e) => showError(runForm, e));
  void refreshQueue();
  return () => {
    alive = false;
    window.clearTimeout(timer);
  };
}
