//! The object categories a scene can draw from, by the names scene files and results use.
//!
//! A leaf of its own because both ends of the data flow's first step name it: [`crate::scene`]
//! parses the names in a scene's `mix`, [`crate::catalog`] generates the objects of each.
//! Kept out of both, neither imports the other for it.

use serde::Serialize;

/// Object categories. The first four are the paper's, easiest to hardest; `Mesh` is a user's
/// imported object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Category {
    Ragdolls,
    Snacks,
    Toys,
    Household,
    Mesh,
}

impl Category {
    /// The procedural categories, in the paper's order of difficulty.
    pub const ALL: [Category; 4] = [
        Category::Ragdolls,
        Category::Snacks,
        Category::Toys,
        Category::Household,
    ];

    /// The name used in scene files and results.
    pub fn name(self) -> &'static str {
        match self {
            Category::Ragdolls => "ragdolls",
            Category::Snacks => "snacks",
            Category::Toys => "toys",
            Category::Household => "household",
            Category::Mesh => "mesh",
        }
    }

    /// A procedural category by its scene-file name.
    pub fn from_name(name: &str) -> Option<Category> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Names of the procedural categories, for error messages.
    pub fn names() -> Vec<&'static str> {
        Self::ALL.iter().map(|c| c.name()).collect()
    }
}
