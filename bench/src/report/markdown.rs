//! Table I as Markdown (`table.md`), with the posture, prediction, ordering, reference and
//! wall-time sections.

use std::fmt::Write as _;

use super::{MethodStats, TableRow};
use crate::Method;
use crate::config::PAPER_FAMILIES;
use crate::metatest::Promises;
use crate::paper::{paper_row, title};
use crate::pipeline::StageRecord;

fn fmt_num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.0}")
    } else {
        "–".into()
    }
}

fn yes_no(b: Option<bool>) -> &'static str {
    match b {
        Some(true) => "yes",
        Some(false) => "no",
        None => "–",
    }
}

/// One cell of the ordering table: yes / no, marked when the MAC method `mac` and `other` differ
/// by less than the larger of their spreads, so a reader does not take noise for an ordering.
fn ordering_cell(row: &TableRow, holds: Option<bool>, mac: Method, other: Method) -> String {
    let stats = |m: Method| row.methods.iter().find(|s| s.method == m);
    let close = stats(mac)
        .zip(stats(other))
        .is_some_and(|(a, b)| (a.total - b.total).abs() < a.std.max(b.std));
    let word = yes_no(holds);
    if close && holds.is_some() {
        format!("{word} (within the spread)")
    } else {
        word.to_string()
    }
}

/// The interpretation note printed under every table.
pub const INTERPRETATION: &str = "Total reward during meta-testing, summed over every step of \
every test task and seed (the paper's reading: env steps = tasks × steps × seeds). Ours: that \
sum ± the standard deviation over seeds of the per-seed totals scaled by the number of seeds \
(the spread of what the table would show if every seed behaved like that one). A new task every \
`steps_per_task` control steps, online adaptation every step; when the robot falls the \
environment is reset and the run continues until all steps are done.";

/// The table as Markdown.
pub fn markdown(rows: &[TableRow], stages: &[StageRecord]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Table I — total reward during meta-testing (ours, then the paper's)\n"
    );
    let methods: Vec<Method> = Method::ALL
        .into_iter()
        .filter(|m| {
            rows.iter()
                .any(|r| r.methods.iter().any(|x| x.method == *m))
        })
        .collect();
    // The paper has one MAC: both MAC columns of ours compare with it, shown once.
    let paper_methods: Vec<Method> = methods
        .iter()
        .copied()
        .filter(|m| *m != Method::MacPaper || !methods.contains(&Method::Mac))
        .filter(|m| *m != Method::Reference)
        .collect();
    let _ = write!(s, "| Environment | tasks | env steps |");
    for m in &methods {
        let _ = write!(s, " {m} |");
    }
    for m in &paper_methods {
        let name = if *m == Method::MacPaper {
            Method::Mac
        } else {
            *m
        };
        let _ = write!(s, " paper {name} |");
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "|{}",
        "---|".repeat(3 + methods.len() + paper_methods.len())
    );
    for r in rows {
        let steps = match r.paper_env_steps {
            Some(p) if p != r.env_steps => format!("{} (paper {p})", r.env_steps),
            _ => r.env_steps.to_string(),
        };
        let _ = write!(s, "| {} | {} | {steps} |", r.title, r.tasks);
        for m in &methods {
            match r.methods.iter().find(|x| x.method == *m) {
                Some(x) => {
                    let _ = write!(s, " {} ± {} |", fmt_num(x.total), fmt_num(x.std));
                }
                None => s.push_str(" – |"),
            }
        }
        for m in &paper_methods {
            let p = r
                .methods
                .iter()
                .find(|x| x.method == *m)
                .and_then(|x| x.paper)
                .or_else(|| paper_row(&r.family).and_then(|p| p.total(*m)));
            let _ = write!(s, " {} |", p.map_or("–".into(), fmt_num));
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "\n{INTERPRETATION}");
    if rows.iter().any(|r| r.family == PAPER_FAMILIES[0]) {
        let _ = writeln!(
            s,
            "\nPaper footnote (Ant-gravity, RMPC): the robot jumps and rolls, which earns high reward."
        );
    }

    let with_posture: Vec<&TableRow> = rows
        .iter()
        .filter(|r| r.methods.iter().any(|m| m.posture.is_some()))
        .collect();
    if !with_posture.is_empty() {
        let _ = writeln!(
            s,
            "\n## Steps with the torso upside down or rolling (of env steps)\n"
        );
        let _ = write!(s, "| Environment |");
        for m in &methods {
            let _ = write!(s, " {m} |");
        }
        let _ = writeln!(s);
        let _ = writeln!(s, "|{}", "---|".repeat(1 + methods.len()));
        for r in with_posture {
            let _ = write!(s, "| {} |", r.title);
            for m in &methods {
                match r
                    .methods
                    .iter()
                    .find(|x| x.method == *m)
                    .and_then(|x| x.posture)
                {
                    Some(p) => {
                        let pct = 100.0 * p.either as f64 / r.env_steps.max(1) as f64;
                        let _ = write!(
                            s,
                            " {} ({pct:.1} %; upside down {}, rolling {}) |",
                            p.either, p.upside_down, p.rolling
                        );
                    }
                    None => s.push_str(" – |"),
                }
            }
            let _ = writeln!(s);
        }
    }

    let promised: Vec<(&TableRow, &MethodStats, Promises)> = rows
        .iter()
        .flat_map(|r| r.methods.iter().map(move |m| (r, m)))
        .filter_map(|(r, m)| Some((r, m, m.promises?)))
        .collect();
    if !promised.is_empty() {
        let _ = writeln!(
            s,
            "\n## Reward per step: predicted by the adapted model when planned / obtained\n\n\
             Where the prediction exceeds what the step earned, the planner is exploiting the \
             model's errors.\n\n\
             | Environment | method | upright steps | predicted | obtained | upside-down or rolling \
             steps | predicted | obtained |\n|---|---|---|---|---|---|---|---|"
        );
        let per = |x: f64, n: usize| {
            if n == 0 {
                "–".to_string()
            } else {
                format!("{:.3}", x / n as f64)
            }
        };
        for (r, m, p) in promised {
            let (u, f) = (p.upright, p.flipped);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                r.title,
                m.method,
                u.steps,
                per(u.predicted, u.steps),
                per(u.obtained, u.steps),
                f.steps,
                per(f.predicted, f.steps),
                per(f.obtained, f.steps)
            );
        }
    }

    let macs: Vec<Method> = [Method::MacPaper, Method::Mac]
        .into_iter()
        .filter(|m| methods.contains(m))
        .collect();
    // Without a MAC column there is no ordering to check (a run of the baselines alone).
    if !macs.is_empty() {
        let _ = write!(s, "\n## The paper's ordering\n\n| Environment |");
        for m in &macs {
            let _ = write!(s, " {m} ≥ FMPC | {m} > RMPC (paper: not on Ant-gravity) |");
        }
        let _ = writeln!(s, "\n|{}", "---|".repeat(1 + 2 * macs.len()));
        for r in rows {
            let _ = write!(s, "| {} |", r.title);
            for &m in &macs {
                let (ge_fmpc, gt_rmpc) = r.orderings(m);
                let _ = write!(
                    s,
                    " {} | {} |",
                    ordering_cell(r, ge_fmpc, m, Method::Fmpc),
                    ordering_cell(r, gt_rmpc, m, Method::Rmpc)
                );
            }
            let _ = writeln!(s);
        }
    }

    // MAC follows its reference: what the reference earns alone is the bar MAC has to clear.
    if methods.contains(&Method::Reference) && !macs.is_empty() {
        let _ = write!(
            s,
            "\n## MAC against its reference alone\n\n| Environment | reference alone |"
        );
        for m in &macs {
            let _ = write!(s, " {m} | {m} / reference alone |");
        }
        let _ = writeln!(s, "\n|{}", "---|".repeat(2 + 2 * macs.len()));
        for r in rows {
            let total = |m: Method| r.methods.iter().find(|x| x.method == m).map(|x| x.total);
            let reference = total(Method::Reference);
            let _ = write!(
                s,
                "| {} | {} |",
                r.title,
                reference.map_or("–".into(), fmt_num)
            );
            for &m in &macs {
                let ratio = match (total(m), reference) {
                    (Some(a), Some(b)) if b.abs() > 0.0 => format!("{:.0} %", 100.0 * a / b),
                    _ => "–".into(),
                };
                let _ = write!(s, " {} | {ratio} |", total(m).map_or("–".into(), fmt_num));
            }
            let _ = writeln!(s);
        }
    }

    if !stages.is_empty() {
        let _ = writeln!(
            s,
            "\n## Wall time per stage\n\n| Environment | stage | status | work (s) | this run (s) | result |\n|---|---|---|---|---|---|"
        );
        for st in stages {
            let _ = writeln!(
                s,
                "| {} | {} | {:?} | {:.1} | {:.1} | {} |",
                title(&st.family),
                st.stage,
                st.status,
                st.work_seconds,
                st.seconds,
                st.detail
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A method's figures with only the total and its spread set.
    fn stats(method: Method, total: f64, std: f64) -> MethodStats {
        MethodStats {
            method,
            total,
            std,
            per_seed: Vec::new(),
            per_seed_mean: 0.0,
            per_seed_std: 0.0,
            per_step: 0.0,
            paper: None,
            episodes: 5,
            resets: 0,
            terminations: 0,
            posture: None,
            promises: None,
        }
    }

    /// A row of one environment with the given methods and no ordering computed.
    fn row_of(methods: Vec<MethodStats>) -> TableRow {
        TableRow {
            family: "f".into(),
            title: "F".into(),
            tasks: 1,
            env_steps: 2500,
            paper_env_steps: None,
            methods,
            mac_ge_fmpc: None,
            mac_gt_rmpc: None,
            mac_paper_ge_fmpc: None,
            mac_paper_gt_rmpc: None,
        }
    }

    #[test]
    fn orderings_within_the_spread_are_marked() {
        let row = TableRow {
            mac_ge_fmpc: Some(true),
            mac_gt_rmpc: Some(true),
            ..row_of(vec![
                stats(Method::Rmpc, 114.0, 80.0),
                stats(Method::Fmpc, -400.0, 100.0),
                stats(Method::Mac, 134.0, 61.0),
            ])
        };
        let cell = |holds, other| ordering_cell(&row, holds, Method::Mac, other);
        assert_eq!(
            cell(row.mac_gt_rmpc, Method::Rmpc),
            "yes (within the spread)"
        );
        assert_eq!(cell(row.mac_ge_fmpc, Method::Fmpc), "yes");
        assert_eq!(cell(None, Method::Fmpc), "–");
    }

    #[test]
    fn the_ordering_section_needs_a_mac_column() {
        let baselines = row_of(vec![stats(Method::Fmpc, 2029.0, 137.0)]);
        let text = markdown(&[baselines], &[]);
        assert!(text.contains("2029 ± 137"), "{text}");
        assert!(!text.contains("The paper's ordering"), "{text}");
        let with_mac = row_of(vec![
            stats(Method::Fmpc, 2029.0, 137.0),
            stats(Method::Mac, 9000.0, 500.0),
        ]);
        let text = markdown(&[with_mac], &[]);
        assert!(text.contains("## The paper's ordering"), "{text}");
        assert!(text.contains("MAC ≥ FMPC"), "{text}");
    }

    #[test]
    fn the_reference_alone_has_a_column_but_no_paper_figure() {
        let row = row_of(vec![
            stats(Method::Fmpc, 2029.0, 137.0),
            stats(Method::Mac, 9000.0, 500.0),
            stats(Method::Reference, 12000.0, 300.0),
        ]);
        let text = markdown(&[row], &[]);
        let header = text
            .lines()
            .find(|l| l.starts_with("| Environment | tasks"))
            .unwrap();
        assert!(header.contains("| Reference alone |"), "{header}");
        assert!(!header.contains("paper Reference"), "{header}");
        assert!(text.contains("12000 ± 300"), "{text}");
        assert!(
            text.contains("## MAC against its reference alone"),
            "{text}"
        );
        assert!(text.contains("| F | 12000 | 9000 | 75 % |"), "{text}");
        // Without a MAC column there is nothing to compare with it.
        let alone = row_of(vec![stats(Method::Reference, 12000.0, 300.0)]);
        assert!(!markdown(&[alone], &[]).contains("against its reference"));
    }
}
