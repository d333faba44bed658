// The arena panel shared by the live view and the replay: the canvas, its toggles
// (labels, subgoal lines, attack sectors), the legend, and the Why panel of a clicked
// blue robot (its Q-value per macro-action at its latest decision, its attention as
// lines on the arena).

import type { Frame, GameConfig, GameMap, RobotFrame } from "../api";
import { fill, h } from "../dom";
import { recentShots } from "./events";
import { robotsAt } from "./interp";
import { ArenaRenderer, MACRO_COLOURS, TEAM } from "./renderer";
import { actionNames, lastDecision, MACRO_ACTIONS, qBars } from "./why";

export class ArenaPanel {
  readonly el: HTMLElement;
  readonly canvas = h("canvas.arena", { "data-testid": "arena" });
  private renderer: ArenaRenderer | null = null;
  private opts = { labels: true, subgoals: true, sectors: false };
  private selected: number | null = null;
  private robots: RobotFrame[] = [];
  private actions = MACRO_ACTIONS;
  private why = h("div.why", { "data-testid": "why" });
  private lastWhy = "";

  constructor() {
    const toggle = (key: keyof ArenaPanel["opts"], label: string) => {
      const c = h("input", { type: "checkbox", checked: this.opts[key] });
      c.addEventListener("change", () => (this.opts[key] = c.checked));
      return h("label.check", {}, c, label);
    };
    const legend = h(
      "div.legend",
      {},
      h("span", {}, h("i", { style: `background:${TEAM.blue}` }), "blue"),
      h("span", {}, h("i", { style: `background:${TEAM.red}` }), "red"),
      Object.entries(MACRO_COLOURS).map(([name, c]) => h("span", {}, h("i.ring", { style: `border-color:${c}` }), name)),
    );
    this.canvas.addEventListener("click", (e) => {
      if (!this.renderer) return;
      const r = this.canvas.getBoundingClientRect();
      const i = this.renderer.robotAt(this.robots, e.clientX - r.left, e.clientY - r.top);
      this.selected = i !== null && i < this.renderer.n ? i : null;
      this.lastWhy = "";
    });
    this.el = h(
      "div.arena-panel",
      {},
      h("div.arena-side", {}, h("div.toolbar", {}, toggle("labels", "labels"), toggle("subgoals", "subgoal lines"), toggle("sectors", "attack sectors"), legend), this.canvas),
      this.why,
    );
    fill(this.why, h("p.muted", {}, "Click a blue robot to see why it chose its macro-action."));
  }

  setup(map: GameMap, config: GameConfig, n: number, actions?: string[]): void {
    this.renderer = new ArenaRenderer(this.canvas, map, config, n);
    if (actions) this.actions = actions;
    this.selected = null;
  }

  get ready(): boolean {
    return this.renderer !== null;
  }

  /** Draws `frames` at fractional position `pos`. */
  draw(frames: Frame[], pos: number): void {
    if (!this.renderer || frames.length === 0) return;
    this.robots = robotsAt(frames, pos);
    const decided = this.selected === null ? null : lastDecision(frames, pos, this.selected);
    this.renderer.draw(this.robots, recentShots(frames, pos), {
      ...this.opts,
      selected: this.selected,
      attention: decided?.decision.attention ?? null,
    });
    this.canvas.dataset.frame = String(Math.floor(pos + 1e-9));
    this.showWhy(frames, decided);
  }

  private showWhy(frames: Frame[], decided: ReturnType<typeof lastDecision>): void {
    const key = `${this.selected}:${decided?.frame ?? -1}`;
    if (key === this.lastWhy) return;
    this.lastWhy = key;
    if (this.selected === null) {
      fill(this.why, h("p.muted", {}, "Click a blue robot to see why it chose its macro-action."));
      return;
    }
    const name = `B${this.selected}`;
    if (!decided) {
      const any = frames.some((f) => f.decisions?.length);
      fill(this.why, h("h3", {}, name), h("p.muted", {}, any ? "No decision yet in this episode." : "This episode carries no decisions (only a learned policy explains itself)."));
      return;
    }
    const { decision: d, frame } = decided;
    const names = actionNames(d.q.length, this.actions, d.agent, this.renderer?.n);
    const bars = qBars(d.q, d.avail);
    const att = d.attention;
    fill(
      this.why,
      h("h3", {}, `${name} at step ${frames[frame].step}`),
      h("p", {}, `chose `, h("b", {}, names[d.action] ?? String(d.action)), d.explored ? " (explored: epsilon-greedy)" : ""),
      d.avail.some((a) => !a) ? h("p.muted", {}, "greyed: not available here") : null,
      h(
        "div.qbars",
        { "data-testid": "qbars" },
        d.q.map((q, i) =>
          h(
            `div.qbar${d.avail[i] === false ? ".unavail" : ""}`,
            { title: d.avail[i] === false ? "not available at this decision point" : "" },
            h("span", {}, names[i]),
            h("div.track", {}, h("div", { style: `width:${(100 * bars[i]).toFixed(0)}%;background:${MACRO_COLOURS[names[i].split(" ")[0]] ?? "#94a3b8"}${d.avail[i] === false ? ";opacity:.3" : ""}` })),
            h("span.num", {}, d.avail[i] === false ? `(${q.toFixed(2)})` : q.toFixed(2)),
          ),
        ),
      ),
      att
        ? h(
            "p.small",
            {},
            `attention: ${att.memory === null ? "" : `memory ${att.memory.toFixed(2)}, `}${att.robots.length} robots (lines on the arena, opacity = weight)`,
          )
        : h("p.muted", {}, "no attention (MLP-GRU actor)"),
    );
  }
}
