//! The one rule for refusing to continue work under other settings: a
//! training resumed, a reproduce stage's file reused, a safety run's parts
//! added to. Settings are compared as the JSON they are saved as, leaf by
//! leaf, and a refusal names every leaf that differs by its path.

use serde::Serialize;
use serde_json::Value;

/// Every leaf where `then` (saved) and `now` differ, as `path = then, now
/// asks for now`, paths dotted (`config.ppo.clip_coef`), skipping the paths
/// in `ignore` (and what lies under them). A leaf missing on one side is
/// `null` there.
///
/// `then` is compared as it was read back from its file and `now` through
/// the same text, so floats compare as written.
pub fn differences<T: Serialize>(then: &Value, now: &T, ignore: &[&str]) -> serde_json::Result<Vec<String>> {
    let now: Value = serde_json::from_str(&serde_json::to_string(now)?)?;
    let mut out = Vec::new();
    walk("", then, &now, ignore, &mut out);
    Ok(out)
}

fn walk(path: &str, then: &Value, now: &Value, ignore: &[&str], out: &mut Vec<String>) {
    if ignore.contains(&path) {
        return;
    }
    match (then, now) {
        (Value::Object(a), Value::Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys().filter(|k| !a.contains_key(*k))).collect();
            keys.sort();
            for k in keys {
                let sub = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                walk(&sub, a.get(k).unwrap_or(&Value::Null), b.get(k).unwrap_or(&Value::Null), ignore, out);
            }
        }
        (a, b) if a != b => out.push(format!("{path} = {a}, now {b}")),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::differences;
    use serde_json::json;

    #[test]
    fn every_differing_leaf_is_named_by_its_path_and_ignored_paths_are_not() {
        let then =
            json!({"seed": 1, "config": {"ppo": {"clip": 0.2, "lr": 1e-3}, "env": {"k": 32}}, "gone": true});
        let now = json!({"seed": 1, "config": {"ppo": {"clip": 0.4, "lr": 5e-4}, "env": {"k": 32, "r": 5}}});
        let d = differences(&then, &now, &["config.ppo.lr"]).unwrap();
        assert_eq!(
            d,
            ["config.env.r = null, now 5", "config.ppo.clip = 0.2, now 0.4", "gone = true, now null"]
        );
        assert!(differences(&then, &then, &[]).unwrap().is_empty());
        // A whole subtree is skipped when its path is ignored.
        assert!(differences(&then, &now, &["config", "gone"]).unwrap().is_empty());
    }
}
