//! [`ProbeField`]: the per-particle fields the probe QoIs (`kind = "point" | "region"`)
//! follow.

/// A per-particle field a probe QoI (`kind = "point" | "region"`) can follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProbeField {
    /// Damage, - (1 − intact / all bond volume of the family).
    Damage,
    /// Displacement x component, m.
    DisplacementX,
    /// Displacement y component, m.
    DisplacementY,
    /// Displacement z component, m (3D only).
    DisplacementZ,
    /// Displacement magnitude |u|, m.
    DisplacementMagnitude,
    /// Velocity x component, m/s.
    VelocityX,
    /// Velocity y component, m/s.
    VelocityY,
    /// Velocity z component, m/s (3D only).
    VelocityZ,
    /// Velocity magnitude |v|, m/s.
    VelocityMagnitude,
    /// LPS dilatation θ of the current displacement, -.
    Dilatation,
}

impl ProbeField {
    /// Every field, in the order [`ProbeField::NAMES`] lists them.
    pub const ALL: [ProbeField; 10] = [
        ProbeField::Damage,
        ProbeField::DisplacementX,
        ProbeField::DisplacementY,
        ProbeField::DisplacementZ,
        ProbeField::DisplacementMagnitude,
        ProbeField::VelocityX,
        ProbeField::VelocityY,
        ProbeField::VelocityZ,
        ProbeField::VelocityMagnitude,
        ProbeField::Dilatation,
    ];
    /// The names a config writes.
    pub const NAMES: [&'static str; 10] = [
        "damage",
        "displacement_x",
        "displacement_y",
        "displacement_z",
        "displacement_magnitude",
        "velocity_x",
        "velocity_y",
        "velocity_z",
        "velocity_magnitude",
        "dilatation",
    ];

    /// The field of a config name, `None` if unknown.
    pub fn parse(name: &str) -> Option<ProbeField> {
        Self::NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| Self::ALL[i])
    }

    /// The config name.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// Unit of the field (and of every probe of it).
    pub fn unit(self) -> &'static str {
        match self {
            ProbeField::Damage | ProbeField::Dilatation => "-",
            ProbeField::DisplacementX
            | ProbeField::DisplacementY
            | ProbeField::DisplacementZ
            | ProbeField::DisplacementMagnitude => "m",
            _ => "m/s",
        }
    }

    /// The smallest dimension that has the field (3 for the z components).
    pub fn min_dim(self) -> usize {
        match self {
            ProbeField::DisplacementZ | ProbeField::VelocityZ => 3,
            _ => 2,
        }
    }
}
