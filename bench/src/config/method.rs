//! The meta-test methods of Table I, their names in presets and tables, and what each needs.

use serde::{Deserialize, Serialize};

use crate::{RunnerError, RunnerResult};

/// A meta-test method of Table I.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// REPTILE-trained plain MLP + random-shooting MPC.
    Rmpc,
    /// FAMLE ENN + random-shooting MPC.
    Fmpc,
    /// FAMLE ENN + the paper's Meta Adaptation Controller as the released code runs it
    /// ([`MacConfig::paper`](mac_rl::planner::MacConfig::paper), configured by `[mac_paper]`).
    MacPaper,
    /// FAMLE ENN + our Meta Adaptation Controller (`[mac]`: delta similarity, reward weight,
    /// reference-centred candidates, std floor; README "Deviations from the paper").
    Mac,
    /// The family's reference policy acting alone on the test tasks: no model, no planner, no
    /// adaptation. Not a method of the paper: the bar MAC, which follows the reference, has to
    /// clear. Off by default (`test.methods`).
    Reference,
    /// Beyond the paper: FMPC on an ensemble of K ENNs ([`mac_rl::model::Ensemble`], PETS),
    /// each meta-trained with REPTILE on a bootstrap of the data, planned by `[fmpc_ensemble]`
    /// (FMPC's planner when unset) and configured by `[ensemble]`. Off by default.
    FmpcEnsemble,
    /// Beyond the paper: our MAC (`[mac]`) on the same ensemble, its candidates predicted by
    /// every member. Off by default.
    MacEnsemble,
}

impl Method {
    /// The methods of the paper's Table I in the table's column order (the default
    /// `test.methods`).
    pub const TABLE: [Method; 4] = [Method::Rmpc, Method::Fmpc, Method::MacPaper, Method::Mac];

    /// Table I's methods and the reference alone, in column order: the five totals of every
    /// published table.
    pub const TABLE_AND_REFERENCE: [Method; 5] = [
        Method::Rmpc,
        Method::Fmpc,
        Method::MacPaper,
        Method::Mac,
        Method::Reference,
    ];

    /// The methods beyond the paper (the "Beyond the paper" table), in column order.
    pub const BEYOND: [Method; 2] = [Method::FmpcEnsemble, Method::MacEnsemble];

    /// Every method in column order: Table I's, the reference alone, then those beyond the
    /// paper.
    pub const ALL: [Method; 7] = [
        Method::Rmpc,
        Method::Fmpc,
        Method::MacPaper,
        Method::Mac,
        Method::Reference,
        Method::FmpcEnsemble,
        Method::MacEnsemble,
    ];

    /// Lower-case name used in files and configs ("rmpc").
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Rmpc => "rmpc",
            Method::Fmpc => "fmpc",
            Method::MacPaper => "mac_paper",
            Method::Mac => "mac",
            Method::Reference => "reference",
            Method::FmpcEnsemble => "fmpc_ensemble",
            Method::MacEnsemble => "mac_ensemble",
        }
    }

    /// Column title ("RMPC").
    pub fn label(self) -> &'static str {
        match self {
            Method::Rmpc => "RMPC",
            Method::Fmpc => "FMPC",
            Method::MacPaper => "MAC (paper)",
            Method::Mac => "MAC",
            Method::Reference => "Reference alone",
            Method::FmpcEnsemble => "FMPC ensemble",
            Method::MacEnsemble => "MAC ensemble",
        }
    }

    /// Whether the method runs on the ensemble of ENNs (`[ensemble]`).
    pub fn uses_ensemble(self) -> bool {
        matches!(self, Method::FmpcEnsemble | Method::MacEnsemble)
    }

    /// Whether the method is one of the paper's Table I or the reference alone (not beyond
    /// the paper).
    pub fn in_table(self) -> bool {
        !self.uses_ensemble()
    }

    /// Whether the method runs on the single ENN.
    pub fn uses_enn(self) -> bool {
        matches!(self, Method::Fmpc | Method::MacPaper | Method::Mac)
    }

    /// Whether the method runs on the plain MLP.
    pub fn uses_mlp(self) -> bool {
        matches!(self, Method::Rmpc)
    }

    /// Whether the method needs the family's reference policy (the reference stage).
    pub fn uses_reference(self) -> bool {
        matches!(
            self,
            Method::Mac | Method::MacPaper | Method::Reference | Method::MacEnsemble
        )
    }

    /// Whether the method starts from the reference task's embedding (the MAC methods), so the
    /// reference task must be a training task.
    pub fn uses_reference_embedding(self) -> bool {
        matches!(self, Method::Mac | Method::MacPaper | Method::MacEnsemble)
    }
}

impl std::str::FromStr for Method {
    type Err = RunnerError;

    /// Parses the lower-case name ([`Method::as_str`]).
    fn from_str(s: &str) -> RunnerResult<Self> {
        Method::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| {
                RunnerError::Config(format!(
                    "unknown method `{s}` (known: {})",
                    Method::ALL.map(Method::as_str).join(", ")
                ))
            })
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}
