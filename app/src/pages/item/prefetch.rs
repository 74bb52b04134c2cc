//! The next items, fetched while the evaluator works on this one (issue 20, 7), so `n` (or
//! the next-not-done key) shows the next item at once instead of "Loading the item…".
//!
//! Correctness rules, since a copy fetched earlier must equal what a fresh fetch would give:
//! - only items this tab has not shown since it loaded are fetched ahead: an item it showed
//!   may have been changed from here (its labels, its time), one it never showed cannot;
//! - what the next item says about the queue (items done, the next one not done) depends on
//!   the current item, so every change of the current item's save state drops the copies and,
//!   once every save is acknowledged, fetches them again; an answer that arrives after a newer
//!   change is discarded (a generation number);
//! - a copy is used once and only within [`FRESH_MS`] (another tab may have changed it);
//! - the one thing a copy may lag behind on is the queue's total time (`queue_ms`, the
//!   "about N min" of the finished-queue summary): the visit that fetched it is not in it.
//!
//! The cache lives only in the browser: on the server these functions do nothing, so no
//! render can ever see another request's item.

use super::ItemView;

/// How long a fetched-ahead item may be used.
#[cfg_attr(not(feature = "hydrate"), allow(dead_code))]
pub const FRESH_MS: f64 = 60_000.0;

#[cfg(feature = "hydrate")]
mod cache {
    use std::cell::RefCell;
    use std::collections::{HashMap, HashSet};

    use super::ItemView;

    #[derive(Default)]
    pub struct Cache {
        pub generation: u64,
        pub items: HashMap<(i64, i64), (f64, ItemView)>,
        pub shown: HashSet<(i64, i64)>,
    }

    thread_local! {
        pub static CACHE: RefCell<Cache> = RefCell::new(Cache::default());
    }
}

/// The fetched-ahead copy of an item, if there is a fresh one; it is used up.
pub fn take(study: i64, position: i64) -> Option<ItemView> {
    #[cfg(feature = "hydrate")]
    {
        let now = crate::client::now_ms();
        cache::CACHE.with_borrow_mut(|c| {
            c.items
                .remove(&(study, position))
                .filter(|(at, _)| now - at <= FRESH_MS)
                // The item that fetched it ahead was shown first, with the guidelines open
                // if this was the evaluator's first entry: they do not open again.
                .map(|(_, view)| ItemView { first_entry: false, ..view })
        })
    }
    #[cfg(not(feature = "hydrate"))]
    {
        let _ = (study, position);
        None
    }
}

/// Records that the tab shows this item: it is never fetched ahead again.
pub fn shown(study: i64, position: i64) {
    #[cfg(feature = "hydrate")]
    cache::CACHE.with_borrow_mut(|c| {
        c.shown.insert((study, position));
        c.items.remove(&(study, position));
    });
    #[cfg(not(feature = "hydrate"))]
    let _ = (study, position);
}

/// Drops every copy (the current item changed) and, when `settled` (every save of the current
/// item acknowledged), fetches `targets` again.
pub fn refresh(study: i64, targets: Vec<i64>, settled: bool) {
    #[cfg(feature = "hydrate")]
    {
        let generation = cache::CACHE.with_borrow_mut(|c| {
            c.generation += 1;
            c.items.clear();
            c.generation
        });
        if !settled {
            return;
        }
        // After the screen is painted: the fetches must not delay the item now shown.
        crate::client::after_paint(move || {
            for position in targets {
                fetch_ahead(study, position, generation);
            }
        });
    }
    #[cfg(not(feature = "hydrate"))]
    let _ = (study, targets, settled);
}

#[cfg(feature = "hydrate")]
fn fetch_ahead(study: i64, position: i64, generation: u64) {
    if cache::CACHE
        .with_borrow(|c| c.shown.contains(&(study, position)) || c.generation != generation)
    {
        return;
    }
    leptos::task::spawn_local(async move {
        let started = crate::client::now_ms();
        if let Ok(view) = super::get_item(study, position).await {
            cache::CACHE.with_borrow_mut(|c| {
                if c.generation == generation && !c.shown.contains(&(study, position)) {
                    c.items.insert((study, position), (started, view));
                }
            });
        }
    });
}
