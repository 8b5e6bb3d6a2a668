//! The parsed aircraft files of [`resolve`], by the path they were read from and the profile,
//! with the text each was parsed from: a training run resolves its scenario once per episode
//! (every draw of `[randomize]`), and parsing the aircraft TOML was most of that. A hit needs the
//! same path, profile and text (the file is read every time, so an edited file is parsed again);
//! parsing is a pure function of the three, so a hit gives the very aircraft a parse would.

use crate::sim::aircraft::{Aircraft, AircraftError};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Entries kept at most (cleared when full: a process flies a few aircraft files).
const MAX_ENTRIES: usize = 64;

type Map = HashMap<(PathBuf, String), (String, Aircraft)>;
static CACHE: Mutex<Option<Map>> = Mutex::new(None);

fn lock() -> std::sync::MutexGuard<'static, Option<Map>> {
    // A panic elsewhere while holding the lock leaves a consistent map (inserts are whole).
    CACHE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// [`Aircraft::from_toml`] of `text` (read from `path`) with `profile`, from the cache when
/// the same text was parsed before with that path and profile.
///
/// # Errors
/// [`Aircraft::from_toml`]'s (errors are not cached).
pub fn parse(text: &str, path: &Path, profile: &str) -> Result<Aircraft, AircraftError> {
    if BYPASS.with(std::cell::Cell::get) {
        return Aircraft::from_toml(text, path, profile);
    }
    let key = (path.to_path_buf(), profile.to_string());
    if let Some((t, ac)) = lock().as_ref().and_then(|m| m.get(&key))
        && t == text
    {
        return Ok(ac.clone());
    }
    let ac = Aircraft::from_toml(text, path, profile)?;
    let mut guard = lock();
    let m = guard.get_or_insert_with(HashMap::new);
    if m.len() >= MAX_ENTRIES {
        m.clear();
    }
    m.insert(key, (text.to_string(), ac.clone()));
    Ok(ac)
}

thread_local! {
    static BYPASS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Run `f` with the cache bypassed on this thread (every resolution parses afresh): the
/// reference the cached path is checked against.
pub fn bypassed<R>(f: impl FnOnce() -> R) -> R {
    let before = BYPASS.with(|b| b.replace(true));
    let r = f();
    BYPASS.with(|b| b.set(before));
    r
}

/// Forget every parsed file (the next resolution parses again).
pub fn clear() {
    *lock() = None;
}

/// Number of cached files.
pub fn len() -> usize {
    lock().as_ref().map_or(0, HashMap::len)
}

#[cfg(test)]
mod tests {
    use super::super::*;

    fn json(s: &Scenario) -> String {
        serde_json::to_string(s).expect("a scenario serialises")
    }

    /// Sampled scenarios (the paper's draw and the operational mixture's parts, aircraft-model
    /// draws included) are the same, to the bit, from a fresh parse of the aircraft file and
    /// from the cache, cold and warm.
    #[test]
    fn cached_resolution_gives_bit_identical_scenarios() {
        let paper = load("paper-nominal").unwrap();
        let mix = load_training_mixture(&format!(
            "{}/scenarios/suites/ops-train.toml",
            crate::host::SOURCE_ROOT
        ))
        .unwrap();
        for seed in [0u64, 1, 7, 12_345, u64::MAX] {
            let fresh = aircraft_cache::bypassed(|| {
                (
                    json(&paper.sample(seed).unwrap()),
                    json(&mix.sample(seed).unwrap()),
                )
            });
            aircraft_cache::clear();
            let cold = (
                json(&paper.sample(seed).unwrap()),
                json(&mix.sample(seed).unwrap()),
            );
            let warm = (
                json(&paper.sample(seed).unwrap()),
                json(&mix.sample(seed).unwrap()),
            );
            assert_eq!(fresh, cold, "seed {seed}: cold cache");
            assert_eq!(fresh, warm, "seed {seed}: warm cache");
        }
        // The draws differ between seeds (the comparison is not between constants).
        let a = json(&paper.sample(1).unwrap());
        let b = json(&paper.sample(2).unwrap());
        assert_ne!(a, b);
    }

    /// The cache keys on the text: an edited file with the same path and profile parses anew.
    #[test]
    fn an_edited_aircraft_file_is_parsed_again() {
        let path = Path::new("cache-test/b737-800.toml");
        let text = crate::sim::aircraft::B737_800_TOML;
        let a = aircraft_cache::parse(text, path, "paper").unwrap();
        let edited = text.replacen("mass_kg = ", "mass_kg = 1", 1);
        assert_ne!(edited, text, "the file has a mass_kg key");
        let b = aircraft_cache::parse(&edited, path, "paper").unwrap();
        assert!(b.mass_kg > a.mass_kg, "{} vs {}", b.mass_kg, a.mass_kg);
        let again = aircraft_cache::parse(text, path, "paper").unwrap();
        assert_eq!(again.mass_kg.to_bits(), a.mass_kg.to_bits());
        // A bad text is an error every time (errors are not cached).
        assert!(aircraft_cache::parse("not toml = [", path, "paper").is_err());
        assert!(aircraft_cache::parse("not toml = [", path, "paper").is_err());
    }
}
