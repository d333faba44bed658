// Client-side routes (history API; the server sends index.html for any of them):
// the pattern table and its matcher.

export type RouteName = "runs" | "launch" | "run" | "runLive" | "battles" | "battleLive" | "replays" | "replay" | "compare" | "sideBySide";

export const ROUTES: [RouteName, string][] = [
  ["runs", "/"],
  ["runs", "/runs"],
  ["launch", "/launch"],
  ["run", "/runs/:id"],
  ["runLive", "/runs/:id/live"],
  ["battles", "/battles"],
  ["battleLive", "/battles/:id/live"],
  ["replays", "/replays"],
  ["replay", "/replays/:id"],
  ["compare", "/compare"],
  ["sideBySide", "/side-by-side"],
];

export interface Match {
  name: RouteName;
  params: Record<string, string>;
}

/** The route of a path; `:id` segments take positive integers only. */
export function matchRoute(path: string): Match | null {
  const parts = path.replace(/\/+$/, "").split("/").filter(Boolean);
  for (const [name, pattern] of ROUTES) {
    const pp = pattern.split("/").filter(Boolean);
    if (pp.length !== parts.length) continue;
    const params: Record<string, string> = {};
    const ok = pp.every((p, i) => {
      if (p.startsWith(":")) {
        if (!/^[1-9][0-9]*$/.test(parts[i])) return false;
        params[p.slice(1)] = parts[i];
        return true;
      }
      return p === parts[i];
    });
    if (ok) return { name, params };
  }
  return null;
}

/** Goes to a path of the dashboard without reloading (main.ts renders on popstate). */
export function navigate(path: string): void {
  history.pushState(null, "", path);
  window.dispatchEvent(new PopStateEvent("popstate"));
}
