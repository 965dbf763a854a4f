//! The classifiers' keys of their own in the file format: `[problem]
//! split` and `[report] target`.

use serde::{Deserialize, Serialize};

/// `[problem] split`: `"iid"`, `"by-label"` or `{ dirichlet = α }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum SplitConfig {
    /// A named rule.
    Named(SplitName),
    /// Label skew.
    Dirichlet {
        /// α > 0: small is skewed.
        dirichlet: f64,
    },
}

/// The named rules of `[problem] split`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SplitName {
    /// A keyed shuffle, equal shares.
    Iid,
    /// Sorted by label, equal shares.
    ByLabel,
}

/// By hand, so a wrong value says what was expected.
impl<'de> Deserialize<'de> for SplitConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Dirichlet {
            dirichlet: f64,
        }
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = SplitConfig;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("\"iid\", \"by-label\" or { dirichlet = … }")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<SplitConfig, E> {
                SplitName::deserialize(serde::de::value::StrDeserializer::<E>::new(v))
                    .map(SplitConfig::Named)
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<SplitConfig, A::Error> {
                Dirichlet::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(|r| {
                    SplitConfig::Dirichlet {
                        dirichlet: r.dirichlet,
                    }
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// `[report] target = { test_accuracy = a }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalConfig {
    /// The test accuracy to reach, in `(0, 1]`.
    pub test_accuracy: f64,
}
