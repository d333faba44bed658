// Playback clocks in frame units (1 = one sim step): the replay's, which the player
// moves and scrubs, and the live view's, which trails the newest received frame by a
// small buffer so it always has a next frame to interpolate towards.

/** How far a clock moves in `ms` of wall time: `speed` sim seconds per second, `dt` s a step. */
export function framesIn(ms: number, speed: number, dt: number): number {
  return dt > 0 ? (ms / 1000) * (speed / dt) : 0;
}

/** A replay's clock: position, playing or not, and speed. */
export class ReplayClock {
  pos = 0;
  playing = false;
  speed = 1;

  constructor(
    readonly frames: number,
    readonly dt: number,
  ) {}

  get last(): number {
    return Math.max(0, this.frames - 1);
  }

  /** Advances by `ms` of wall time; stops at the last frame. */
  tick(ms: number): void {
    if (!this.playing) return;
    this.pos = Math.min(this.last, this.pos + framesIn(ms, this.speed, this.dt));
    if (this.pos >= this.last) this.playing = false;
  }

  seek(frame: number): void {
    this.pos = Math.min(this.last, Math.max(0, frame));
  }

  /** One frame on (or back), landing on a whole frame. */
  step(dir: 1 | -1): void {
    this.playing = false;
    const i = dir > 0 ? Math.floor(this.pos + 1e-9) + 1 : Math.ceil(this.pos - 1e-9) - 1;
    this.seek(i);
  }

  play(): void {
    if (this.pos >= this.last) this.pos = 0;
    this.playing = true;
  }

  /** The whole frame shown (the one the position is in). */
  get frame(): number {
    return Math.floor(this.pos + 1e-9);
  }
}

/**
 * The live clock's next position: it moves at `speed`, never past the newest frame
 * `latest`, and jumps to `latest - lag` when it has fallen more than `maxLag` frames
 * behind (a stalled tab, a burst of frames).
 */
export function advanceLive(
  pos: number,
  ms: number,
  speed: number,
  dt: number,
  latest: number,
  lag = 1,
  maxLag = 4,
): number {
  if (latest < 0) return 0;
  // Unpaced streams (speed 0) arrive as fast as the socket goes: show the newest.
  const rate = speed > 0 ? speed : 8;
  let p = pos + framesIn(ms, rate, dt);
  if (latest - p > maxLag) p = latest - lag;
  return Math.min(latest, Math.max(0, p));
}
