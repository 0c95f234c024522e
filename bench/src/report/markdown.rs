//! Table I as Markdown (`table.md`), with the posture, prediction, ordering, reference and
//! wall-time sections.

use std::fmt::Write as _;

use super::{MethodStats, PAIRS, TableRow};
use crate::config::PAPER_FAMILIES;
use crate::metatest::Promises;
use crate::paper::{paper_row, title};
use crate::pipeline::StageRecord;
use crate::stats::{Interval, Verdict};
use crate::{Method, Split};

fn fmt_num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.0}")
    } else {
        "–".into()
    }
}

/// A total with its interval: `13314 [12688, 13921]`, or the total alone without one.
pub(crate) fn with_interval(total: f64, interval: Option<Interval>) -> String {
    match interval {
        Some(i) => format!("{} [{}, {}]", fmt_num(total), fmt_num(i.lo), fmt_num(i.hi)),
        None => fmt_num(total),
    }
}

impl TableRow {
    /// A method's total with its interval ([`with_interval`]), `–` when it did not run.
    pub(crate) fn total_cell(&self, m: Method) -> String {
        self.methods
            .iter()
            .find(|x| x.method == m)
            .map_or("–".into(), |x| with_interval(x.total, x.interval))
    }

    /// A method's steps upside down or rolling, in % of the row's environment steps, when it
    /// ran and its posture was counted.
    pub(crate) fn flipped_percent(&self, m: Method) -> Option<f64> {
        let p = self.methods.iter().find(|x| x.method == m)?.posture?;
        Some(100.0 * p.either as f64 / self.env_steps.max(1) as f64)
    }

    /// The totals of Table I's methods and the reference alone
    /// ([`Method::TABLE_AND_REFERENCE`]), as cells joined by ` | `.
    pub(crate) fn total_cells(&self) -> String {
        Method::TABLE_AND_REFERENCE
            .map(|m| self.total_cell(m))
            .join(" | ")
    }
}

/// One cell of the ordering table: the verdict of the paired interval, or, without one (too
/// few seeds), the plain comparison of the totals, marked as such.
fn ordering_cell(row: &TableRow, a: Method, b: Method, strict: bool) -> String {
    let Some(d) = row.paired(a, b) else {
        return "–".into();
    };
    match d.verdict {
        Verdict::NoInterval => {
            let holds = if strict {
                d.total > 0.0
            } else {
                d.total >= 0.0
            };
            format!(
                "{} (totals only: {} seeds, no interval)",
                if holds { "yes" } else { "no" },
                d.seeds
            )
        }
        v => v.word().to_string(),
    }
}

/// The interpretation note printed under every table.
pub const INTERPRETATION: &str = "Total reward during meta-testing, summed over every step of \
every test task and seed (the paper's reading: env steps = tasks × steps × seeds). In brackets, \
its 95 % interval: a percentile bootstrap over seeds, the independent unit (10 000 resamples of \
the per-seed totals, seeded by `plot.bootstrap_seed`); with 5 seeds it is coarse, and with fewer \
no interval is given. A new task every `steps_per_task` control steps, online adaptation every \
step; when the robot falls the environment is reset and the run continues until all steps are \
done.";

/// The table as Markdown.
pub fn markdown(rows: &[TableRow], stages: &[StageRecord]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Table I — total reward during meta-testing (ours, then the paper's)\n"
    );
    if rows.iter().any(|r| r.split == Split::Validation) {
        let _ = writeln!(
            s,
            "**The validation split**: the test tasks under seeds the published tables never \
             use, then the families' own validation tasks. For choosing settings, not for \
             publication.\n"
        );
    }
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
        .filter(|m| *m != Method::Reference && m.in_table())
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
            let _ = write!(s, " {} |", r.total_cell(*m));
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
    paired_section(&mut s, rows);
    // Without a MAC column there is no ordering to check (a run of the baselines alone).
    if !macs.is_empty() {
        let _ = write!(
            s,
            "\n## The paper's ordering\n\nFrom the paired intervals above: *holds* when the \
             interval of the difference lies above zero, *fails* when below, *not resolved* \
             when it contains zero.\n\n| Environment |"
        );
        for m in &macs {
            let _ = write!(s, " {m} ≥ FMPC | {m} > RMPC (paper: not on Ant-gravity) |");
        }
        let _ = writeln!(s, "\n|{}", "---|".repeat(1 + 2 * macs.len()));
        for r in rows {
            let _ = write!(s, "| {} |", r.title);
            for &m in &macs {
                let _ = write!(
                    s,
                    " {} | {} |",
                    ordering_cell(r, m, Method::Fmpc, false),
                    ordering_cell(r, m, Method::Rmpc, true)
                );
            }
            let _ = writeln!(s);
        }
    }
    ratio_section(&mut s, rows, &methods);
    per_task_section(&mut s, rows, &methods);
    per_task_posture_section(&mut s, rows, &methods);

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

/// The paired differences of [`PAIRS`] that ran, one column each.
fn paired_section(s: &mut String, rows: &[TableRow]) {
    let pairs: Vec<(Method, Method)> = PAIRS
        .into_iter()
        .filter(|(a, b)| rows.iter().any(|r| r.paired(*a, *b).is_some()))
        .collect();
    if pairs.is_empty() {
        return;
    }
    let _ = write!(
        s,
        "\n## Paired differences (same tasks and seeds)\n\nThe difference of two methods' \
         totals over the same (task, seed) episodes, with the 95 % bootstrap interval of the \
         per-seed differences and its verdict.\n\n| Environment | seeds |"
    );
    for (a, b) in &pairs {
        let _ = write!(s, " {a} − {b} |");
    }
    let _ = writeln!(s, "\n|{}", "---|".repeat(2 + pairs.len()));
    for r in rows {
        let _ = write!(s, "| {} | {} |", r.title, r.seeds);
        for (a, b) in &pairs {
            match r.paired(*a, *b) {
                Some(d) => {
                    let _ = write!(
                        s,
                        " {} ({}) |",
                        with_interval(d.total, d.interval),
                        d.verdict.word()
                    );
                }
                None => s.push_str(" – |"),
            }
        }
        let _ = writeln!(s);
    }
}

/// Ours as a share of the paper's figure, per method the paper has.
fn ratio_section(s: &mut String, rows: &[TableRow], methods: &[Method]) {
    let with_paper: Vec<Method> = methods
        .iter()
        .copied()
        .filter(|m| {
            rows.iter().any(|r| {
                r.methods
                    .iter()
                    .any(|x| x.method == *m && x.paper.is_some())
            })
        })
        .collect();
    if with_paper.is_empty() {
        return;
    }
    let _ = write!(s, "\n## Ours / paper\n\n| Environment |");
    for m in &with_paper {
        let _ = write!(s, " {m} |");
    }
    let _ = writeln!(s, "\n|{}", "---|".repeat(1 + with_paper.len()));
    for r in rows {
        let _ = write!(s, "| {} |", r.title);
        for m in &with_paper {
            let cell = r
                .methods
                .iter()
                .find(|x| x.method == *m)
                .and_then(|x| Some((x.total, x.paper?)))
                .filter(|(_, p)| p.abs() > 0.0)
                .map_or("–".into(), |(t, p)| {
                    let scale = match r.paper_env_steps {
                        Some(n) if n != r.env_steps && r.env_steps > 0 => {
                            n as f64 / r.env_steps as f64
                        }
                        _ => 1.0,
                    };
                    format!("{:.2}", t * scale / p)
                });
            let _ = write!(s, " {cell} |");
        }
        let _ = writeln!(s);
    }
    if rows
        .iter()
        .any(|r| r.paper_env_steps.is_some_and(|n| n != r.env_steps))
    {
        let _ = writeln!(
            s,
            "\nWhere a row runs fewer episodes than the paper, its total is scaled to the \
             paper's env steps before the ratio."
        );
    }
}

/// Each method's total per test task (all seeds), so a reader sees where a method wins or loses.
fn per_task_section(s: &mut String, rows: &[TableRow], methods: &[Method]) {
    if !rows.iter().any(|r| r.task_names.len() > 1) {
        return;
    }
    let _ = write!(
        s,
        "\n## Per test task (total over seeds)\n\n| Environment | task |"
    );
    for m in methods {
        let _ = write!(s, " {m} |");
    }
    let _ = writeln!(s, "\n|{}", "---|".repeat(2 + methods.len()));
    for r in rows {
        for (i, name) in r.task_names.iter().enumerate() {
            let _ = write!(s, "| {} | {name} |", r.title);
            for m in methods {
                let v = r
                    .methods
                    .iter()
                    .find(|x| x.method == *m)
                    .and_then(|x| x.per_task.get(i).copied());
                let _ = write!(s, " {} |", v.map_or("–".into(), fmt_num));
            }
            let _ = writeln!(s);
        }
    }
}

/// Each method's posture per test task: where it lies on its back, and from which step on.
fn per_task_posture_section(s: &mut String, rows: &[TableRow], methods: &[Method]) {
    let probed = |r: &TableRow| r.methods.iter().any(|m| !m.per_task_posture.is_empty());
    if !rows.iter().any(probed) {
        return;
    }
    let _ = write!(
        s,
        "\n## Per test task: steps upside down or rolling, and the first step upside down of \
         each seed\n\nThe share of the task's steps with the torso upside down or rolling, then \
         per seed the first step after which it was upside down (– when it never was).\n\n\
         | Environment | task |"
    );
    for m in methods {
        let _ = write!(s, " {m} |");
    }
    let _ = writeln!(s, "\n|{}", "---|".repeat(2 + methods.len()));
    for r in rows.iter().filter(|r| probed(r)) {
        for (i, name) in r.task_names.iter().enumerate() {
            let _ = write!(s, "| {} | {name} |", r.title);
            for m in methods {
                let cell = r
                    .methods
                    .iter()
                    .find(|x| x.method == *m)
                    .and_then(|x| x.per_task_posture.get(i))
                    .map_or("–".into(), |p| {
                        let firsts: Vec<String> = p
                            .first_upside_down
                            .iter()
                            .map(|f| f.map_or("–".into(), |t| t.to_string()))
                            .collect();
                        format!(
                            "{:.1} % · {}",
                            100.0 * p.counts.either as f64 / p.steps.max(1) as f64,
                            firsts.join(", ")
                        )
                    });
                let _ = write!(s, " {cell} |");
            }
            let _ = writeln!(s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::fixtures::{row_of, stats};

    #[test]
    fn per_task_posture_gives_the_share_and_each_seeds_first_flip() {
        let mut mac = stats(Method::Mac, &[1.0, 2.0]);
        mac.per_task_posture = vec![crate::report::TaskPosture {
            steps: 1000,
            counts: crate::metatest::PostureCounts {
                upside_down: 300,
                rolling: 50,
                either: 325,
            },
            first_upside_down: vec![Some(56), None],
        }];
        let mut s = String::new();
        per_task_posture_section(&mut s, &[row_of(vec![mac])], &[Method::Mac]);
        assert!(s.contains("| F | t | 32.5 % · 56, – |"), "{s}");
        // Summaries without the field (written before it) render no section.
        let mut none = String::new();
        let old = row_of(vec![stats(Method::Mac, &[1.0, 2.0])]);
        per_task_posture_section(&mut none, &[old], &[Method::Mac]);
        assert!(none.is_empty());
    }

    #[test]
    fn orderings_come_from_the_paired_intervals() {
        let row = row_of(vec![
            stats(Method::Rmpc, &[20.0, 30.0, 25.0, 22.0, 28.0]),
            stats(Method::Fmpc, &[-80.0, -90.0, -70.0, -85.0, -75.0]),
            stats(Method::Mac, &[21.0, 29.0, 90.0, -40.0, 31.0]),
        ]);
        assert_eq!(
            ordering_cell(&row, Method::Mac, Method::Fmpc, false),
            "holds"
        );
        assert_eq!(
            ordering_cell(&row, Method::Mac, Method::Rmpc, true),
            "not resolved"
        );
        assert_eq!(
            ordering_cell(&row, Method::Fmpc, Method::Rmpc, true),
            "fails"
        );
        assert_eq!(
            ordering_cell(&row, Method::MacPaper, Method::Rmpc, true),
            "–"
        );
        let two = row_of(vec![
            stats(Method::Rmpc, &[1.0, 2.0]),
            stats(Method::Mac, &[3.0, 4.0]),
        ]);
        assert_eq!(
            ordering_cell(&two, Method::Mac, Method::Rmpc, true),
            "yes (totals only: 2 seeds, no interval)"
        );
    }

    #[test]
    fn the_table_prints_intervals_and_the_ordering_section_needs_a_mac_column() {
        let fmpc = [400.0, 420.0, 380.0, 410.0, 419.0];
        let text = markdown(&[row_of(vec![stats(Method::Fmpc, &fmpc)])], &[]);
        let i = crate::stats::bootstrap_sum(&fmpc, 0).expect("interval");
        assert!(
            text.contains(&format!("| 2029 [{:.0}, {:.0}] |", i.lo, i.hi)),
            "{text}"
        );
        assert!(!text.contains("The paper's ordering"), "{text}");
        let with_mac = row_of(vec![
            stats(Method::Fmpc, &fmpc),
            stats(Method::Mac, &[1800.0; 5]),
        ]);
        let text = markdown(&[with_mac], &[]);
        assert!(text.contains("## The paper's ordering"), "{text}");
        assert!(text.contains("MAC ≥ FMPC"), "{text}");
        assert!(text.contains("## Paired differences"), "{text}");
        assert!(text.contains("(holds)"), "{text}");
    }

    #[test]
    fn the_reference_alone_has_a_column_but_no_paper_figure() {
        let row = row_of(vec![
            stats(Method::Fmpc, &[2029.0]),
            stats(Method::Mac, &[9000.0]),
            stats(Method::Reference, &[12000.0]),
        ]);
        let text = markdown(&[row], &[]);
        let header = text
            .lines()
            .find(|l| l.starts_with("| Environment | tasks"))
            .unwrap();
        assert!(header.contains("| Reference alone |"), "{header}");
        assert!(!header.contains("paper Reference"), "{header}");
        assert!(text.contains("| 12000 |"), "{text}");
        assert!(
            text.contains("## MAC against its reference alone"),
            "{text}"
        );
        assert!(text.contains("| F | 12000 | 9000 | 75 % |"), "{text}");
        // Without a MAC column there is nothing to compare with it.
        let alone = row_of(vec![stats(Method::Reference, &[12000.0])]);
        assert!(!markdown(&[alone], &[]).contains("against its reference"));
    }

    #[test]
    fn a_validation_table_says_so() {
        let mut row = row_of(vec![stats(Method::Mac, &[1.0])]);
        assert!(!markdown(std::slice::from_ref(&row), &[]).contains("validation split"));
        row.split = Split::Validation;
        assert!(markdown(&[row], &[]).contains("The validation split"));
    }
}
