// Side by side: two policies (two runs' latest policies, or a run and a yardstick) on
// the same scale and seed. The view starts one unpaced 1-episode battle per policy
// (POST /battles), waits for their replays, and plays both recordings in two arenas
// under one clock: one timeline, play/pause, speed and step for both.

import { ApiError, get, post, type Battle, type Page, type Recording, type ReplayInfo, type Scenarios } from "../api";
import { ReplayClock } from "../arena/clock";
import { bindTransport } from "../arena/transport";
import { ArenaPanel } from "../arena/panel";
import { fill, h } from "../dom";
import { intValue } from "../launchForm";

const YARDSTICKS = ["expert", "rule", "chase", "random"];
const SPEEDS = [0.25, 0.5, 1, 2, 4, 8, 16];

/** A policy as the form takes it: a yardstick's name or `run:ID`. */
function blueOf(v: string): string | { run: number } | null {
  if (YARDSTICKS.includes(v)) return v;
  const m = /^run:([1-9][0-9]*)$/.exec(v.trim());
  return m ? { run: Number(m[1]) } : null;
}

function nameOf(b: Battle): string {
  return b.run_id ? `run #${b.run_id}` : b.blue;
}

export function sideBySideView(root: HTMLElement): () => void {
  let alive = true;
  let raf = 0;
  let onKey: ((e: KeyboardEvent) => void) | null = null;
  const q = new URLSearchParams(location.search);
  const form = h("form.card", { "data-testid": "sbs-form" });
  const note = h("p.muted", { "data-testid": "sbs-note" });
  const stage = h("div", { "data-testid": "sbs-stage" });
  root.append(h("h1", {}, "Side by side"), form, note, stage);

  async function setup(): Promise<void> {
    const sc = await get<Scenarios>("/scenarios");
    if (!alive) return;
    const policy = (name: string, value: string) =>
      h("input", { name, value, list: "sbs-policies", size: 10, placeholder: "expert or run:12", "aria-label": name });
    const a = policy("a", q.get("a") ?? "expert");
    const b = policy("b", q.get("b") ?? "rule");
    const scenario = h("input", { name: "scenario", list: "sbs-scales", value: q.get("scenario") ?? "v4", size: 6 });
    const seed = h("input", { name: "seed", value: q.get("seed") ?? "0", inputmode: "numeric", size: 8 });
    const slot = h("div", {});
    fill(
      form,
      h("datalist", { id: "sbs-scales" }, sc.scenarios.map((s) => h("option", { value: s.name }))),
      h("datalist", { id: "sbs-policies" }, YARDSTICKS.map((y) => h("option", { value: y }))),
      h(
        "div.row",
        {},
        h("label", {}, h("span", {}, "left"), a),
        h("label", {}, h("span", {}, "right"), b),
        h("label", {}, h("span", {}, "scale"), scenario),
        h("label", {}, h("span", {}, "seed"), seed),
        h("button", { type: "submit" }, "Play both"),
      ),
      h("p.small.muted", {}, "A policy is a yardstick (expert, rule, chase, random) or run:ID for a run's latest policy. Each plays one episode of the same layout and seed."),
      slot,
    );
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      form.querySelectorAll(".field-error").forEach((el) => el.remove());
      const blues = [blueOf(a.value), blueOf(b.value)];
      const bad = blues.findIndex((x) => x === null);
      if (bad >= 0) {
        slot.append(h("div.field-error", { role: "alert" }, `${bad ? "right" : "left"}: a yardstick (${YARDSTICKS.join(", ")}) or run:ID`));
        return;
      }
      try {
        const s = intValue(seed.value) ?? seed.value;
        const battles = await Promise.all(blues.map((blue) => post<Battle>("/battles", { scenario: scenario.value.trim(), blue, seed: s, episodes: 1, pace: false })));
        history.replaceState(null, "", `/side-by-side?${new URLSearchParams({ a: a.value, b: b.value, scenario: scenario.value.trim(), seed: seed.value, battles: battles.map((x) => x.id).join(",") })}`);
        void play(battles.map((x) => x.id));
      } catch (e) {
        const err = e instanceof ApiError ? e : null;
        slot.append(h("div.field-error", { role: "alert" }, err?.field ? `${err.field}: ${err.message}` : String((e as Error).message)));
      }
    });
  }

  /** Waits for a battle to finish and returns it with its replay's recording. */
  async function recordingOf(id: number): Promise<{ battle: Battle; rec: Recording }> {
    for (;;) {
      const battle = await get<Battle>(`/battles/${id}`);
      if (battle.status === "failed") throw new Error(`battle #${id} failed: ${battle.error ?? "no reason"}`);
      if (battle.status !== "queued" && battle.status !== "running") {
        const list = await get<Page<ReplayInfo>>(`/replays?battle=${id}`);
        if (!list.items.length) throw new Error(`battle #${id} is ${battle.status} with no replay`);
        return { battle, rec: await get<Recording>(`/replays/${list.items[0].id}`) };
      }
      if (!alive) throw new Error("left");
      await new Promise((r) => setTimeout(r, 250));
    }
  }

  async function play(ids: number[]): Promise<void> {
    cancelAnimationFrame(raf);
    if (onKey) document.removeEventListener("keydown", onKey);
    fill(stage);
    note.textContent = `Playing battles ${ids.map((i) => `#${i}`).join(" and ")}…`;
    let both: { battle: Battle; rec: Recording }[];
    try {
      both = await Promise.all(ids.map(recordingOf));
    } catch (e) {
      if (!alive) return;
      note.textContent = e instanceof ApiError ? `${e.code}: ${e.message}` : String((e as Error).message);
      note.className = "error";
      return;
    }
    if (!alive) return;
    note.className = "muted";
    const [l, r] = both;
    const same = l.rec.scenario === r.rec.scenario && l.rec.seed === r.rec.seed && JSON.stringify(l.rec.frames[0]?.robots.map((x) => [x.x, x.y])) === JSON.stringify(r.rec.frames[0]?.robots.map((x) => [x.x, x.y]));
    note.textContent = `${l.rec.scenario}, seed ${l.rec.seed}: ${same ? "the same layout and start" : "different starts (check the seeds)"}.`;
    const frames = Math.max(l.rec.frames.length, r.rec.frames.length);
    const clock = new ReplayClock(frames, l.rec.config.world.dt);
    const sides = both.map(({ battle, rec }, i) => {
      const panel = new ArenaPanel();
      panel.setup(rec.map, rec.config, rec.n);
      panel.canvas.dataset.side = i ? "right" : "left";
      const where = h("span.where", { "data-testid": `where-${i ? "right" : "left"}` });
      const head = h("h3", {}, `${nameOf(battle)} · battle #${battle.id} · ${rec.frames.length - 1} steps, ${rec.outcome ?? "no outcome"}`);
      return { battle, rec, panel, where, el: h("div.sbs-side", { "data-side": i ? "right" : "left" }, head, where, panel.el) };
    });
    const playBtn = h("button", { type: "button", "data-testid": "play" }, "play");
    const prev = h("button", { type: "button", title: "step back (←)" }, "◀ step");
    const next = h("button", { type: "button", title: "step on (→)" }, "step ▶");
    const speed = h("select", { "aria-label": "speed" }, SPEEDS.map((s) => h("option", { value: s }, `${s}x`)));
    speed.value = "1";
    const timeline = h("input.timeline", { type: "range", min: 0, max: clock.last, step: 1, value: 0, "aria-label": "timeline", "data-testid": "timeline" });
    const where = h("span.where", { "data-testid": "where" });
    onKey = bindTransport(clock, { play: playBtn, prev, next, speed, timeline });
    document.addEventListener("keydown", onKey);
    fill(stage, h("div.controls", {}, playBtn, prev, next, h("label", {}, "speed ", speed), where), timeline, h("div.sbs", {}, sides.map((s) => s.el)));

    let last = performance.now();
    let shown = -1;
    const loop = (now: number) => {
      clock.tick(now - last);
      last = now;
      // An episode that ended earlier holds its last frame.
      for (const s of sides) s.panel.draw(s.rec.frames, Math.min(clock.pos, s.rec.frames.length - 1));
      const f = clock.frame;
      if (f !== shown) {
        shown = f;
        if (document.activeElement !== timeline || clock.playing) timeline.value = String(f);
        where.textContent = `step ${f} / ${clock.last}`;
        for (const s of sides) {
          const i = Math.min(f, s.rec.frames.length - 1);
          s.where.textContent = `step ${s.rec.frames[i].step}${f > i ? " (ended)" : ""}`;
        }
      }
      playBtn.textContent = clock.playing ? "pause" : "play";
      raf = requestAnimationFrame(loop);
    };
    raf = requestAnimationFrame(loop);
  }

  void setup().catch((e) => (note.textContent = String(e)));
  const given = (q.get("battles") ?? "").split(",").filter((s) => /^[1-9][0-9]*$/.test(s)).map(Number);
  if (given.length === 2) void play(given);
  return () => {
    alive = false;
    cancelAnimationFrame(raf);
    if (onKey) document.removeEventListener("keydown", onKey);
  };
}
