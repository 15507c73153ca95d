//! One row per (source, condition): how its held-out episodes ended, as the table, the CSV and
//! the JSON show it.

use super::grid::Condition;
use crate::eval::EpisodeResult;
use crate::worlds::Outcome;
use anyhow::Result;
use serde::Serialize;
use std::collections::BTreeMap;

/// How one source flew one condition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// The source's label (a checkpoint's path as given, or the controller's name).
    pub source: String,
    /// The condition's name.
    pub condition: String,
    /// The condition's overrides.
    pub overrides: Vec<String>,
    /// Episodes flown.
    pub episodes: usize,
    /// Fraction of successful episodes.
    pub success_rate: f64,
    /// Median distance to the goal at the episodes' end, m (`None` for worlds that report none).
    pub median_final_distance: Option<f64>,
    /// Fraction that crashed (tilted over) or collided with an obstacle.
    pub crash_rate: f64,
    /// Fraction that reached the time limit without success.
    pub timeout_rate: f64,
    /// Fraction that left the bounds.
    pub out_of_bounds_rate: f64,
    /// Fraction of each outcome that occurred.
    pub outcomes: BTreeMap<&'static str, f64>,
}

impl Row {
    /// The row of `source` under `condition`, from its episodes.
    pub fn of(source: &str, condition: &Condition, results: &[EpisodeResult]) -> Row {
        let n = results.len().max(1) as f64;
        let rate =
            |f: &dyn Fn(&EpisodeResult) -> bool| results.iter().filter(|r| f(r)).count() as f64 / n;
        let median = crate::eval::median(
            results
                .iter()
                .filter_map(|r| r.final_distance.map(f64::from))
                .collect(),
        );
        Row {
            source: source.to_string(),
            condition: condition.name.to_string(),
            overrides: condition.overrides.iter().map(|s| s.to_string()).collect(),
            episodes: results.len(),
            success_rate: rate(&|r| r.success),
            median_final_distance: median,
            crash_rate: rate(&|r| matches!(r.outcome, Outcome::Crashed | Outcome::Collided)),
            timeout_rate: rate(&|r| r.outcome == Outcome::Timeout),
            out_of_bounds_rate: rate(&|r| r.outcome == Outcome::OutOfBounds),
            outcomes: Outcome::ALL
                .iter()
                .map(|&o| (o.as_str(), rate(&|r| r.outcome == o)))
                .filter(|(_, v)| *v > 0.0)
                .collect(),
        }
    }
}

/// The header of `robustness.csv`.
pub const CSV_HEADER: &[&str] = &[
    "source",
    "condition",
    "episodes",
    "success_pct",
    "median_final_distance_m",
    "crash_pct",
    "timeout_pct",
    "out_of_bounds_pct",
];

/// The bytes of `robustness.csv`: [`CSV_HEADER`], then one line per row.
pub fn csv(rows: &[Row]) -> Result<Vec<u8>> {
    let pct = |x: f64| format!("{:.1}", 100.0 * x);
    crate::fsio::csv_bytes(
        CSV_HEADER,
        rows.iter().map(|r| {
            [
                r.source.clone(),
                r.condition.clone(),
                r.episodes.to_string(),
                pct(r.success_rate),
                r.median_final_distance
                    .map_or(String::new(), |d| format!("{d:.4}")),
                pct(r.crash_rate),
                pct(r.timeout_rate),
                pct(r.out_of_bounds_rate),
            ]
        }),
    )
}

/// The table `robustness` prints: one line per row, grouped by source.
pub fn table(rows: &[Row]) -> String {
    let width = |heading: &str, cell: fn(&Row) -> &str| {
        rows.iter()
            .map(|r| cell(r).len())
            .fold(heading.len(), usize::max)
    };
    let src_w = width("source", |r| &r.source);
    let cond_w = width("condition", |r| &r.condition);
    let oob = rows.iter().any(|r| r.out_of_bounds_rate > 0.0);
    let mut out = format!(
        "{:<src_w$}  {:<cond_w$}  {:>8}  {:>11}  {:>6}  {:>8}{}\n",
        "source",
        "condition",
        "success",
        "median dist",
        "crash",
        "timeout",
        if oob { "  out of bounds" } else { "" }
    );
    let mut last = None;
    for r in rows {
        let source = if last == Some(&r.source) {
            ""
        } else {
            r.source.as_str()
        };
        last = Some(&r.source);
        let dist = r
            .median_final_distance
            .map_or("-".to_string(), |d| format!("{:.1} cm", 100.0 * d));
        out.push_str(&format!(
            "{source:<src_w$}  {:<cond_w$}  {:>7.1}%  {dist:>11}  {:>5.1}%  {:>7.1}%{}\n",
            r.condition,
            100.0 * r.success_rate,
            100.0 * r.crash_rate,
            100.0 * r.timeout_rate,
            if oob {
                format!("  {:>12.1}%", 100.0 * r.out_of_bounds_rate)
            } else {
                String::new()
            }
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(seed: u64, outcome: Outcome, d: f32) -> EpisodeResult {
        EpisodeResult {
            seed,
            ret: 0.0,
            length: 10,
            outcome,
            success: outcome == Outcome::Reached,
            targets: 0,
            final_distance: Some(d),
            tracking: None,
            touchdown: None,
        }
    }

    #[test]
    fn a_row_counts_outcomes_and_takes_the_median() {
        let c = Condition {
            name: "nominal",
            overrides: &[],
        };
        let results = [
            ep(0, Outcome::Reached, 0.01),
            ep(1, Outcome::Reached, 0.03),
            ep(2, Outcome::Crashed, 2.0),
            ep(3, Outcome::Timeout, 0.5),
        ];
        let row = Row::of("pid", &c, &results);
        assert_eq!(row.success_rate, 0.5);
        assert_eq!(row.crash_rate, 0.25);
        assert_eq!(row.timeout_rate, 0.25);
        assert_eq!(row.out_of_bounds_rate, 0.0);
        assert!((row.median_final_distance.unwrap() - 0.265).abs() < 1e-6);
        let text = String::from_utf8(csv(std::slice::from_ref(&row)).unwrap()).unwrap();
        assert_eq!(text.lines().count(), 2);
        assert!(text
            .lines()
            .nth(1)
            .unwrap()
            .starts_with("pid,nominal,4,50.0,0.2650,25.0,25.0,0.0"));
        assert!(table(&[row]).contains("26.5 cm"));
    }
}
