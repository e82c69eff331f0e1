//! The constants of the paper (Chame & Tani, ICRA 2020) the simulated world needs: the
//! profiles and the network's rate. The study's other constants are in `experiment::paper`.

use std::fmt;

/// One of the paper's three cognitive profiles (spec section 3): the meta-prior `w` of both
/// layers, its names and its colour in the figures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Profile {
    /// `w = 0.01`.
    Rigid,
    /// `w = 0.001`.
    Moderate,
    /// `w = 0.0001`.
    Flexible,
}

impl Profile {
    /// The three, in the paper's order (the index of a profile in the studies' tables).
    pub const ALL: [Profile; 3] = [Profile::Rigid, Profile::Moderate, Profile::Flexible];

    /// The meta-prior `w` of every layer.
    pub const fn w(self) -> f64 {
        match self {
            Profile::Rigid => 0.01,
            Profile::Moderate => 0.001,
            Profile::Flexible => 0.0001,
        }
    }

    /// The short name users type and files carry (`--profile`, `train-<name>/`, `<name>.bin`,
    /// the `profile` column): `rigid`, `mod`, `flex`.
    pub const fn name(self) -> &'static str {
        match self {
            Profile::Rigid => "rigid",
            Profile::Moderate => "mod",
            Profile::Flexible => "flex",
        }
    }

    /// The paper's name, in tables and figure legends: `rigid`, `moderate`, `flexible`.
    pub const fn long_name(self) -> &'static str {
        match self {
            Profile::Rigid => "rigid",
            Profile::Moderate => "moderate",
            Profile::Flexible => "flexible",
        }
    }

    /// The profile's colour in every figure, RGB.
    pub const fn rgb(self) -> (u8, u8, u8) {
        match self {
            Profile::Rigid => (31, 119, 180),
            Profile::Moderate => (44, 160, 44),
            Profile::Flexible => (214, 39, 40),
        }
    }

    /// The index into [`Profile::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The profile of a short name ([`Profile::name`]) only.
    pub fn from_name(name: &str) -> Option<Profile> {
        Profile::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The profile of either name ([`Profile::name`] or [`Profile::long_name`]).
    pub fn parse(name: &str) -> Option<Profile> {
        Profile::ALL
            .into_iter()
            .find(|p| p.name() == name || p.long_name() == name)
    }
}

impl fmt::Display for Profile {
    /// The short name.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The meta-prior of a profile name, short or long ([`Profile::parse`]).
pub fn profile_w(name: &str) -> Option<f64> {
    Profile::parse(name).map(Profile::w)
}

/// The rate of the network block (generation and error regression), Hz (spec section 6).
pub const NETWORK_HZ: f64 = 4.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_have_the_paper_s_values_and_both_spellings() {
        let ws: Vec<f64> = Profile::ALL.iter().map(|p| p.w()).collect();
        assert_eq!(ws, [0.01, 0.001, 0.0001]);
        let names: Vec<&str> = Profile::ALL.iter().map(|p| p.name()).collect();
        assert_eq!(names, ["rigid", "mod", "flex"]);
        for (i, p) in Profile::ALL.into_iter().enumerate() {
            assert_eq!(p.index(), i);
            assert_eq!(Profile::parse(p.name()), Some(p));
            assert_eq!(Profile::parse(p.long_name()), Some(p));
            assert_eq!(Profile::from_name(p.name()), Some(p));
            assert_eq!(p.to_string(), p.name());
        }
        assert_eq!(Profile::from_name("moderate"), None);
        assert_eq!(Profile::parse("soft"), None);
        assert_eq!(profile_w("flexible"), Some(0.0001));
        assert_eq!(profile_w("mod"), Some(0.001));
    }
}
