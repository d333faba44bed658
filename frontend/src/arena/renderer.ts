// The arena on a Canvas 2D: walls, robots coloured by team with heading and vitality
// bar, each blue robot's macro-action by colour and label and its subgoal line,
// launches and hits, attack sectors on demand, and a decision's attention as lines.
// One renderer serves the live view and the replay.

import type { Attention, GameConfig, GameMap, RobotFrame } from "../api";
import type { Shot } from "./events";
import { robotName } from "./events";

export const TEAM = { blue: "#3b82f6", red: "#ef4444" } as const;

/** A colour per macro-action, in the order of `hello.actions`. */
export const MACRO_COLOURS: Record<string, string> = {
  search: "#22c55e",
  escape: "#eab308",
  support: "#a855f7",
  chase: "#f97316",
};

export function macroColour(name: string): string {
  return MACRO_COLOURS[name] ?? "#94a3b8";
}

/** Margin around the arena, CSS pixels: room for the labels and vitality bars at the walls. */
export const PAD_CSS = 18;

export interface DrawOptions {
  sectors: boolean;
  labels: boolean;
  subgoals: boolean;
  /** A selected blue robot, drawn with a ring. */
  selected?: number | null;
  /** The selected robot's attention at its last decision: lines whose opacity is the weight. */
  attention?: Attention | null;
}

export class ArenaRenderer {
  private ctx: CanvasRenderingContext2D;
  private scale = 1;
  private ox = 0;
  private oy = 0;
  /** How many frames were drawn, and how many robots were alive in the last (for tests). */
  drawn = 0;

  constructor(
    readonly canvas: HTMLCanvasElement,
    readonly map: GameMap,
    readonly config: GameConfig,
    readonly n: number,
  ) {
    const ctx = canvas.getContext("2d");
    if (!ctx) throw new Error("no 2D canvas");
    this.ctx = ctx;
  }

  /** Matches the canvas's pixels to its size on screen; the arena keeps its aspect. */
  private fit(): void {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, this.canvas.clientWidth);
    const h = Math.round((w * this.map.height) / this.map.width);
    if (this.canvas.width !== Math.round(w * dpr) || this.canvas.height !== Math.round(h * dpr)) {
      this.canvas.width = Math.round(w * dpr);
      this.canvas.height = Math.round(h * dpr);
      this.canvas.style.height = `${h}px`;
    }
    const pad = PAD_CSS * dpr;
    this.scale = Math.min((this.canvas.width - 2 * pad) / this.map.width, (this.canvas.height - 2 * pad) / this.map.height);
    this.ox = this.canvas.width / 2;
    this.oy = this.canvas.height / 2;
  }

  /** Canvas pixel of a world point (y up). */
  px(x: number, y: number): [number, number] {
    return [this.ox + x * this.scale, this.oy - y * this.scale];
  }

  /** The robot nearest a point of the canvas in CSS pixels, within a few radii; or null. */
  robotAt(robots: RobotFrame[], cssX: number, cssY: number): number | null {
    const dpr = window.devicePixelRatio || 1;
    const wx = (cssX * dpr - this.ox) / this.scale;
    const wy = (this.oy - cssY * dpr) / this.scale;
    let best: number | null = null;
    let bestD = (this.config.robot.radius * 3) ** 2;
    robots.forEach((r, i) => {
      const d = (r.x - wx) ** 2 + (r.y - wy) ** 2;
      if (d < bestD) {
        bestD = d;
        best = i;
      }
    });
    return best;
  }

  draw(robots: RobotFrame[], shots: Shot[], opt: DrawOptions): void {
    this.fit();
    const { ctx, scale } = this;
    const dpr = window.devicePixelRatio || 1;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#0f172a";
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);

    // The arena and its walls.
    const [x0, y0] = this.px(-this.map.width / 2, this.map.height / 2);
    ctx.fillStyle = "#1e293b";
    ctx.fillRect(x0, y0, this.map.width * scale, this.map.height * scale);
    ctx.strokeStyle = "#cbd5e1";
    ctx.lineCap = "square";
    ctx.lineWidth = Math.max(1, this.map.wall_thickness * scale);
    ctx.strokeRect(x0, y0, this.map.width * scale, this.map.height * scale);
    ctx.beginPath();
    for (const [ax, ay, bx, by] of this.map.walls) {
      const [p, q] = this.px(ax, ay);
      const [r, s] = this.px(bx, by);
      ctx.moveTo(p, q);
      ctx.lineTo(r, s);
    }
    ctx.stroke();

    const rad = this.config.robot.radius * scale;
    const vmax = this.config.robot.vitality;

    // Attack sectors (rho_a, half-angle psi_a) of the living robots.
    if (opt.sectors) {
      const reach = this.config.combat.rho_a * scale;
      const half = this.config.combat.psi_a;
      robots.forEach((r, i) => {
        if (!r.alive) return;
        const [cx, cy] = this.px(r.x, r.y);
        ctx.beginPath();
        ctx.moveTo(cx, cy);
        // Canvas angles run clockwise (y down): negate the heading.
        ctx.arc(cx, cy, reach, -r.heading - half, -r.heading + half);
        ctx.closePath();
        ctx.fillStyle = i < this.n ? "rgba(59,130,246,0.08)" : "rgba(239,68,68,0.08)";
        ctx.fill();
      });
    }

    // Subgoal lines of the blue robots, in their macro-action's colour.
    if (opt.subgoals) {
      ctx.setLineDash([4 * dpr, 4 * dpr]);
      ctx.lineWidth = 1 * dpr;
      robots.forEach((r, i) => {
        if (i >= this.n || !r.alive) return;
        const [a, b] = this.px(r.x, r.y);
        const [c, d] = this.px(r.subgoal[0], r.subgoal[1]);
        ctx.strokeStyle = macroColour(r.macro_action);
        ctx.globalAlpha = 0.6;
        ctx.beginPath();
        ctx.moveTo(a, b);
        ctx.lineTo(c, d);
        ctx.stroke();
        ctx.globalAlpha = 1;
        ctx.strokeRect(c - 2 * dpr, d - 2 * dpr, 4 * dpr, 4 * dpr);
      });
      ctx.setLineDash([]);
    }

    // Attention of the selected robot: a line to each robot it weighed.
    if (opt.selected != null && opt.attention && robots[opt.selected]) {
      const me = robots[opt.selected];
      const [a, b] = this.px(me.x, me.y);
      ctx.lineWidth = 3 * dpr;
      for (const [j, w] of opt.attention.robots) {
        const other = robots[j];
        if (!other || j === opt.selected) continue;
        const [c, d] = this.px(other.x, other.y);
        ctx.strokeStyle = `rgba(250,250,250,${Math.min(1, Math.max(0.05, w))})`;
        ctx.beginPath();
        ctx.moveTo(a, b);
        ctx.lineTo(c, d);
        ctx.stroke();
      }
    }

    // Launches (a line shooter -> target) and hits (a burst at the target), fading.
    for (const s of shots) {
      const from = robots[s.from];
      const to = robots[s.to];
      if (!from || !to) continue;
      const [a, b] = this.px(from.x, from.y);
      const [c, d] = this.px(to.x, to.y);
      ctx.globalAlpha = s.fade;
      if (s.kind === "launch") {
        ctx.strokeStyle = s.from < this.n ? "#93c5fd" : "#fca5a5";
        ctx.lineWidth = 2 * dpr;
        ctx.beginPath();
        ctx.moveTo(a, b);
        ctx.lineTo(c, d);
        ctx.stroke();
      } else {
        ctx.strokeStyle = "#fde047";
        ctx.lineWidth = 2 * dpr;
        ctx.beginPath();
        ctx.arc(c, d, rad * (1.6 + (1 - s.fade)), 0, 2 * Math.PI);
        ctx.stroke();
      }
      ctx.globalAlpha = 1;
    }

    // The robots.
    let alive = 0;
    ctx.font = `${10 * dpr}px system-ui, sans-serif`;
    ctx.textAlign = "center";
    robots.forEach((r, i) => {
      const blue = i < this.n;
      const [cx, cy] = this.px(r.x, r.y);
      if (!r.alive) {
        ctx.strokeStyle = blue ? "rgba(59,130,246,0.5)" : "rgba(239,68,68,0.5)";
        ctx.lineWidth = 2 * dpr;
        ctx.beginPath();
        ctx.moveTo(cx - rad, cy - rad);
        ctx.lineTo(cx + rad, cy + rad);
        ctx.moveTo(cx + rad, cy - rad);
        ctx.lineTo(cx - rad, cy + rad);
        ctx.stroke();
        return;
      }
      alive++;
      ctx.fillStyle = blue ? TEAM.blue : TEAM.red;
      ctx.beginPath();
      ctx.arc(cx, cy, rad, 0, 2 * Math.PI);
      ctx.fill();
      if (blue) {
        ctx.strokeStyle = macroColour(r.macro_action);
        ctx.lineWidth = Math.max(2, rad * 0.45);
        ctx.beginPath();
        ctx.arc(cx, cy, rad * 1.35, 0, 2 * Math.PI);
        ctx.stroke();
      }
      if (opt.selected === i) {
        ctx.strokeStyle = "#f8fafc";
        ctx.lineWidth = 1.5 * dpr;
        ctx.beginPath();
        ctx.arc(cx, cy, rad * 2.1, 0, 2 * Math.PI);
        ctx.stroke();
      }
      // Heading.
      ctx.strokeStyle = "#f8fafc";
      ctx.lineWidth = Math.max(1.5, rad * 0.3);
      ctx.beginPath();
      ctx.moveTo(cx, cy);
      ctx.lineTo(cx + Math.cos(r.heading) * rad * 1.8, cy - Math.sin(r.heading) * rad * 1.8);
      ctx.stroke();
      // Vitality bar.
      const bw = rad * 2.4;
      const bh = Math.max(2, rad * 0.35);
      const bx = cx - bw / 2;
      const by = cy - rad * 1.9 - bh;
      ctx.fillStyle = "#334155";
      ctx.fillRect(bx, by, bw, bh);
      ctx.fillStyle = r.vitality * 2 > vmax ? "#4ade80" : r.vitality * 4 > vmax ? "#facc15" : "#f87171";
      ctx.fillRect(bx, by, (bw * Math.max(0, r.vitality)) / Math.max(1, vmax), bh);
      if (opt.labels) {
        ctx.fillStyle = "#e2e8f0";
        const text = blue ? `${robotName(i, this.n)} ${r.macro_action}` : robotName(i, this.n);
        ctx.fillText(text, cx, cy + rad * 1.4 + 11 * dpr);
      }
    });
    this.drawn++;
    this.canvas.dataset.robots = String(alive);
    this.canvas.dataset.drawn = String(this.drawn);
  }
}
