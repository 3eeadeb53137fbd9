//! Where dynamics shaping and the classical grasp metrics agree: for the top grasps of the
//! built-ins' plans, the Spearman rank correlation between `c` and each classical metric (the
//! table of docs/model.md), and the metrics of each scenario's own grasp and of the planned best.
//! The table is printed by the ignored test:
//!
//!     cargo test -p dynshape --lib -- --ignored metrics_table --nocapture
//!
//! Every metric is "larger is better", as `c` is for the planner: a positive correlation means the
//! metric orders the planned grasps as `c` does.

use super::{AnalyzeRequest, Hooks, Input, PlanFlags, PlanRequest, PlanResult, Source, analyze, plan};
use crate::analysis::Analysis;

/// The classical metrics of an analysis, in the table's column order.
const COLUMNS: [&str; 6] = ["sigma_min", "isotropy", "eps_L1", "eps_Linf", "vol_L1", "manipulability"];

fn metrics(a: &Analysis) -> [Option<f64>; 6] {
    let g = a.grasp_matrix_metrics.as_ref();
    let w = a.wrench_space_metrics.as_ref();
    [
        g.map(|g| g.min_singular_value),
        g.map(|g| g.isotropy),
        w.map(|w| w.epsilon_l1),
        w.map(|w| w.epsilon_linf),
        w.map(|w| w.volume_l1),
        a.manipulability.as_ref().map(|m| m.manipulability),
    ]
}

/// Ranks from 1, ties sharing their mean rank.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]).then(a.cmp(&b)));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        for &k in &idx[i..=j] {
            r[k] = (i + j) as f64 / 2.0 + 1.0;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rho: Pearson's correlation of the ranks; `None` when either is constant.
fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    let (rx, ry) = (ranks(x), ranks(y));
    let n = rx.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    (sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
}

/// The plan's top rows of `name` (`plan.top_k = top`): `c` and the analysis of each.
fn planned_rows(name: &str, top: usize) -> Vec<(f64, Analysis)> {
    let request = PlanRequest {
        input: Input { source: Source::Named(name.into()), overrides: Vec::new() },
        flags: PlanFlags { top: Some(top), paper_literal: false, refine: None },
        budget: None,
        json: false,
        out: None,
        checkpoint: None,
        resume: None,
        keep_interrupted: false,
    };
    match plan(&request, Hooks::SILENT).expect("plans").value {
        PlanResult::Planar(p) => p.top.iter().map(|g| (g.grasp.condition_number, g.grasp.analysis.clone())).collect(),
        PlanResult::Spatial(p) => p.top.iter().map(|g| (g.condition_number, g.analysis.clone())).collect(),
        PlanResult::Interrupted => Vec::new(),
    }
}

fn cells(c: Option<f64>, a: &Analysis) -> String {
    let m: Vec<String> = metrics(a).iter().map(|m| m.map_or("-".into(), |v| format!("{v:.4e}"))).collect();
    format!("{} | {}", c.map_or("-".into(), |c| format!("{c:.4}")), m.join(" | "))
}

#[test]
fn spearman_of_known_orders() {
    let x = [1.0, 2.0, 3.0, 4.0, 5.0];
    assert_eq!(spearman(&x, &[10.0, 20.0, 30.0, 40.0, 50.0]), Some(1.0));
    assert_eq!(spearman(&x, &[5.0, 4.0, 3.0, 2.0, 1.0]), Some(-1.0));
    // Ties share their mean rank: ranks of [1, 2, 2, 3] are [1, 2.5, 2.5, 4].
    assert_eq!(ranks(&[1.0, 2.0, 2.0, 3.0]), vec![1.0, 2.5, 2.5, 4.0]);
    // d = rank differences (0, 0, 1, -1, 0): 1 - 6 sum d^2 / (n (n^2 - 1)) = 1 - 12 / 120.
    let r = spearman(&x, &[1.0, 2.0, 4.0, 3.0, 5.0]).unwrap();
    assert!((r - 0.9).abs() < 1e-12);
    assert_eq!(spearman(&x, &[1.0; 5]), None);
}

#[test]
fn every_plan_row_carries_the_classical_metrics() {
    for row in planned_rows("peg", 5) {
        let w = row.1.wrench_space_metrics.expect("wrench-space metrics");
        assert_eq!(w.friction_pyramid_edges, 2);
        assert!(w.epsilon_l1 > 0.0 && w.epsilon_linf >= w.epsilon_l1, "{w:?}");
        assert!(row.1.manipulability.expect("manipulability").manipulability > 0.0);
    }
}

#[test]
#[ignore = "prints the table of docs/model.md (plans three built-ins)"]
fn metrics_table() {
    let top = 20;
    println!("| scenario | rows | {} |", COLUMNS.join(" | "));
    println!("|---|---|{}", "---|".repeat(COLUMNS.len()));
    let mut details = Vec::new();
    for name in ["peg", "hexagon", "trifinger_peg"] {
        let rows = planned_rows(name, top);
        let c: Vec<f64> = rows.iter().map(|r| r.0).collect();
        let rho: Vec<String> = (0..COLUMNS.len())
            .map(|k| {
                let m: Vec<Option<f64>> = rows.iter().map(|r| metrics(&r.1)[k]).collect();
                if rows.len() < 3 || m.iter().any(Option::is_none) {
                    return "-".to_string();
                }
                let m: Vec<f64> = m.into_iter().flatten().collect();
                spearman(&c, &m).map_or("- (constant)".to_string(), |r| format!("{r:+.2}"))
            })
            .collect();
        println!("| {name} | {} | {} |", rows.len(), rho.join(" | "));
        let input = Input { source: Source::Named(name.into()), overrides: Vec::new() };
        let nominal = analyze(&AnalyzeRequest { input, json: false, out: None }).expect("analyses").value;
        details.push((name, nominal, rows.into_iter().next()));
    }
    println!();
    println!("| scenario | grasp | c | {} |", COLUMNS.join(" | "));
    println!("|---|---|---|{}", "---|".repeat(COLUMNS.len()));
    for (name, nominal, best) in &details {
        println!("| {name} | nominal | {} |", cells(nominal.condition_number, nominal));
        if let Some((c, a)) = best {
            println!("| {name} | planned best | {} |", cells(Some(*c), a));
        }
    }
}
