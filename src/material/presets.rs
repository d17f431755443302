//! Fabric presets: `material = "cotton"` fills `density`, `stretch_modulus`, `shear_modulus`,
//! `bending_rigidity` and `damping_ratio`; any of those keys given beside it overrides it.
//!
//! Values are typical of each fabric, converted from the units fabric testing uses:
//!
//! ```text
//! density           g/m^2 (fabric weight; denim's 12 oz/yd^2 = 407 g/m^2)        x 1e-3  -> kg/m^2
//! stretch_modulus   Kawabata KES-FB1: the secant modulus at low load, 490 N/m (500 gf/cm) over EMT  -> N/m
//! shear_modulus     Kawabata G, gf/(cm deg)                                        x 56.2  -> N/m
//! bending_rigidity  Kawabata B, gf cm^2/cm                                         x 9.81e-5 -> N*m
//! solids (leather, rubber): E_2D = E t, G_2D = E t / (2 (1 + nu)), B = E t^3 / (12 (1 - nu^2))
//! ```
//!
//! The README's preset table lists each value with its source; a test checks that table against this one.

/// One fabric's material properties.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Preset {
    /// The name a scene gives (`material = "cotton"`).
    pub name: &'static str,
    /// Areal density, kg/m^2.
    pub density: f64,
    /// Stretch modulus E_2D, N/m.
    pub stretch_modulus: f64,
    /// Shear modulus G_2D, N/m.
    pub shear_modulus: f64,
    /// Bending rigidity B, N*m.
    pub bending_rigidity: f64,
    /// Fraction of critical damping of a 1 m stretch wave.
    pub damping_ratio: f64,
    /// Where the numbers come from.
    pub source: &'static str,
}

/// Every preset, in the README's order.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "cotton",
        density: 0.12,
        stretch_modulus: 1.0e4,
        shear_modulus: 56.0,
        bending_rigidity: 1.0e-5,
        damping_ratio: 0.1,
        source: "plain-woven cotton shirting, 120 g/m^2: KES-F EMT about 5 %, G about 1 gf/(cm deg), B about \
                 0.1 gf cm^2/cm (Kawabata & Niwa 1989, J. Text. Inst. 80; Makinen et al., HAPTEX KES-F study)",
    },
    Preset {
        name: "silk",
        density: 0.05,
        stretch_modulus: 4.0e3,
        shear_modulus: 20.0,
        bending_rigidity: 2.0e-6,
        damping_ratio: 0.05,
        source: "silk habotai/crepe de chine, 50 g/m^2: B about 0.02 gf cm^2/cm, G about 0.35 gf/(cm deg) \
                 (Kawabata & Niwa 1989)",
    },
    Preset {
        name: "denim",
        density: 0.41,
        stretch_modulus: 2.5e4,
        shear_modulus: 170.0,
        bending_rigidity: 1.5e-4,
        damping_ratio: 0.15,
        source: "12 oz/yd^2 cotton denim, 407 g/m^2: EMT about 2 %, G about 3 gf/(cm deg), B about \
                 1.5 gf cm^2/cm (KES-F values for heavy twills, Kawabata & Niwa 1989)",
    },
    Preset {
        name: "leather",
        density: 1.0,
        stretch_modulus: 3.0e4,
        shear_modulus: 1.0e4,
        bending_rigidity: 4.8e-3,
        damping_ratio: 0.2,
        source: "1.2 mm garment leather, 0.85 g/cm^3: E about 25 MPa at low strain, nu 0.5 \
                 (E_2D = E t, G = E t / 3, B = E t^3 / 12 / (1 - nu^2) rounded)",
    },
    Preset {
        name: "wool",
        density: 0.25,
        stretch_modulus: 7.0e3,
        shear_modulus: 30.0,
        bending_rigidity: 1.0e-5,
        damping_ratio: 0.15,
        source: "worsted wool suiting, 250 g/m^2: EMT about 7 %, G about 0.5 gf/(cm deg), B about \
                 0.1 gf cm^2/cm (Kawabata & Niwa 1989, suiting standard)",
    },
    Preset {
        name: "polyester",
        density: 0.1,
        stretch_modulus: 1.2e4,
        shear_modulus: 40.0,
        bending_rigidity: 8.0e-6,
        damping_ratio: 0.08,
        source: "plain-woven polyester filament, 100 g/m^2: EMT about 4 %, G about 0.7 gf/(cm deg), B about \
                 0.08 gf cm^2/cm (Kawabata & Niwa 1989; Makinen et al., HAPTEX)",
    },
    Preset {
        name: "rubber",
        density: 1.1,
        stretch_modulus: 1.5e3,
        shear_modulus: 500.0,
        bending_rigidity: 1.7e-4,
        damping_ratio: 0.02,
        source: "1 mm natural rubber sheet, 1.1 g/cm^3: E about 1.5 MPa, nu 0.5 \
                 (E_2D = E t, G = E t / 3, B = E t^3 / 12 / (1 - nu^2))",
    },
];

/// The preset called `name`.
pub fn find(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

/// The preset names, quoted and separated by `|`, for error messages.
pub fn names() -> String {
    PRESETS.iter().map(|p| format!("\"{}\"", p.name)).collect::<Vec<_>>().join(" | ")
}
