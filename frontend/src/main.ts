// The dashboard's entry: the client-side router (history API), the navigation bar,
// and the server's health in the corner. Each view draws into #app and returns what
// stops it (timers, sockets, animation frames) when another view takes over.

import "./style.css";
import { get } from "./api";
import { h } from "./dom";
import { matchRoute, navigate, type RouteName } from "./router";
import { runsView } from "./views/runs";
import { launchView } from "./views/launch";
import { battlesView } from "./views/battles";
import { replaysView } from "./views/replays";
import { liveView } from "./views/live";
import { replayView } from "./views/replay";
import { runView } from "./views/run";
import { compareView } from "./views/compare";
import { sideBySideView } from "./views/sideBySide";

export type Cleanup = () => void;
export type View = (root: HTMLElement, params: Record<string, string>) => Cleanup | void;

const VIEWS: Record<RouteName, View> = {
  runs: runsView,
  launch: launchView,
  run: runView,
  runLive: (root, p) => liveView(root, { kind: "run", id: Number(p.id) }),
  battles: battlesView,
  battleLive: (root, p) => liveView(root, { kind: "battle", id: Number(p.id) }),
  replays: replaysView,
  replay: replayView,
  compare: compareView,
  sideBySide: sideBySideView,
};

const NAV: Partial<Record<RouteName, string>> = {
  runs: "runs",
  run: "runs",
  runLive: "runs",
  launch: "launch",
  battles: "battles",
  battleLive: "battles",
  replays: "replays",
  replay: "replays",
  compare: "compare",
  sideBySide: "sideBySide",
};

let stop: Cleanup | void;

function render(): void {
  if (stop) stop();
  stop = undefined;
  const root = document.getElementById("app")!;
  root.replaceChildren();
  const m = matchRoute(location.pathname);
  document.querySelectorAll<HTMLAnchorElement>("nav a").forEach((a) => {
    a.classList.toggle("active", !!m && a.dataset.nav === NAV[m.name]);
  });
  if (!m) {
    root.append(h("p.error", {}, `No page at ${location.pathname}.`), h("a", { href: "/runs" }, "Runs"));
    return;
  }
  stop = VIEWS[m.name](root, m.params);
}


document.addEventListener("click", (e) => {
  const a = (e.target as Element).closest?.("a");
  if (!a || e.defaultPrevented || e.button !== 0 || e.metaKey || e.ctrlKey || e.shiftKey) return;
  const href = a.getAttribute("href");
  if (!href || !href.startsWith("/") || a.target || a.hasAttribute("download") || href.startsWith("/api/")) return;
  e.preventDefault();
  navigate(href);
});
window.addEventListener("popstate", render);

async function health(): Promise<void> {
  const el = document.getElementById("health")!;
  try {
    const hl = await get<{ status: string; version: string; store: string; workers: number }>("/health");
    el.textContent = `${hl.status} · v${hl.version} · ${hl.store} · ${hl.workers} workers`;
  } catch (e) {
    el.textContent = `server: ${(e as Error).message}`;
  }
}

render();
void health();
