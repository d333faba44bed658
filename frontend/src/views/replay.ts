// The replay player: a saved episode (GET /replays/{id}, the recording) in the same
// renderer as the live view, with play/pause, speed, a scrubbable timeline, step by
// step, and an event log (macro-action switches, launches, hits, kills) whose entries
// jump to their time.

import { ApiError, get, type Recording } from "../api";
import { ReplayClock } from "../arena/clock";
import { bindTransport } from "../arena/transport";
import { describe, eventAt, extractEvents, type EventKind } from "../arena/events";
import { ArenaPanel } from "../arena/panel";
import { fill, h } from "../dom";

const SPEEDS = [0.25, 0.5, 1, 2, 4, 8, 16];

export function replayView(root: HTMLElement, params: Record<string, string>): () => void {
  const id = Number(params.id);
  const title = h("h1", {}, `Replay #${id}`);
  const note = h("p.muted", {}, "Loading…");
  root.append(title, note);
  let raf = 0;
  let alive = true;
  let onKey: ((e: KeyboardEvent) => void) | null = null;

  const t0 = performance.now();
  get<Recording>(`/replays/${id}`)
    .then((rec) => {
      if (!alive) return;
      const loadMs = performance.now() - t0;
      const panel = new ArenaPanel();
      panel.setup(rec.map, rec.config, rec.n);
      const clock = new ReplayClock(rec.frames.length, rec.config.world.dt);
      const events = extractEvents(rec.frames);
      const shown: Record<EventKind, boolean> = { switch: true, launch: true, hit: true, kill: true };

      const play = h("button", { type: "button", "data-testid": "play" }, "play");
      const prev = h("button", { type: "button", title: "step back (←)" }, "◀ step");
      const next = h("button", { type: "button", title: "step on (→)" }, "step ▶");
      const speed = h("select", { "aria-label": "speed" }, SPEEDS.map((s) => h("option", { value: s }, `${s}x`)));
      speed.value = "1";
      const timeline = h("input.timeline", { type: "range", min: 0, max: clock.last, step: 1, value: 0, "aria-label": "timeline", "data-testid": "timeline" });
      const where = h("span.where", { "data-testid": "where" });
      const log = h("ol.events", { "data-testid": "events" });
      const filters = h(
        "div.filters",
        {},
        (Object.keys(shown) as EventKind[]).map((k) => {
          const c = h("input", { type: "checkbox", checked: true });
          c.addEventListener("change", () => {
            shown[k] = c.checked;
            renderLog();
          });
          return h("label.check", {}, c, k);
        }),
      );

      const renderLog = () =>
        fill(
          log,
          events.map((e, i) =>
            shown[e.kind]
              ? h(
                  `li.${e.kind}`,
                  {
                    "data-event": i,
                    "data-frame": e.frame,
                    onclick: () => {
                      clock.playing = false;
                      clock.seek(e.frame);
                    },
                  },
                  h("span.step", {}, rec.frames[e.frame].step),
                  describe(e, rec.n),
                )
              : null,
          ),
        );
      renderLog();

      onKey = bindTransport(clock, { play, prev, next, speed, timeline });
      document.addEventListener("keydown", onKey);

      title.textContent = `Replay #${id}: ${rec.scenario}, seed ${rec.seed}`;
      note.textContent = `${rec.n} blue vs ${rec.n} red on ${rec.map.name}, ${rec.frames.length - 1} steps, outcome ${rec.outcome ?? "none"}, ${events.length} events (loaded in ${loadMs.toFixed(0)} ms)`;
      root.append(
        h("div.controls", {}, play, prev, next, h("label", {}, "speed ", speed), where),
        timeline,
        h("div.with-log", {}, panel.el, h("div.log", {}, h("h3", {}, "Events"), filters, log)),
      );

      let last = performance.now();
      let shownFrame = -1;
      let current: Element | null = null;
      const loop = (now: number) => {
        clock.tick(now - last);
        last = now;
        panel.draw(rec.frames, clock.pos);
        // Time from the navigation's start to the first frame drawn (read by the browser test).
        if (!panel.canvas.dataset.firstFrameMs) panel.canvas.dataset.firstFrameMs = performance.now().toFixed(1);
        const f = clock.frame;
        if (f !== shownFrame) {
          shownFrame = f;
          if (document.activeElement !== timeline || clock.playing) timeline.value = String(f);
          where.textContent = `step ${rec.frames[f].step} / ${rec.frames[clock.last].step}`;
          const at = eventAt(events, f);
          current?.classList.remove("current");
          current = at >= 0 ? log.querySelector(`[data-event="${at}"]`) : null;
          current?.classList.add("current");
        }
        play.textContent = clock.playing ? "pause" : "play";
        raf = requestAnimationFrame(loop);
      };
      raf = requestAnimationFrame(loop);
    })
    .catch((e) => {
      note.textContent = e instanceof ApiError ? `${e.code}: ${e.message}` : String(e);
      note.className = "error";
    });

  return () => {
    alive = false;
    cancelAnimationFrame(raf);
    if (onKey) document.removeEventListener("keydown", onKey);
  };
}
