//! A table's rows in the paper's order and in ours (issue 28 part 8: "the orderings of the paper
//! checked"): for the rows that have both a measured figure and the paper's (GSR; in Table I
//! also Acc), each ranking best first, how many pairs of rows keep the paper's order, how many
//! of the pairs whose measured difference is shown (two-sided Fisher p < 0.05) do, and Kendall's
//! tau-b. Why pairs with a test: with 5 trials a row's GSR interval is several points wide, so
//! a swap of two rows 2 points apart says nothing, while a shown swap does.

use super::effects::SIGNIFICANT;
use super::{fisher_exact, RowResult, TableRow};
use crate::trial::metrics::Rate;
use std::fmt::Write as _;

/// At least this many rows with both figures before an ordering is worth a line (two rows are
/// one comparison, which the table and the ablation effects already show).
pub const MIN_ROWS: usize = 3;

/// One row's measured figure and the paper's, percent for the paper.
#[derive(Debug, Clone, PartialEq)]
pub struct Ranked {
    pub label: String,
    pub ours: Rate,
    pub paper: f64,
}

/// How the measured order compares with the paper's.
#[derive(Debug, Clone, PartialEq)]
pub struct Agreement {
    /// Pairs the paper tells apart, and of those the ones in the paper's order by ours (a tie
    /// in ours keeps neither).
    pub pairs: usize,
    pub concordant: usize,
    /// The same over the pairs whose measured figures differ at p < [`SIGNIFICANT`].
    pub shown: usize,
    pub shown_concordant: usize,
    /// Kendall's tau-b of ours against the paper's; None when either ranks every row alike.
    pub tau_b: Option<f64>,
}

/// Compares the measured order of `rows` with the paper's.
pub fn agreement(rows: &[Ranked]) -> Agreement {
    let (mut pairs, mut concordant, mut shown, mut shown_concordant) = (0, 0, 0, 0);
    let (mut nc, mut nd, mut ties_ours, mut ties_paper, mut n0) = (0i64, 0i64, 0i64, 0i64, 0i64);
    for (i, a) in rows.iter().enumerate() {
        for b in &rows[i + 1..] {
            n0 += 1;
            let paper = a.paper.partial_cmp(&b.paper).unwrap_or(std::cmp::Ordering::Equal);
            let ours = a
                .ours
                .value
                .partial_cmp(&b.ours.value)
                .unwrap_or(std::cmp::Ordering::Equal);
            ties_paper += i64::from(paper.is_eq());
            ties_ours += i64::from(ours.is_eq());
            if paper.is_eq() {
                continue;
            }
            pairs += 1;
            let agree = ours == paper;
            concordant += usize::from(agree);
            if !ours.is_eq() {
                if agree {
                    nc += 1;
                } else {
                    nd += 1;
                }
            }
            let p = fisher_exact(a.ours.k, a.ours.n - a.ours.k, b.ours.k, b.ours.n - b.ours.k);
            if p < SIGNIFICANT {
                shown += 1;
                shown_concordant += usize::from(agree);
            }
        }
    }
    let denominator = (((n0 - ties_ours) * (n0 - ties_paper)) as f64).sqrt();
    Agreement {
        pairs,
        concordant,
        shown,
        shown_concordant,
        tau_b: (denominator > 0.0).then(|| (nc - nd) as f64 / denominator),
    }
}

/// The rows of a table that have a measured GSR and the paper's, in table order.
pub fn by_gsr(rows: &[TableRow]) -> Vec<Ranked> {
    with_figures(rows, |r| match (&r.result, r.paper_gsr) {
        (RowResult::Ran { gsr, .. }, Some(paper)) => Some((*gsr, paper)),
        _ => None,
    })
}

/// The rows of a table that have a measured Acc and the paper's, in table order.
pub fn by_acc(rows: &[TableRow]) -> Vec<Ranked> {
    with_figures(rows, |r| Some((r.acc?, r.paper_acc?)))
}

fn with_figures(rows: &[TableRow], figures: impl Fn(&TableRow) -> Option<(Rate, f64)>) -> Vec<Ranked> {
    rows.iter()
        .filter_map(|r| {
            let (ours, paper) = figures(r)?;
            Some(Ranked {
                label: short(&r.label),
                ours,
                paper,
            })
        })
        .collect()
}

/// A row's label without its parenthesis ("GG-CNN (quality-score sampling)" -> "GG-CNN"): the
/// orderings list every row, and the table beside them has the full labels.
fn short(label: &str) -> String {
    label.split(" (").next().unwrap_or(label).trim().to_string()
}

fn ranking(rows: &[Ranked], figure: impl Fn(&Ranked) -> f64) -> String {
    let mut sorted: Vec<&Ranked> = rows.iter().collect();
    // Stable: rows with equal figures keep the table's order.
    sorted.sort_by(|a, b| figure(b).partial_cmp(&figure(a)).unwrap_or(std::cmp::Ordering::Equal));
    let mut out = String::new();
    for (i, r) in sorted.iter().enumerate() {
        if i > 0 {
            out += if figure(sorted[i - 1]) == figure(r) {
                " = "
            } else {
                " > "
            };
        }
        out += &r.label;
    }
    out
}

/// One line per figure with at least [`MIN_ROWS`] rows: both rankings, the pairs in the paper's
/// order, and tau-b. Empty when no figure has enough rows.
pub fn orderings_markdown(rows: &[TableRow]) -> String {
    let mut lines = Vec::new();
    for (name, ranked) in [("GSR", by_gsr(rows)), ("Acc", by_acc(rows))] {
        if ranked.len() < MIN_ROWS {
            continue;
        }
        let a = agreement(&ranked);
        let tau = a.tau_b.map_or("-".to_string(), |t| format!("{t:+.2}"));
        let mut line = format!(
            "- {name}: ours {}; the paper's {}. {} of {} pairs in the paper's order",
            ranking(&ranked, |r| r.ours.value),
            ranking(&ranked, |r| r.paper),
            a.concordant,
            a.pairs
        );
        let _ = match a.shown {
            0 => write!(line, "; no pair's measured difference is shown (p < {SIGNIFICANT})"),
            n => write!(
                line,
                "; {} of the {n} whose measured difference is shown (p < {SIGNIFICANT})",
                a.shown_concordant
            ),
        };
        let _ = write!(line, "; Kendall's tau-b {tau}.");
        lines.push(line);
    }
    if lines.is_empty() {
        return String::new();
    }
    format!(
        "Against the paper's order (the rows with a paper figure, best first):\n\n{}\n",
        lines.join("\n")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ranked(label: &str, k: u64, n: u64, paper: f64) -> Ranked {
        Ranked {
            label: label.into(),
            ours: Rate::new(k, n),
            paper,
        }
    }

    #[test]
    fn the_same_order_is_tau_one_and_the_reverse_minus_one() {
        let same = [
            ranked("a", 90, 100, 95.0),
            ranked("b", 60, 100, 80.0),
            ranked("c", 30, 100, 50.0),
        ];
        let a = agreement(&same);
        assert_eq!((a.pairs, a.concordant, a.shown, a.shown_concordant), (3, 3, 3, 3));
        assert!((a.tau_b.unwrap() - 1.0).abs() < 1e-12);
        let reverse = [
            ranked("a", 30, 100, 95.0),
            ranked("b", 60, 100, 80.0),
            ranked("c", 90, 100, 50.0),
        ];
        let a = agreement(&reverse);
        assert_eq!((a.concordant, a.shown_concordant), (0, 0));
        assert!((a.tau_b.unwrap() + 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_swap_within_the_noise_is_not_a_shown_pair_and_ties_follow_tau_b() {
        // a and b swapped by 2 points of 100 trials each: not shown; c far below both.
        let rows = [
            ranked("a", 60, 100, 90.0),
            ranked("b", 62, 100, 85.0),
            ranked("c", 20, 100, 50.0),
        ];
        let a = agreement(&rows);
        assert_eq!((a.pairs, a.concordant, a.shown, a.shown_concordant), (3, 2, 2, 2));
        assert!((a.tau_b.unwrap() - 1.0 / 3.0).abs() < 1e-12);
        // A tie in the paper is no pair; scipy.stats.kendalltau([1, 2, 3], [2, 2, 3]) = 0.8165.
        let tied = [
            ranked("a", 10, 100, 70.0),
            ranked("b", 20, 100, 70.0),
            ranked("c", 30, 100, 80.0),
        ];
        let a = agreement(&tied);
        assert_eq!(a.pairs, 2);
        assert!((a.tau_b.unwrap() - 0.816_496_6).abs() < 1e-6);
        let flat = [ranked("a", 10, 100, 70.0), ranked("b", 20, 100, 70.0)];
        assert_eq!(agreement(&flat).tau_b, None, "the paper ranks every row alike");
    }

    #[test]
    fn the_lines_rank_both_ways_and_need_three_rows() {
        let row = |label: &str, k: u64, paper_gsr: f64, acc: Option<(u64, f64)>| TableRow {
            label: label.into(),
            paper_gsr: Some(paper_gsr),
            acc: acc.map(|(k, _)| Rate::new(k, 40)),
            paper_acc: acc.map(|(_, p)| p),
            trained: None,
            result: RowResult::Ran {
                failures_per_trial: vec![0],
                gsr: Rate::new(k, 100),
                failures_by_cause: Default::default(),
            },
        };
        let rows = vec![
            row("GG-CNN (quality-score sampling)", 30, 82.6, Some((17, 22.3))),
            row("GR-ConvNet (quality-score sampling)", 29, 78.1, Some((16, 52.0))),
            row("PMSGP", 68, 93.5, None),
        ];
        let md = orderings_markdown(&rows);
        assert!(
            md.contains(
                "- GSR: ours PMSGP > GG-CNN > GR-ConvNet; the paper's PMSGP > GG-CNN > GR-ConvNet. 3 of 3 pairs"
            ),
            "{md}"
        );
        assert!(
            md.contains("3 of 3 pairs in the paper's order; 2 of the 2 whose measured difference is shown (p < 0.05); Kendall's tau-b +1.00."),
            "GG-CNN and GR-ConvNet 1 point apart are not told apart: {md}"
        );
        assert!(!md.contains("- Acc:"), "two rows with an Acc: no line\n{md}");
        assert_eq!(orderings_markdown(&rows[..2]), "");
        assert_eq!(
            ranking(&[ranked("a", 1, 2, 5.0), ranked("b", 1, 2, 5.0)], |r| r.paper),
            "a = b"
        );
    }
}
