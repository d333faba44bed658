//! The live hub: for each source of battles (a run's job), the latest episode's frames,
//! serialised once and shared by every viewer, and the count of viewers, which the
//! job reads to decide whether to record. A viewer paces through its own copy of an
//! `Arc` and moves to the newest episode when it ends, so the server holds at most one
//! episode per source plus those viewers are still watching, whatever their number or
//! speed; nothing is queued per client.

use axum::extract::ws::Utf8Bytes;
use serde_json::json;
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use swarm_sim::record::Recording;
use tokio::sync::watch;

/// One played episode, ready to send: every frame as a JSON object's tail (after its
/// `t_ms`), so a viewer only prepends the time at which it sends it.
pub struct EpisodeFrames {
    pub episode: u64,
    pub header: Utf8Bytes,
    /// `"step":...,"robots":...}` of each frame.
    pub frames: Vec<String>,
    pub end: Utf8Bytes,
}

impl EpisodeFrames {
    pub fn new(episode: u64, kind: &'static str, ret: f32, rec: &Recording) -> Self {
        let header = json!({"type": "episode", "episode": episode, "kind": kind, "seed": rec.seed});
        let frames = rec
            .frames
            .iter()
            .map(|f| {
                let body = serde_json::to_string(f).expect("a frame serialises");
                // `{...}` -> `...}`: the message prefix supplies the opening brace.
                body[1..].to_string()
            })
            .collect();
        let outcome = rec.outcome.map(|o| o.name()).unwrap_or("none");
        let end = json!({"type": "episode_end", "episode": episode, "outcome": outcome,
                         "return": ret, "steps": rec.frames.len().saturating_sub(1)});
        EpisodeFrames {
            episode,
            header: header.to_string().into(),
            frames,
            end: end.to_string().into(),
        }
    }

    /// Frame `i` as a message sent at `t_ms`.
    pub fn frame(&self, i: usize, t_ms: u128) -> Utf8Bytes {
        let tail = &self.frames[i];
        let sep = if tail.starts_with('}') { "" } else { "," };
        format!(
            "{{\"type\":\"frame\",\"episode\":{},\"t_ms\":{t_ms}{sep}{tail}",
            self.episode
        )
        .into()
    }
}

/// One source's state.
pub struct Source {
    pub latest: watch::Sender<Option<Arc<EpisodeFrames>>>,
    viewers: AtomicUsize,
}

impl Source {
    pub fn viewers(&self) -> usize {
        self.viewers.load(Ordering::Relaxed)
    }

    pub fn publish(&self, frames: EpisodeFrames) {
        self.latest.send_replace(Some(Arc::new(frames)));
    }
}

/// A viewer's presence: counted while it lives.
pub struct Viewer(Arc<Source>);

impl Viewer {
    pub fn source(&self) -> &Arc<Source> {
        &self.0
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        self.0.viewers.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Every live source of this process, by (kind, id).
#[derive(Default)]
pub struct Hub {
    sources: Mutex<HashMap<(&'static str, i64), Arc<Source>>>,
}

impl Hub {
    pub fn source(&self, kind: &'static str, id: i64) -> Arc<Source> {
        let mut map = self.sources.lock().expect("the hub lock is never poisoned");
        map.entry((kind, id))
            .or_insert_with(|| {
                Arc::new(Source {
                    latest: watch::channel(None).0,
                    viewers: AtomicUsize::new(0),
                })
            })
            .clone()
    }

    pub fn watch(&self, kind: &'static str, id: i64) -> Viewer {
        let s = self.source(kind, id);
        s.viewers.fetch_add(1, Ordering::Relaxed);
        Viewer(s)
    }

    /// Forgets a source (its run was deleted); viewers keep their copy until they go.
    pub fn remove(&self, kind: &'static str, id: i64) {
        if let Ok(mut map) = self.sources.lock() {
            map.remove(&(kind, id));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viewers_are_counted_while_they_live() {
        let hub = Hub::default();
        let a = hub.watch("run", 1);
        let b = hub.watch("run", 1);
        assert_eq!(hub.source("run", 1).viewers(), 2);
        drop(a);
        assert_eq!(hub.source("run", 1).viewers(), 1);
        drop(b);
        assert_eq!(hub.source("run", 1).viewers(), 0);
        assert_eq!(hub.source("run", 2).viewers(), 0);
    }
}
