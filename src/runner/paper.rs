//! The paper's Table I ("Meta-testing in different environments": total reward during
//! meta-testing), to print beside our numbers.

use super::Method;

/// One row of the paper's Table I.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// Our family name.
    pub family: &'static str,
    /// The paper's environment name.
    pub title: &'static str,
    /// Number of test tasks `j`.
    pub tasks: usize,
    /// Environment steps: tasks × 500 steps × 5 seeds.
    pub env_steps: usize,
    /// Total reward of RMPC, FMPC and MAC.
    pub totals: [f64; 3],
    /// The paper's footnote, if any.
    pub note: Option<&'static str>,
}

impl PaperRow {
    /// The paper's total for `method`.
    pub fn total(&self, method: Method) -> f64 {
        match method {
            Method::Rmpc => self.totals[0],
            Method::Fmpc => self.totals[1],
            Method::Mac => self.totals[2],
        }
    }
}

/// Table I of the paper, in its row order.
pub const TABLE_I: [PaperRow; 4] = [
    PaperRow {
        family: "ant_gravity",
        title: "Ant-gravity",
        tasks: 8,
        env_steps: 20_000,
        totals: [18_840.0, 5_981.0, 10_838.0],
        note: Some("RMPC: the robot jumps and rolls, which earns high reward"),
    },
    PaperRow {
        family: "ant_disabled",
        title: "Ant-disabled",
        tasks: 1,
        env_steps: 2_500,
        totals: [2_001.0, 1_856.0, 2_397.0],
        note: None,
    },
    PaperRow {
        family: "half_cheetah_disabled",
        title: "HalfCheetah-disabled",
        tasks: 2,
        env_steps: 5_000,
        totals: [2_109.0, 9_762.0, 10_513.0],
        note: None,
    },
    PaperRow {
        family: "half_cheetah_pier",
        title: "HalfCheetah-pier",
        tasks: 2,
        env_steps: 5_000,
        totals: [2_570.0, 4_342.0, 4_393.0],
        note: None,
    },
];

/// The paper's row for `family`, if the paper has one.
pub fn paper_row(family: &str) -> Option<&'static PaperRow> {
    TABLE_I.iter().find(|r| r.family == family)
}

/// Display name of a family: the paper's name, or our own name.
pub fn title(family: &str) -> String {
    match paper_row(family) {
        Some(r) => r.title.to_string(),
        None => match family {
            "half_cheetah_pier_blocks" => "HalfCheetah-pier (blocks)".into(),
            other => other.to_string(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn env_steps_are_tasks_times_500_times_5() {
        for r in TABLE_I {
            assert_eq!(r.env_steps, r.tasks * 500 * 5, "{}", r.title);
        }
        assert_eq!(paper_row("half_cheetah_pier").map(|r| r.tasks), Some(2));
        assert_eq!(title("toy"), "toy");
    }
}
