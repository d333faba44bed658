// The live battle view of a run (its episode in progress) or of a battle, over
// /ws/{runs|battles}/{id}/live: frames arrive at sim rate times the speed and are drawn
// at the display's rate (requestAnimationFrame), interpolated between sim frames; the
// episode's events are logged as they happen.

import { wsUrl, type Frame, type GameConfig, type GameMap } from "../api";
import { advanceLive } from "../arena/clock";
import { describe, eventsBetween, type ArenaEvent } from "../arena/events";
import { ArenaPanel } from "../arena/panel";
import { fill, h } from "../dom";

type Message =
  | { type: "hello"; source: { kind: string; id: number }; scenario: string; n: number; dt: number; actions: string[]; config: GameConfig; map: GameMap; speed: number }
  | { type: "episode"; episode: number; kind: string; seed: number; skipped: number }
  | ({ type: "frame"; episode: number; t_ms: number } & Frame)
  | { type: "episode_end"; episode: number; outcome: string; return: number; steps: number }
  | { type: "idle"; status: string }
  | { type: "closed"; reason: string }
  | { type: "error"; error: { code: string; message: string } };

const SPEEDS = [0.25, 0.5, 1, 2, 4, 8, 16];

export function liveView(root: HTMLElement, source: { kind: "run" | "battle"; id: number }): () => void {
  const panel = new ArenaPanel();
  const state = h("p.state", { "data-testid": "live-state" }, "connecting…");
  const info = h("p.muted", {});
  const log = h("ol.events", { "data-testid": "events" });
  const speed = h("select", { "aria-label": "speed" }, SPEEDS.map((s) => h("option", { value: s }, `${s}x`)));
  speed.value = "1";
  const latest = h("button", { type: "button", title: "jump to the newest episode" }, "latest episode");
  const back = source.kind === "run" ? h("a", { href: `/runs/${source.id}` }, `run #${source.id}`) : h("a", { href: "/battles" }, "battles");
  root.append(
    h("h1", {}, `Live: ${source.kind} #${source.id}`),
    h("div.controls", {}, back, h("label", {}, "speed ", speed), latest, state),
    info,
    h("div.with-log", {}, panel.el, h("div.log", {}, h("h3", {}, "Events"), log)),
  );

  let frames: Frame[] = [];
  let pos = 0;
  let dt = 0.1;
  let n = 0;
  let rate = 1;
  let raf = 0;
  let last = performance.now();
  let closed = false;
  const ws = new WebSocket(wsUrl(`/ws/${source.kind}s/${source.id}/live?speed=1`));

  const logEvents = (evs: ArenaEvent[]) => {
    for (const e of evs) {
      log.prepend(h(`li.${e.kind}`, {}, h("span.step", {}, e.step), describe(e, n)));
    }
    while (log.children.length > 300) log.lastElementChild?.remove();
  };

  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data as string) as Message;
    switch (m.type) {
      case "hello":
        dt = m.dt;
        n = m.n;
        panel.setup(m.map, m.config, m.n, m.actions);
        info.textContent = `${m.scenario}: ${m.n} blue vs ${m.n} red on ${m.map.name}`;
        break;
      case "episode":
        frames = [];
        pos = 0;
        fill(log);
        state.textContent = `episode ${m.episode} (${m.kind}, seed ${m.seed})${m.skipped ? `, ${m.skipped} skipped` : ""}`;
        break;
      case "frame": {
        const { type: _t, episode: _e, t_ms: _ms, ...frame } = m;
        frames.push(frame);
        logEvents(eventsBetween(frames[frames.length - 2], frame, frames.length - 1));
        break;
      }
      case "episode_end":
        state.textContent = `episode ${m.episode}: ${m.outcome}, return ${m.return.toFixed(1)}, ${m.steps} steps`;
        break;
      case "idle":
        state.textContent = `waiting: the ${source.kind} is ${m.status}`;
        break;
      case "closed":
        closed = true;
        state.textContent = `ended: ${m.reason}`;
        break;
      case "error":
        state.textContent = `error: ${m.error.message}`;
        break;
    }
  };
  ws.onclose = () => {
    if (!closed) state.textContent = `${state.textContent} (disconnected)`;
  };
  speed.addEventListener("change", () => {
    rate = Number(speed.value);
    if (ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify({ type: "speed", value: rate }));
  });
  latest.addEventListener("click", () => {
    if (ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify({ type: "latest" }));
  });

  const loop = (now: number) => {
    pos = advanceLive(pos, now - last, rate, dt, frames.length - 1);
    last = now;
    panel.draw(frames, pos);
    raf = requestAnimationFrame(loop);
  };
  raf = requestAnimationFrame(loop);

  return () => {
    cancelAnimationFrame(raf);
    ws.onclose = null;
    ws.close();
  };
}
