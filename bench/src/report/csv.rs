//! The CSV files: the table (`table.csv`, one line per family and method) and the per-step
//! rewards of every episode (`rewards/<family>.csv`).

use std::fmt::Write as _;

use super::{FamilyOutcome, TableRow};

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The table as CSV, one line per (family, method).
pub fn table_csv(rows: &[TableRow]) -> String {
    let mut s = String::from(
        "family,title,tasks,env_steps,method,total,std,per_seed_mean,per_seed_std,per_step,\
         paper_total,paper_env_steps,episodes,resets,terminations,upside_down_steps,\
         rolling_steps,upside_down_or_rolling_steps,interval_lo,interval_hi\n",
    );
    let opt = |x: Option<String>| x.unwrap_or_default();
    for r in rows {
        for m in &r.methods {
            let p = m.posture;
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                r.family,
                csv_field(&r.title),
                r.tasks,
                r.env_steps,
                m.method.as_str(),
                m.total,
                m.std,
                m.per_seed_mean,
                m.per_seed_std,
                m.per_step,
                opt(m.paper.map(|x| x.to_string())),
                opt(r.paper_env_steps.map(|x| x.to_string())),
                m.episodes,
                m.resets,
                m.terminations,
                opt(p.map(|p| p.upside_down.to_string())),
                opt(p.map(|p| p.rolling.to_string())),
                opt(p.map(|p| p.either.to_string())),
                opt(m.interval.map(|i| i.lo.to_string())),
                opt(m.interval.map(|i| i.hi.to_string())),
            );
        }
    }
    s
}

/// Per-step rewards of every episode of a family as CSV, with the training embedding the
/// adaptation of each step started from (`embedding`, −1 for the MLP: the one actually used,
/// whatever `adapt.selection` says).
pub fn rewards_csv(o: &FamilyOutcome) -> String {
    let mut s = String::from(
        "family,method,task,task_name,seed,planner_seed,step,reward,env_reset,up_z,tilt_rate,embedding,predicted_reward\n",
    );
    for eps in o.episodes.values() {
        for e in eps {
            let name = csv_field(&e.task_name);
            for (t, r) in e.rewards.iter().enumerate() {
                let reset = u8::from(e.resets.contains(&t));
                let (u, w) = match (e.up_z.get(t), e.tilt_rate.get(t)) {
                    (Some(u), Some(w)) => (u.to_string(), w.to_string()),
                    _ => (String::new(), String::new()),
                };
                let emb = e.likely_task.get(t).map_or(String::new(), i32::to_string);
                let pred = e
                    .predicted_rewards
                    .get(t)
                    .map_or(String::new(), f64::to_string);
                let _ = writeln!(
                    s,
                    "{},{},{},{name},{},{},{t},{r},{reset},{u},{w},{emb},{pred}",
                    e.family,
                    e.method.as_str(),
                    e.task,
                    e.seed,
                    e.planner_seed
                );
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quotes_commas() {
        assert_eq!(csv_field("a, b"), "\"a, b\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
