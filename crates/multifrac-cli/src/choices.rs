//! The string choices shared by configs (serde) and flags (clap): one enum each, so a value
//! outside the choice is refused by the parser with the choices listed, in a config at its line.
use multifrac::homogenize::BoundaryCondition;
use multifrac::voigt::Plane;
use serde::Deserialize;

/// `plane` in configs, `--plane` for `convert` and `tile`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum PlaneChoice {
    /// Plane strain (CPE3 in Abaqus files).
    #[default]
    Strain,
    /// Plane stress (CPS3).
    Stress,
}

impl From<PlaneChoice> for Plane {
    fn from(p: PlaneChoice) -> Plane {
        match p {
            PlaneChoice::Strain => Plane::Strain,
            PlaneChoice::Stress => Plane::Stress,
        }
    }
}

/// `bc` of an RVE file, `--bc` for `homogenize`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum BcChoice {
    /// Linear displacements on the whole boundary (eq. 3.2).
    #[default]
    Affine,
    /// Periodic fluctuations (needs matching opposite edges).
    Periodic,
    /// The weakly imposed average strain (minimal kinematic BC).
    Minimal,
    /// Uniform traction (eq. 3.1): strain-driven in a run, stress-driven in `homogenize`.
    Traction,
}

impl From<BcChoice> for BoundaryCondition {
    fn from(b: BcChoice) -> BoundaryCondition {
        match b {
            BcChoice::Affine => BoundaryCondition::Affine,
            BcChoice::Periodic => BoundaryCondition::Periodic,
            BcChoice::Minimal => BoundaryCondition::Minimal,
            BcChoice::Traction => BoundaryCondition::Traction,
        }
    }
}

#[cfg(test)]
mod tests {
    //! The spellings are the ones DESIGN.md gives for the keys and the core's own names.
    use super::*;

    #[test]
    fn spellings_match_the_core_names() {
        for b in [BcChoice::Affine, BcChoice::Periodic, BcChoice::Minimal, BcChoice::Traction] {
            let name = clap::ValueEnum::to_possible_value(&b).unwrap().get_name().to_string();
            assert_eq!(name, BoundaryCondition::from(b).name());
            let parsed: BcChoice = serde::Deserialize::deserialize(serde::de::value::StrDeserializer::<serde::de::value::Error>::new(&name)).unwrap();
            assert_eq!(parsed, b);
        }
        for (p, name) in [(PlaneChoice::Strain, "strain"), (PlaneChoice::Stress, "stress")] {
            assert_eq!(clap::ValueEnum::to_possible_value(&p).unwrap().get_name(), name);
            assert_eq!(Plane::from(p), Plane::from_name(name).unwrap());
        }
    }
}
