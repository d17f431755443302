//! The entity layout of a recording, in one place: every path drape logs, what is logged there and when.
//! The recorder, the frame writer, the blueprints, `compare`, `thumbnail` and the reader all take their paths
//! from [`Entity`]; this table is part of drape's interface (`<prefix>` is empty for a single run and
//! `<variant>/` in a comparison).
//!
//! ```text
//! entity                                  path                                       archetype, timing
//! World                                   <prefix>world                              ViewCoordinates (static), or the
//!                                                                                    variant's Transform3D in a comparison
//! Cloth                                   <prefix>world/cloth                        Mesh3D: indices, colour static;
//!                                                                                    positions, normals per frame
//! Springs(kind)                           <prefix>world/cloth/springs/<kind>         LineStrips3D per frame, by strain
//! Pinned                                  <prefix>world/cloth/pinned                 Points3D per frame
//!   (several cloths: these three under <prefix>world/cloth/<name>, one set per cloth, Entity::of_part)
//! Fixer(i)                                <prefix>world/fixers/<i>                   Boxes3D, pose per frame
//! Collider(i)                             <prefix>world/colliders/<i>                Boxes3D (plane, box),
//!                                                                                    Ellipsoids3D (sphere) or
//!                                                                                    Cylinders3D (cylinder)
//! Wind                                    <prefix>world/wind                         Arrows3D per frame
//! Label                                   <prefix>world/label                        Points3D label (comparisons)
//! Bounds                                  <prefix>world/bounds                       Points3D of radius 0, static:
//!                                                                                    where the cloth can go (framing)
//! GridBounds                              grid/bounds                                Points3D of radius 0, static:
//!                                                                                    around a comparison's grid (framing)
//! Energy(term)                            <prefix>metrics/energy/<term>              Scalars, J
//! Ledger(term)                            <prefix>metrics/energy/<term>              Scalars, J: dissipated,
//!                                                                                    injected, drift
//! Error(term)                             <prefix>metrics/error/<term>               Scalars, m: max, rms
//!                                                                                    (compare --reference)
//! Legend                                  legend                                     TextDocument, static
//!                                                                                    (compare --reference)
//! Strain                                  <prefix>metrics/strain/max                 Scalars
//! Iterations                              <prefix>metrics/solver/iterations          Scalars (implicit, xpbd)
//! SelfContacts                            <prefix>metrics/contacts/self              Scalars ([self_collision]):
//!                                                                                    contact pairs in the frame's last step
//! Lab(q)                                  <prefix>metrics/lab/<quantity>             Scalars ([measure]): the
//!                                                                                    fabric lab's reading
//! LabExpected(q)                          <prefix>metrics/lab/<quantity>_expected    Scalars: what the material
//!                                                                                    predicts (when it does)
//! LabLabel                                <prefix>world/lab                          Points3D label per frame:
//!                                                                                    reading and expected value
//! Events                                  <prefix>events                             TextLog
//! ```
//!
//! The groups [`Group`] are the folders the blueprint's plots take as origins (`metrics/energy`, ...).

use crate::cloth::SpringKind;

/// One entity of the layout (see the module docs for paths, archetypes and timing).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Entity {
    /// The 3D world of a run.
    World,
    /// The cloth's mesh.
    Cloth,
    /// The springs of one kind, as lines.
    Springs(SpringKind),
    /// The pinned nodes.
    Pinned,
    /// A fixer's box.
    Fixer(usize),
    /// A collider.
    Collider(usize),
    /// The wind's arrow.
    Wind,
    /// A variant's label in a comparison.
    Label,
    /// Invisible corners of the region the cloth can reach, which the viewer's camera frames.
    Bounds,
    /// Invisible corners around a comparison's grid of variants, which the viewer's camera frames.
    GridBounds,
    /// One energy plot.
    Energy(EnergyTerm),
    /// One term of the energy ledger.
    Ledger(LedgerTerm),
    /// A comparison variant's distance from the reference.
    Error(ErrorTerm),
    /// The key to a comparison's colours.
    Legend,
    /// The largest structural strain.
    Strain,
    /// Solver iterations per step.
    Iterations,
    /// Self-collision contacts per frame.
    SelfContacts,
    /// A fabric-lab reading ([`crate::lab`]).
    Lab(crate::lab::Quantity),
    /// What the material predicts for it.
    LabExpected(crate::lab::Quantity),
    /// The lab's reading as a label in the 3D view.
    LabLabel,
    /// The event log.
    Events,
}

/// The energies plotted, in order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EnergyTerm {
    /// Sum of m v^2 / 2.
    Kinetic,
    /// Sum of -m g . x.
    Gravitational,
    /// Sum of k (l - l0)^2 / 2.
    Elastic,
    /// Their sum.
    Total,
}

impl EnergyTerm {
    /// Every term, in plotting order.
    pub const ALL: [EnergyTerm; 4] =
        [EnergyTerm::Kinetic, EnergyTerm::Gravitational, EnergyTerm::Elastic, EnergyTerm::Total];

    /// The path's last part.
    pub fn name(self) -> &'static str {
        match self {
            EnergyTerm::Kinetic => "kinetic",
            EnergyTerm::Gravitational => "gravitational",
            EnergyTerm::Elastic => "elastic",
            EnergyTerm::Total => "total",
        }
    }
}

/// The energy ledger's terms ([`crate::ledger`]), in plotting order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LedgerTerm {
    /// Work removed so far.
    Dissipated,
    /// Work put in so far.
    Injected,
    /// total(t) - total(0) + dissipated - injected.
    Drift,
}

impl LedgerTerm {
    /// Every term, in plotting order.
    pub const ALL: [LedgerTerm; 3] = [LedgerTerm::Dissipated, LedgerTerm::Injected, LedgerTerm::Drift];

    /// The path's last part.
    pub fn name(self) -> &'static str {
        match self {
            LedgerTerm::Dissipated => "dissipated",
            LedgerTerm::Injected => "injected",
            LedgerTerm::Drift => "drift",
        }
    }
}

/// A variant's distance from the reference, over its nodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorTerm {
    /// The largest.
    Max,
    /// The root mean square.
    Rms,
}

impl ErrorTerm {
    /// Both.
    pub const ALL: [ErrorTerm; 2] = [ErrorTerm::Max, ErrorTerm::Rms];

    /// The path's last part.
    pub fn name(self) -> &'static str {
        match self {
            ErrorTerm::Max => "max",
            ErrorTerm::Rms => "rms",
        }
    }
}

/// The folders plots take as their origin.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    /// `metrics/energy`.
    Energy,
    /// `metrics/strain`.
    Strain,
    /// `metrics/solver`.
    Solver,
    /// `metrics/contacts`.
    Contacts,
    /// `metrics/lab`.
    Lab,
}

impl Group {
    /// The folder's path.
    pub fn path(self) -> &'static str {
        match self {
            Group::Energy => "metrics/energy",
            Group::Strain => "metrics/strain",
            Group::Solver => "metrics/solver",
            Group::Contacts => "metrics/contacts",
            Group::Lab => "metrics/lab",
        }
    }
}

impl Entity {
    /// The path without a prefix.
    pub fn path(self) -> String {
        match self {
            Entity::World => "world".into(),
            Entity::Cloth => "world/cloth".into(),
            Entity::Springs(kind) => format!("world/cloth/springs/{}", kind.name()),
            Entity::Pinned => "world/cloth/pinned".into(),
            Entity::Fixer(i) => format!("world/fixers/{i}"),
            Entity::Collider(i) => format!("world/colliders/{i}"),
            Entity::Wind => "world/wind".into(),
            Entity::Label => "world/label".into(),
            Entity::Bounds => "world/bounds".into(),
            Entity::GridBounds => "grid/bounds".into(),
            Entity::Energy(term) => format!("{}/{}", Group::Energy.path(), term.name()),
            Entity::Ledger(term) => format!("{}/{}", Group::Energy.path(), term.name()),
            Entity::Error(term) => format!("metrics/error/{}", term.name()),
            Entity::Legend => "legend".into(),
            Entity::Strain => format!("{}/max", Group::Strain.path()),
            Entity::Iterations => format!("{}/iterations", Group::Solver.path()),
            Entity::SelfContacts => format!("{}/self", Group::Contacts.path()),
            Entity::Lab(q) => format!("{}/{}", Group::Lab.path(), q.name()),
            Entity::LabExpected(q) => format!("{}/{}_expected", Group::Lab.path(), q.name()),
            Entity::LabLabel => "world/lab".into(),
            Entity::Events => "events".into(),
        }
    }

    /// The path under `prefix` (empty, or ending in `/`).
    pub fn under(self, prefix: &str) -> String {
        format!("{prefix}{}", self.path())
    }

    /// A cloth's own entity ([`Entity::Cloth`], [`Entity::Springs`], [`Entity::Pinned`]) under `prefix`, for
    /// the cloth named `part`: the single cloth's path when `part` is empty (`world/cloth/pinned`), else the
    /// same under `world/cloth/<part>` (`world/cloth/napkin/pinned`). Other entities ignore `part`.
    pub fn of_part(self, prefix: &str, part: &str) -> String {
        let path = self.under(prefix);
        let cloth = Entity::Cloth.under(prefix);
        match (self, part.is_empty()) {
            (Entity::Cloth | Entity::Springs(_) | Entity::Pinned, false) => {
                format!("{cloth}/{part}{}", &path[cloth.len()..])
            }
            _ => path,
        }
    }

    /// The metrics a run plots, in order.
    pub fn metrics() -> Vec<Entity> {
        EnergyTerm::ALL
            .into_iter()
            .map(Entity::Energy)
            .chain(LedgerTerm::ALL.map(Entity::Ledger))
            .chain([Entity::Strain, Entity::Iterations])
            .collect()
    }
}

/// The colours of a comparison's variants, in order, then again: Okabe & Ito's palette for colour-blind
/// readers (2008) without its black, its three darkest (bluish green 0, 158, 115; blue 0, 114, 178;
/// vermillion 213, 94, 0) made lighter, and a light grey as the eighth. Each is a label and a line on the viewer's dark background, so each keeps a contrast of at least
/// 4.5 against it (WCAG 2's ratio for text; the test below measures it).
pub const PALETTE: [[u8; 3]; 8] = [
    [230, 159, 0],   // orange
    [86, 180, 233],  // sky blue
    [30, 180, 130],  // bluish green, lightened
    [240, 228, 66],  // yellow
    [100, 143, 255], // blue, lightened (IBM's colour-blind safe blue)
    [240, 110, 50],  // vermillion, lightened
    [204, 121, 167], // reddish purple
    [225, 225, 225], // light grey
];

/// Variant `i`'s colour.
pub fn variant_colour(i: usize) -> [u8; 3] {
    PALETTE[i % PALETTE.len()]
}

/// A plotted entity's series name in a single run.
pub fn series_name(e: Entity) -> String {
    match e {
        Entity::Energy(term) => term.name().to_owned(),
        Entity::Ledger(term) => term.name().to_owned(),
        Entity::Error(term) => format!("{} error", term.name()),
        Entity::Strain => "max strain".to_owned(),
        Entity::Iterations => "iterations".to_owned(),
        Entity::SelfContacts => "self contacts".to_owned(),
        Entity::Lab(q) => q.name().replace('_', " "),
        Entity::LabExpected(q) => format!("{} expected", q.name().replace('_', " ")),
        other => other.path(),
    }
}

/// A plotted entity's colour in a single run: one per quantity, the same in every recording.
pub fn series_colour(e: Entity) -> [u8; 3] {
    match e {
        Entity::Energy(EnergyTerm::Kinetic) => PALETTE[5],
        Entity::Energy(EnergyTerm::Gravitational) => PALETTE[4],
        Entity::Energy(EnergyTerm::Elastic) => PALETTE[2],
        Entity::Energy(EnergyTerm::Total) => [230, 230, 230],
        Entity::Ledger(LedgerTerm::Dissipated) => PALETTE[1],
        Entity::Ledger(LedgerTerm::Injected) => PALETTE[3],
        Entity::Ledger(LedgerTerm::Drift) => PALETTE[6],
        Entity::Strain => PALETTE[0],
        Entity::Iterations => PALETTE[6],
        Entity::SelfContacts => PALETTE[1],
        Entity::Lab(_) => PALETTE[0],
        _ => [200, 200, 200],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// WCAG 2's relative luminance of an sRGB colour.
    fn luminance(c: [u8; 3]) -> f64 {
        let lin = |v: u8| {
            let v = v as f64 / 255.0;
            if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        };
        0.2126 * lin(c[0]) + 0.7152 * lin(c[1]) + 0.0722 * lin(c[2])
    }

    /// Issue 32: xpbd's dark-blue label was nearly unreadable on the dark background. Every variant colour
    /// has a contrast of 4.5 or more against the viewer's lightest dark background (its 3D view's gradient
    /// reaches about (40, 40, 48)), and the eight are distinct.
    #[test]
    fn variant_colours_read_on_the_dark_background() {
        let background = luminance([40, 40, 48]);
        for c in PALETTE {
            let contrast = (luminance(c) + 0.05) / (background + 0.05);
            assert!(contrast >= 4.5, "{c:?}: contrast {contrast:.2}");
        }
        for (i, a) in PALETTE.iter().enumerate() {
            for b in &PALETTE[..i] {
                let d: i32 = (0..3).map(|k| (a[k] as i32 - b[k] as i32).abs()).sum();
                assert!(d > 60, "{a:?} and {b:?} are too alike");
            }
        }
    }

    #[test]
    fn paths_are_the_documented_ones() {
        assert_eq!(Entity::Cloth.under("rk4/"), "rk4/world/cloth");
        assert_eq!(Entity::Springs(SpringKind::Shear).path(), "world/cloth/springs/shear");
        assert_eq!(Entity::Energy(EnergyTerm::Total).path(), "metrics/energy/total");
        assert_eq!(Entity::Strain.path(), "metrics/strain/max");
        assert_eq!(Entity::Iterations.path(), "metrics/solver/iterations");
        assert_eq!(Entity::SelfContacts.path(), "metrics/contacts/self");
        assert_eq!(Entity::Collider(2).under(""), "world/colliders/2");
        assert_eq!(Entity::Pinned.of_part("", ""), "world/cloth/pinned");
        assert_eq!(Entity::Cloth.of_part("", "napkin"), "world/cloth/napkin");
        assert_eq!(Entity::Pinned.of_part("rk4/", "napkin"), "rk4/world/cloth/napkin/pinned");
        assert_eq!(
            Entity::Springs(SpringKind::Structural).of_part("", "napkin"),
            "world/cloth/napkin/springs/structural"
        );
    }
}
