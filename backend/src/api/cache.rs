//! A short-lived cache of list responses (the runs table that every open dashboard
//! polls). An entry is valid while no run changed since it was read: every commit of
//! this process bumps a version (the run events), and an entry also expires after a
//! second, which bounds how stale it can be when another process (a CLI run, a remote
//! worker) wrote to the store.

use axum::body::Bytes;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How long an entry lives at most.
pub const TTL: Duration = Duration::from_secs(1);
/// Entries at most (the map is cleared when full: keys are query strings).
const MAX_ENTRIES: usize = 256;

#[derive(Default)]
pub struct ListCache {
    version: AtomicU64,
    entries: Mutex<HashMap<String, (u64, Instant, Bytes)>>,
}

impl ListCache {
    /// Something changed: every entry read before is stale.
    pub fn invalidate(&self) {
        self.version.fetch_add(1, Ordering::SeqCst);
    }

    /// The version to tag a read with; take it before reading the store.
    pub fn version(&self) -> u64 {
        self.version.load(Ordering::SeqCst)
    }

    pub fn get(&self, key: &str) -> Option<Bytes> {
        let now = self.version();
        let entries = self.entries.lock().ok()?;
        let (v, at, body) = entries.get(key)?;
        (*v == now && at.elapsed() < TTL).then(|| body.clone())
    }

    pub fn put(&self, key: String, version: u64, body: Bytes) {
        if let Ok(mut entries) = self.entries.lock() {
            if entries.len() >= MAX_ENTRIES {
                entries.clear();
            }
            entries.insert(key, (version, Instant::now(), body));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_change_or_a_second_makes_an_entry_stale() {
        let c = ListCache::default();
        let v = c.version();
        c.put("a".into(), v, Bytes::from_static(b"x"));
        assert_eq!(c.get("a").as_deref(), Some(&b"x"[..]));
        assert!(c.get("b").is_none());
        c.invalidate();
        assert!(c.get("a").is_none(), "a run changed since the read");
        // A read that started before a change is stale as soon as it is stored.
        c.put("a".into(), v, Bytes::from_static(b"y"));
        assert!(c.get("a").is_none());
        let c = ListCache::default();
        c.put("a".into(), c.version(), Bytes::from_static(b"x"));
        std::thread::sleep(TTL + Duration::from_millis(10));
        assert!(c.get("a").is_none(), "expired");
    }
}
