//! Reports of experiments shaped like the paper's tables: a row per policy with the failures of
//! each trial (T1-T5), the paper GSR with its 95 % Wilson interval beside the paper's figure, a
//! two-sided Fisher exact test of each row against the reference row (PMSGP) on (objects,
//! failures), and the failures by cause under the table. A table whose rows have detection
//! accuracies (Table I) gets the paper's Acc column too: the Acc measured on a dataset split with
//! its interval and image count, beside the paper's; a table whose rows run a network with a
//! training record (`detect::card`) says in a column how far each was trained. `pmsgp
//! reproduce` writes these into tables.md; the rendering is a pure function so that a golden
//! file pins it down.

use crate::trial::metrics::Rate;
use std::collections::BTreeMap;
use std::fmt::Write as _;

pub mod effects;
pub mod ordering;
pub mod plot;

/// One row of a table.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    pub label: String,
    /// The paper's GSR, percent.
    pub paper_gsr: Option<f64>,
    /// The row's detector's Acc, measured (`pmsgp accuracy`), and the paper's, percent.
    pub acc: Option<Rate>,
    pub paper_acc: Option<f64>,
    /// How far the row's network was trained (`detect::card`), if a record says: a table with
    /// such rows gets a "network trained" column.
    pub trained: Option<String>,
    pub result: RowResult,
}

#[derive(Debug, Clone, PartialEq)]
pub enum RowResult {
    Ran {
        failures_per_trial: Vec<u64>,
        /// Paper GSR: objects / (objects + failures).
        gsr: Rate,
        failures_by_cause: BTreeMap<String, u64>,
    },
    /// Not run, and why ("model file not found: models/ggcnn.onnx").
    NotAvailable(String),
}

fn ln_factorials(n: u64) -> Vec<f64> {
    let mut out = Vec::with_capacity(n as usize + 1);
    out.push(0.0);
    for k in 1..=n {
        out.push(out[k as usize - 1] + (k as f64).ln());
    }
    out
}

/// Two-sided Fisher exact test of the 2 x 2 table [[a, b], [c, d]]: the probability, under
/// independence with the margins fixed, of a table at most as likely as this one.
pub fn fisher_exact(a: u64, b: u64, c: u64, d: u64) -> f64 {
    let (r1, r2, c1) = (a + b, c + d, a + c);
    let n = r1 + r2;
    if n == 0 {
        return 1.0;
    }
    let lf = ln_factorials(n);
    let f = |k: u64| lf[k as usize];
    // ln P(x) of the table whose top-left cell is x.
    let ln_p = |x: u64| f(r1) + f(r2) + f(c1) + f(n - c1) - f(n) - f(x) - f(r1 - x) - f(c1 - x) - f(r2 + x - c1);
    let lo = c1.saturating_sub(r2);
    let hi = r1.min(c1);
    let observed = ln_p(a);
    // Relative tolerance, as R's fisher.test uses, so that ties in probability count.
    let p: f64 = (lo..=hi)
        .map(ln_p)
        .filter(|&l| l <= observed + 1e-7_f64.ln_1p())
        .map(f64::exp)
        .sum();
    p.min(1.0)
}

fn pct(x: f64) -> String {
    format!("{:.1}", 100.0 * x)
}

fn p_value(p: f64) -> String {
    if p < 0.001 {
        "< 0.001".into()
    } else {
        format!("{p:.3}")
    }
}

/// The table as Markdown; `reference` is the row the others are tested against.
pub fn markdown_table(title: &str, rows: &[TableRow], reference: usize) -> String {
    let trials = rows
        .iter()
        .filter_map(|r| match &r.result {
            RowResult::Ran { failures_per_trial, .. } => Some(failures_per_trial.len()),
            RowResult::NotAvailable(_) => None,
        })
        .max()
        .unwrap_or(0);
    let with_acc = rows.iter().any(|r| r.acc.is_some() || r.paper_acc.is_some());
    let with_trained = rows.iter().any(|r| r.trained.is_some());
    let mut out = format!("### {title}\n\n| policy |");
    for t in 1..=trials {
        let _ = write!(out, " T{t} |");
    }
    if with_acc {
        out += " Acc % [95 % CI] (images) | paper Acc % |";
    }
    if with_trained {
        out += " network trained |";
    }
    out += " GSR % [95 % CI] | paper GSR % | Fisher p vs ";
    out += rows.get(reference).map_or("reference", |r| r.label.as_str());
    out += " |\n| --- |";
    out += &" ---: |".repeat(trials + if with_acc { 2 } else { 0 });
    if with_trained {
        out += " --- |";
    }
    out += &" ---: |".repeat(3);
    out += "\n";
    let acc_cells = |row: &TableRow| -> String {
        if !with_acc {
            return String::new();
        }
        let measured = row.acc.as_ref().map_or("-".to_string(), |a| {
            format!("{} [{}, {}] ({})", pct(a.value), pct(a.ci95[0]), pct(a.ci95[1]), a.n)
        });
        let paper = row.paper_acc.map_or("-".to_string(), |p| format!("{p:.1}"));
        format!(" {measured} | {paper} |")
    };
    let trained_cell = |row: &TableRow| -> String {
        match (with_trained, &row.trained) {
            (false, _) => String::new(),
            (true, Some(t)) => format!(" {t} |"),
            (true, None) => " - |".to_string(),
        }
    };
    let reference_gsr = rows.get(reference).and_then(|r| match &r.result {
        RowResult::Ran { gsr, .. } => Some(gsr),
        RowResult::NotAvailable(_) => None,
    });
    let mut causes = String::new();
    for (i, row) in rows.iter().enumerate() {
        let paper = row.paper_gsr.map_or("-".to_string(), |p| format!("{p:.1}"));
        match &row.result {
            RowResult::NotAvailable(why) => {
                let _ = write!(out, "| {} |", row.label);
                out += &" |".repeat(trials);
                out += &acc_cells(row);
                out += &trained_cell(row);
                let _ = writeln!(out, " not run: {why} | {paper} | |");
            }
            RowResult::Ran {
                failures_per_trial,
                gsr,
                failures_by_cause,
            } => {
                let _ = write!(out, "| {} |", row.label);
                for t in 0..trials {
                    match failures_per_trial.get(t) {
                        Some(f) => {
                            let _ = write!(out, " {f} |");
                        }
                        None => out += " |",
                    }
                }
                out += &acc_cells(row);
                out += &trained_cell(row);
                let test = match (i == reference, reference_gsr) {
                    (true, _) => "-".to_string(),
                    (false, Some(r)) => p_value(fisher_exact(gsr.k, gsr.n - gsr.k, r.k, r.n - r.k)),
                    (false, None) => String::new(),
                };
                let _ = writeln!(
                    out,
                    " {} [{}, {}] | {paper} | {test} |",
                    pct(gsr.value),
                    pct(gsr.ci95[0]),
                    pct(gsr.ci95[1])
                );
                let listed: Vec<String> = failures_by_cause
                    .iter()
                    .filter(|(_, &n)| n > 0)
                    .map(|(c, n)| format!("{c} {n}"))
                    .collect();
                let _ = writeln!(
                    causes,
                    "- {}: {} objects, {} failures{}",
                    row.label,
                    gsr.k,
                    gsr.n - gsr.k,
                    if listed.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", listed.join(", "))
                    }
                );
            }
        }
    }
    if !causes.is_empty() {
        out += "\nFailures by cause:\n\n";
        out += &causes;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fisher_exact_matches_published_values() {
        // Fisher's tea-tasting table: two-sided p = 0.4857.
        assert!((fisher_exact(3, 1, 1, 3) - 0.485_714).abs() < 1e-5);
        // R's `fisher.test(matrix(c(1, 11, 9, 3), 2))`: p = 0.002759.
        assert!((fisher_exact(1, 9, 11, 3) - 0.002_759).abs() < 1e-5);
        // Perfect separation of 10 and 10: 2 / C(20, 10).
        assert!((fisher_exact(10, 0, 0, 10) - 2.0 / 184_756.0).abs() < 1e-12);
        // Unequal rows of the size a GSR table compares (scipy.stats.fisher_exact: 7.0473e-6).
        assert!((fisher_exact(100, 40, 100, 7) / 7.047_329_6e-6 - 1.0).abs() < 1e-6);
        // Identical rows: nothing to see.
        assert!((fisher_exact(5, 5, 5, 5) - 1.0).abs() < 1e-9);
    }

    fn ran(failures: &[u64], objects: u64, causes: &[(&str, u64)]) -> RowResult {
        let f: u64 = failures.iter().sum();
        RowResult::Ran {
            failures_per_trial: failures.to_vec(),
            gsr: Rate::new(objects, objects + f),
            failures_by_cause: causes.iter().map(|(c, n)| (c.to_string(), *n)).collect(),
        }
    }

    #[test]
    fn a_table_renders_like_the_golden_file() {
        let rows = vec![
            TableRow {
                label: "GG-CNN (quality-score sampling)".into(),
                paper_gsr: Some(82.6),
                acc: None,
                paper_acc: None,
                trained: None,
                result: RowResult::NotAvailable("model file not found: models/ggcnn.onnx".into()),
            },
            TableRow {
                label: "quality-argmax (antipodal)".into(),
                paper_gsr: None,
                acc: None,
                paper_acc: None,
                trained: None,
                result: ran(&[9, 7, 8, 10, 6], 100, &[("no_grasp", 30), ("slipped", 10)]),
            },
            TableRow {
                label: "PMSGP".into(),
                paper_gsr: Some(93.5),
                acc: None,
                paper_acc: None,
                trained: None,
                result: ran(&[1, 2, 0, 3, 1], 100, &[("slipped", 7)]),
            },
        ];
        let got = markdown_table("Table I: mid clutter", &rows, 2);
        let golden = include_str!("../../tests/golden/table.md");
        assert_eq!(got, golden, "\n{got}");
    }

    #[test]
    fn a_table_with_accuracies_renders_like_its_golden_file() {
        let rows = vec![
            TableRow {
                label: "GG-CNN (quality-score sampling)".into(),
                paper_gsr: Some(82.6),
                acc: Some(Rate::new(31, 40)),
                paper_acc: Some(22.3),
                trained: Some("epoch 3 of 4, 16,000 samples, 4,297 images; not converged (1 of 5)".into()),
                result: ran(&[4, 6, 5, 3, 2], 100, &[("empty", 20)]),
            },
            TableRow {
                label: "SE-ResUNet (quality-score sampling)".into(),
                paper_gsr: Some(73.5),
                acc: None,
                paper_acc: Some(45.0),
                trained: None,
                result: RowResult::NotAvailable("model file not found: models/se-resunet.onnx".into()),
            },
            TableRow {
                label: "PMSGP".into(),
                paper_gsr: Some(93.5),
                acc: Some(Rate::new(22, 40)),
                paper_acc: None,
                trained: Some("epoch 1 of 1, 2,400 samples, 317 images; a fixed epoch count, not converged".into()),
                result: ran(&[1, 2, 0, 3, 1], 100, &[("slipped", 7)]),
            },
        ];
        let got = markdown_table("Table I: mid clutter", &rows, 2);
        let golden = include_str!("../../tests/golden/table-acc.md");
        assert_eq!(got, golden, "\n{got}");
    }
}
