//! Engine and solver settings given as `--set key=value`: the one parser of every real, whole
//! number, choice and flag, so that each is refused the same way, naming the key and the range.

use crate::error::{Error, Result};
use std::collections::BTreeMap;

/// `key=value` pairs as given, read by the engine or solver that knows the keys.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SettingMap(BTreeMap<String, String>);

impl SettingMap {
    /// Parses `key=value` pairs given with `--set`.
    pub fn parse(pairs: &[String]) -> Result<SettingMap> {
        let mut out = BTreeMap::new();
        for p in pairs {
            let (k, v) = p.split_once('=').ok_or_else(|| {
                Error::input(
                    "--set",
                    p.clone(),
                    "expected key=value (e.g. --set tolerance=1e-8)",
                )
            })?;
            if k.trim().is_empty() {
                return Err(Error::input(
                    "--set",
                    p.clone(),
                    "the key is empty: nothing before `=` (expected key=value, e.g. --set \
                     tolerance=1e-8)",
                ));
            }
            out.insert(k.trim().to_string(), v.trim().to_string());
        }
        Ok(SettingMap(out))
    }

    pub fn get(&self, key: &str) -> Option<&String> {
        self.0.get(key)
    }

    pub fn contains_key(&self, key: &str) -> bool {
        self.0.contains_key(key)
    }

    pub fn insert(&mut self, key: String, value: String) -> Option<String> {
        self.0.insert(key, value)
    }

    pub fn remove(&mut self, key: &str) -> Option<String> {
        self.0.remove(key)
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub fn keys(&self) -> impl Iterator<Item = &String> {
        self.0.keys()
    }

    pub fn iter(&self) -> impl Iterator<Item = (&String, &String)> {
        self.0.iter()
    }

    /// Keeps only the keys for which `keep` is true.
    pub fn retain(&mut self, mut keep: impl FnMut(&str) -> bool) {
        self.0.retain(|k, _| keep(k));
    }

    /// Refuses settings `owner` does not know, naming the ones it does.
    pub fn check_keys(&self, owner: &str, known: &[&str]) -> Result<()> {
        for key in self.0.keys() {
            if !known.contains(&key.as_str()) {
                let accepted = if known.is_empty() {
                    format!("{owner} takes no settings: leave out --set")
                } else {
                    format!("accepted: {}", known.join(", "))
                };
                return Err(Error::input(
                    "--set",
                    key.clone(),
                    format!("unknown setting for {owner} ({accepted})"),
                ));
            }
        }
        Ok(())
    }

    /// A real number within [lo, hi], or `default` when not given.
    pub fn real(&self, key: &str, default: f64, lo: f64, hi: f64) -> Result<f64> {
        Ok(self.real_opt(key, lo, hi)?.unwrap_or(default))
    }

    /// A real number within [lo, hi], or None when not given.
    pub fn real_opt(&self, key: &str, lo: f64, hi: f64) -> Result<Option<f64>> {
        let Some(text) = self.0.get(key) else {
            return Ok(None);
        };
        let v: f64 = text.trim().parse().map_err(|_| {
            Error::input(
                "--set",
                key,
                format!("\"{text}\" is not a number (accepted: {lo} <= {key} <= {hi})"),
            )
        })?;
        if !v.is_finite() || v < lo || v > hi {
            return Err(Error::input(
                "--set",
                key,
                format!("{v} is out of range (accepted: {lo} <= {key} <= {hi})"),
            ));
        }
        Ok(Some(v))
    }

    /// A whole number within [lo, hi], or `default` when not given. `1e6` and `1_000_000` are
    /// whole numbers; `2.5` is refused, never truncated.
    pub fn integer(&self, key: &str, default: u64, lo: u64, hi: u64) -> Result<u64> {
        Ok(self.integer_opt(key, lo, hi)?.unwrap_or(default))
    }

    /// A whole number within [lo, hi], or None when not given.
    pub fn integer_opt(&self, key: &str, lo: u64, hi: u64) -> Result<Option<u64>> {
        let Some(text) = self.0.get(key) else {
            return Ok(None);
        };
        let t = text.trim().replace('_', "");
        let v: Option<u64> = t.parse::<u64>().ok().or_else(|| {
            t.parse::<f64>()
                .ok()
                .filter(|f| f.is_finite() && *f >= 0.0 && f.fract() == 0.0 && *f <= 1.8e19)
                .map(|f| f as u64)
        });
        match v {
            Some(v) if v >= lo && v <= hi => Ok(Some(v)),
            _ => Err(Error::input(
                "--set",
                key,
                format!(
                    "\"{text}\" is not accepted (accepted: a whole number, {lo} <= {key} <= {hi})"
                ),
            )),
        }
    }

    /// One of `accepted` words, or `default` when not given.
    pub fn choice(&self, key: &str, default: &str, accepted: &[&str]) -> Result<String> {
        match self.0.get(key) {
            None => Ok(default.to_string()),
            Some(v) if accepted.contains(&v.as_str()) => Ok(v.clone()),
            Some(v) => Err(Error::input(
                "--set",
                key,
                format!(
                    "\"{v}\" is not accepted (accepted: {})",
                    accepted.join(", ")
                ),
            )),
        }
    }

    /// `true` or `false`, or `default` when not given.
    pub fn flag(&self, key: &str, default: bool) -> Result<bool> {
        let d = if default { "true" } else { "false" };
        Ok(self.choice(key, d, &["true", "false"])? == "true")
    }
}

impl FromIterator<(String, String)> for SettingMap {
    fn from_iter<I: IntoIterator<Item = (String, String)>>(iter: I) -> Self {
        SettingMap(iter.into_iter().collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(pairs: &[(&str, &str)]) -> SettingMap {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    #[test]
    fn a_fraction_for_a_whole_number_is_refused_with_the_key() {
        let e = map(&[("stop_after_breaks", "2.5")])
            .integer("stop_after_breaks", 0, 0, 1_000_000_000)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("stop_after_breaks") && e.contains("whole number"),
            "{e}"
        );
    }

    #[test]
    fn whole_numbers_in_exponent_and_underscore_form_are_read() {
        let m = map(&[("a", "1e6"), ("b", "1_000")]);
        assert_eq!(m.integer("a", 0, 0, u64::MAX).unwrap(), 1_000_000);
        assert_eq!(m.integer("b", 0, 0, u64::MAX).unwrap(), 1_000);
        assert_eq!(m.integer("c", 7, 0, 10).unwrap(), 7);
    }

    #[test]
    fn reals_outside_the_range_and_non_numbers_are_refused() {
        let m = map(&[("t", "nan"), ("u", "2"), ("v", "x")]);
        assert!(m.real("t", 0.0, 0.0, 1.0).is_err());
        assert!(m.real("u", 0.0, 0.0, 1.0).is_err());
        assert!(m.real("v", 0.0, 0.0, 1.0).is_err());
        assert_eq!(m.real("w", 0.5, 0.0, 1.0).unwrap(), 0.5);
    }

    #[test]
    fn an_owner_without_settings_says_so() {
        let e = map(&[("x", "1")])
            .check_keys("native-implicit", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("takes no settings"), "{e}");
        assert!(!e.contains("(accepted: )"), "{e}");
    }
}
