//! Frames for the review, on demand and ahead of need: the frame asked for is decoded at once
//! (or found in the cache), while a second decoder on its own thread fills the cache with the
//! frames just before the cursor, so stepping backwards through H.264 never waits for a seek.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};

use image::RgbaImage;

use crate::pipeline::PipelineError;
use crate::pipeline::video::FrameReader;

/// Frames kept around the cursor (640×480 RGBA is 1.2 MB each).
const KEEP: u64 = 64;
/// How far behind the cursor the prefetcher keeps the cache full.
const BEHIND: u64 = 40;

type Cache = Arc<Mutex<BTreeMap<u64, Arc<RgbaImage>>>>;

/// The review's frames.
pub struct Frames {
    reader: FrameReader,
    cache: Cache,
    hint: Sender<u64>,
}

impl Frames {
    pub fn open(path: &Path) -> Result<Self, PipelineError> {
        let reader = FrameReader::open(path)?;
        let cache: Cache = Arc::default();
        let (hint, hints) = channel();
        if let Ok(ahead) = FrameReader::open(path) {
            let cache = cache.clone();
            std::thread::spawn(move || prefetch(ahead, &cache, &hints));
        }
        Ok(Self {
            reader,
            cache,
            hint,
        })
    }

    /// Frame `index`, from the cache or decoded now.
    pub fn frame(&mut self, index: u64) -> Result<Arc<RgbaImage>, PipelineError> {
        let cached = lock(&self.cache).get(&index).cloned();
        let img = if let Some(img) = cached {
            img
        } else {
            let img = self.reader.frame(index)?;
            keep(&self.cache, index, img.clone());
            img
        };
        let _ = self.hint.send(index);
        Ok(img)
    }
}

fn lock(c: &Cache) -> std::sync::MutexGuard<'_, BTreeMap<u64, Arc<RgbaImage>>> {
    c.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Adds a frame, dropping the ones farthest from it.
fn keep(c: &Cache, index: u64, img: Arc<RgbaImage>) {
    let mut m = lock(c);
    m.insert(index, img);
    while m.len() as u64 > KEEP {
        let (lo, hi) = (
            *m.keys().next().expect("full"),
            *m.keys().next_back().expect("full"),
        );
        let far = if index - lo.min(index) > hi.max(index) - index {
            lo
        } else {
            hi
        };
        m.remove(&far);
    }
}

/// Keeps the `BEHIND` frames before the latest cursor cached, giving way to a newer cursor.
fn prefetch(mut reader: FrameReader, cache: &Cache, hints: &Receiver<u64>) {
    while let Ok(at) = hints.recv() {
        let at = hints.try_iter().last().unwrap_or(at);
        let from = at.saturating_sub(BEHIND);
        let missing = (from..at).find(|i| !lock(cache).contains_key(i));
        let Some(first) = missing else { continue };
        for i in first..at {
            if lock(cache).contains_key(&i) {
                continue;
            }
            let Ok(img) = reader.frame(i) else { break };
            keep(cache, i, img);
            // A cursor that moved on makes the rest of this window moot.
            if hints
                .try_iter()
                .last()
                .is_some_and(|newer| newer.abs_diff(at) > BEHIND / 2)
            {
                break;
            }
        }
    }
}
