// The server's REST API under /api/v1 and its WebSockets: the types of what it sends
// (mirrors of backend/src/store/*.rs and sim/src/record.rs) and a fetch wrapper that
// turns every `{"error":{"code","message","field"}}` into an ApiError.

export interface Run {
  id: number;
  method: string;
  scenario: string;
  n: number;
  seed: number;
  profile: string;
  overrides: string[];
  status: string;
  episodes: number;
  episodes_done: number;
  origin: string;
  batch_id: number | null;
  train_seconds: number;
  env_steps: number;
  return_recent: number | null;
  win_rate: number | null;
  win_rate_episode: number | null;
  checkpoint_episode: number | null;
  stop_requested: boolean;
  stop_reason: string | null;
  error: string | null;
  attempts: number;
  /** Its training schedule and limits; null for runs stored before budgets existed (`paper`). */
  budget: RunBudget | null;
  replay_every: number;
  device: string;
  worker: string | null;
  created_at: number;
  updated_at: number;
  started_at: number | null;
  finished_at: number | null;
}

export interface RunBudget {
  name?: string;
  seconds?: number;
  env_steps?: number;
}

/** A training schedule of `GET /budgets`: the values its file sets (`train.` and game keys) and the episodes it resolves to. */
export interface Budget {
  name: string;
  description: string;
  sets: Record<string, unknown>;
  episodes: number;
}

export interface Page<T> {
  items: T[];
  total: number;
  limit: number;
  offset: number;
}

export interface Preset {
  name: string;
  timing: string;
  experience: string;
  actor: string;
  mixer: string;
}

export interface Scenarios {
  scenarios: { name: string; n: number; map: string }[];
  pattern: string;
  n_max: number;
}

export interface ConfigKey {
  key: string;
  config: string;
  default: unknown;
  allowed: string;
  meaning: string;
}

export interface Battle {
  id: number;
  scenario: string;
  blue: string;
  run_id: number | null;
  seed: number;
  episodes: number;
  episodes_done: number;
  pace: boolean;
  status: string;
  error: string | null;
  created_at: number;
  finished_at: number | null;
}

export interface Batch {
  id: number;
  status: string;
  cells: number;
  cells_done: number;
  runs: number[];
}

export interface ReplayInfo {
  id: number;
  kind: string;
  run_id: number | null;
  evaluation_id: number | null;
  battle_id: number | null;
  episode: number;
  seed: number;
  scenario: string;
  n: number;
  steps: number;
  outcome: string;
  raw_bytes: number;
  stored_bytes: number;
  created_at: number;
}

/** A robot after a step: `sim::record::RobotFrame`. */
export interface RobotFrame {
  x: number;
  y: number;
  heading: number;
  vitality: number;
  alive: boolean;
  reload: number;
  macro_action: string;
  subgoal: [number, number];
}

export interface Attention {
  memory: number | null;
  robots: [number, number][];
}

/** A blue agent's decision at a frame: its action, Q per action and attention. */
export interface Decision {
  agent: number;
  action: number;
  explored?: boolean;
  q: number[];
  avail: boolean[];
  attention: Attention | null;
}

/** The state after a step; robots are blue `0..n`, red `n..2n`. */
export interface Frame {
  step: number;
  robots: RobotFrame[];
  launches: [number, number][];
  hits: [number, number][];
  decisions?: Decision[];
}

export interface GameMap {
  name: string;
  width: number;
  height: number;
  wall_thickness: number;
  walls: [number, number, number, number][];
}

/** The parts of `GameConfig` the dashboard reads. */
export interface GameConfig {
  world: { dt: number; episode_steps: number };
  robot: { radius: number; vitality: number };
  combat: { rho_a: number; psi_a: number };
}

export interface Recording {
  version: number;
  scenario: string;
  n: number;
  seed: number;
  config: GameConfig;
  map: GameMap;
  frames: Frame[];
  outcome: string | null;
}

export interface Curve {
  run_id: number;
  episodes_done: number;
  downsample: string;
  series: Record<string, { episode: number[]; value: number[] }>;
}

/** One training episode's row, as `/ws/runs/{id}` sends it. */
export interface EpisodeRow {
  episode: number;
  return: number;
  outcome: string;
  epsilon: number;
  loss: number | null;
  decisions: number;
  seconds: number;
}

export interface Queue {
  queued: number;
  leased: number;
  items: { job_id: number; kind: string; run_id: number | null; batch_id: number | null; state: string; priority: number }[];
}

/** An error answer of the API. */
export class ApiError extends Error {
  constructor(
    readonly status: number,
    readonly code: string,
    message: string,
    readonly field: string | null,
  ) {
    super(message);
  }
}

async function answer<T>(resp: Response): Promise<T> {
  const text = await resp.text();
  let body: unknown = null;
  try {
    body = text ? JSON.parse(text) : null;
  } catch {
    body = null;
  }
  if (!resp.ok) {
    const e = (body as { error?: { code: string; message: string; field: string | null } } | null)?.error;
    throw new ApiError(resp.status, e?.code ?? "http", e?.message ?? `${resp.status} ${resp.statusText}`, e?.field ?? null);
  }
  return body as T;
}

export async function get<T>(path: string): Promise<T> {
  return answer<T>(await fetch(`/api/v1${path}`, { headers: { accept: "application/json" } }));
}

export async function post<T>(path: string, body: unknown): Promise<T> {
  const resp = await fetch(`/api/v1${path}`, {
    method: "POST",
    headers: { "content-type": "application/json", accept: "application/json" },
    body: JSON.stringify(body),
  });
  return answer<T>(resp);
}

/** The URL of a WebSocket of this server. */
export function wsUrl(path: string): string {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  return `${proto}//${location.host}${path}`;
}
