// The replay transport shared by the replay and side-by-side views: play/pause, step,
// speed and the timeline wired to a ReplayClock, and the keys (space, arrows) that
// drive it when focus is not in a field or a control that handles them itself.

import type { ReplayClock } from "./clock";

export interface TransportControls {
  play: HTMLElement;
  prev: HTMLElement;
  next: HTMLElement;
  speed: HTMLSelectElement;
  timeline: HTMLInputElement;
}

/** Wires the controls to `clock`; returns the keydown handler, to add to and later remove from the document. */
export function bindTransport(clock: ReplayClock, c: TransportControls): (e: KeyboardEvent) => void {
  c.play.addEventListener("click", () => (clock.playing ? (clock.playing = false) : clock.play()));
  c.prev.addEventListener("click", () => clock.step(-1));
  c.next.addEventListener("click", () => clock.step(1));
  c.speed.addEventListener("change", () => (clock.speed = Number(c.speed.value)));
  c.timeline.addEventListener("input", () => clock.seek(Number(c.timeline.value)));
  return (e: KeyboardEvent) => {
    // Keys typed into a field, or that a focused button or select handles itself, are theirs.
    const t = e.target as HTMLElement;
    if (["BUTTON", "SELECT", "TEXTAREA"].includes(t.tagName) || (t.tagName === "INPUT" && (t as HTMLInputElement).type !== "range")) return;
    if (e.key === " ") {
      e.preventDefault();
      c.play.click();
    } else if (e.key === "ArrowRight") {
      e.preventDefault();
      clock.step(1);
    } else if (e.key === "ArrowLeft") {
      e.preventDefault();
      clock.step(-1);
    }
  };
}
