//! How the tables write what they read: a test's cell, a signed
//! difference, a count of things, a median.

use super::records::Record;
use anyhow::Result;

pub(super) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// `n` things, `thing` in the plural where `n` is not 1.
pub(super) fn of(n: usize, thing: &str) -> String {
    if n == 1 {
        format!("1 {thing}")
    } else {
        format!("{n} {thing}s")
    }
}

/// A difference with its sign, `—` where a record was missing (NaN).
pub(super) fn signed(x: f64) -> String {
    if x.is_nan() {
        "—".into()
    } else {
        format!("{x:+.2}")
    }
}

pub(super) fn test_cell(t: &Record) -> Result<String> {
    Ok(format!(
        "{:.2}, {}, {:.0}",
        t.num("/mean_score")?,
        t.count("/aircraft_lost")?,
        t.num("/mean_delay_s")?
    ))
}

/// A test's score and aircraft lost, `—` without its record.
pub(super) fn score_lost(r: Option<&Record>) -> Result<String> {
    r.map_or(Ok("—".into()), |r| {
        Ok(format!("{:.2}, {}", r.num("/mean_score")?, r.count("/aircraft_lost")?))
    })
}
