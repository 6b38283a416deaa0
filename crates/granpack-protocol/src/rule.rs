//! The rattler rule of a state and the stop reason of its record: small typed values whose
//! serialized forms are those of the booleans and strings they replace (old job files and
//! records read back unchanged, new ones are written byte for byte as before).

use serde::{Deserialize, Serialize};
use std::fmt;

/// Which rattler rule a state is measured with (SPEC §6): a grain with fewer than
/// [`RattlerRule::min_contacts`] force-carrying contacts is a rattler. Contacts formed with
/// friction hold a grain with 2 contacts; frictionless ones need 4.
///
/// Serialized as the boolean it replaces (`true` = frictional), and in checkpoint metadata as
/// the key `frictional_rule` with the value `"true"` or `"false"` ([`RattlerRule::META_KEY`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(from = "bool", into = "bool")]
pub enum RattlerRule {
    /// Contacts formed without friction: rattlers have fewer than 4 contacts.
    Frictionless,
    /// Contacts formed (or rearranged) with friction: rattlers have fewer than 2 contacts.
    Frictional,
}

impl RattlerRule {
    /// The checkpoint metadata key of the rule (value `"true"` or `"false"`).
    pub const META_KEY: &'static str = "frictional_rule";

    /// The rule of contacts formed with friction coefficient `friction` (frictional if > 0).
    pub fn of_friction(friction: f64) -> Self {
        Self::from(friction > 0.0)
    }

    /// Fewest force-carrying contacts of a grain that is not a rattler: 2 or 4.
    pub fn min_contacts(self) -> usize {
        match self {
            Self::Frictional => 2,
            Self::Frictionless => 4,
        }
    }

    /// The rule with this [`RattlerRule::min_contacts`] (2: frictional; anything else:
    /// frictionless), as a record's `rattler_min_contacts` states it.
    pub fn of_min_contacts(min_contacts: usize) -> Self {
        Self::from(min_contacts == 2)
    }

    /// Whether this is the frictional rule.
    pub fn is_frictional(self) -> bool {
        self == Self::Frictional
    }

    /// The other rule.
    pub fn other(self) -> Self {
        Self::from(!self.is_frictional())
    }

    /// The value of [`RattlerRule::META_KEY`] in checkpoint metadata: `"true"` or `"false"`.
    pub fn meta_value(self) -> String {
        self.is_frictional().to_string()
    }

    /// The rule stated by a checkpoint's metadata value: `"true"` is frictional, any other
    /// value frictionless; `None` when the key is missing (the caller chooses the default).
    pub fn from_meta_value(value: Option<&str>) -> Option<Self> {
        value.map(|v| Self::from(v == "true"))
    }
}

impl From<bool> for RattlerRule {
    /// `true` is the frictional rule (the meaning of the former `frictional_rule: bool`).
    fn from(frictional: bool) -> Self {
        if frictional {
            Self::Frictional
        } else {
            Self::Frictionless
        }
    }
}

impl From<RattlerRule> for bool {
    fn from(rule: RattlerRule) -> Self {
        rule.is_frictional()
    }
}

/// How the last MD stage of a recorded state ended: serialized as the strings records have
/// always carried (`"equilibrium"`, `"step_budget"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordStop {
    /// Every equilibrium criterion holds.
    Equilibrium,
    /// The step budget ran out with some criterion still unmet.
    StepBudget,
}

impl RecordStop {
    /// The serialized name: `"equilibrium"` or `"step_budget"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Equilibrium => "equilibrium",
            Self::StepBudget => "step_budget",
        }
    }
}

impl fmt::Display for RecordStop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl PartialEq<&str> for RecordStop {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rule_serializes_as_the_boolean_it_replaces() {
        for (rule, text) in [
            (RattlerRule::Frictional, "true"),
            (RattlerRule::Frictionless, "false"),
        ] {
            assert_eq!(serde_json::to_string(&rule).unwrap(), text);
            assert_eq!(serde_json::from_str::<RattlerRule>(text).unwrap(), rule);
            assert_eq!(rule.meta_value(), text);
            assert_eq!(RattlerRule::from_meta_value(Some(text)), Some(rule));
            assert_eq!(RattlerRule::of_min_contacts(rule.min_contacts()), rule);
            assert_ne!(rule.other(), rule);
        }
        assert_eq!(RattlerRule::from_meta_value(None), None);
        assert_eq!(
            RattlerRule::from_meta_value(Some("yes")),
            Some(RattlerRule::Frictionless)
        );
        assert_eq!(RattlerRule::of_friction(0.3).min_contacts(), 2);
        assert_eq!(RattlerRule::of_friction(0.0).min_contacts(), 4);
    }

    #[test]
    fn the_stop_reason_serializes_as_the_old_strings() {
        for (stop, text) in [
            (RecordStop::Equilibrium, "equilibrium"),
            (RecordStop::StepBudget, "step_budget"),
        ] {
            assert_eq!(serde_json::to_string(&stop).unwrap(), format!("\"{text}\""));
            assert_eq!(
                serde_json::from_str::<RecordStop>(&format!("\"{text}\"")).unwrap(),
                stop
            );
            assert_eq!(stop.to_string(), text);
        }
        assert!(serde_json::from_str::<RecordStop>("\"budget\"").is_err());
    }
}
