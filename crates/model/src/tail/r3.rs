//! R3 tail (Sect. 3.2.2): a base link rolling about y_P by α, then segments of
//! gear-coupled links bending about x_0, every joint of segment j turning by
//! β_j (Eq. 30–43, 60, 71–73). Segment and link counts come from the model file.

use super::{local_joint, LinkInertia, TailKin, TailState, TailTopology};
use crate::file::{limits, Check};
use crate::kin::Axis;
use crate::local::LocalLink;
use crate::params::Parameters;
use crate::{ModelError, Real};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct R3 {
    /// Number of independently driven segments (2 in the paper).
    pub segments: usize,
    /// Links per segment (6 in the paper).
    pub links_per_segment: usize,
    /// `L_J2J` (m)
    pub joint_spacing: f64,
    /// `L_J2C` (m)
    pub com_offset: f64,
    /// `R_cbl` (m), the radius of the cable route
    pub cable_radius: f64,
    /// Link 0, its COM on the roll axis at T.
    pub base_link: LinkInertia,
    /// Every bending link.
    pub link: LinkInertia,
}

impl TailTopology for R3 {
    fn parameters<'a>(&'a mut self, p: &mut Parameters<'a>) {
        p.scalar("tail.joint_spacing", "m", &mut self.joint_spacing);
        p.scalar("tail.com_offset", "m", &mut self.com_offset);
        p.scalar("tail.cable_radius", "m", &mut self.cable_radius);
        p.link("tail.base_link", &mut self.base_link);
        p.link("tail.link", &mut self.link);
    }

    fn dof(&self) -> usize {
        1 + self.segments
    }
    fn coordinate_names(&self) -> Vec<String> {
        let mut v = vec!["alpha".to_string()];
        v.extend((1..=self.segments).map(|j| format!("beta{j}")));
        v
    }
    fn input_names(&self) -> Vec<String> {
        let mut v = vec!["tau_alpha [N·m]".to_string()];
        v.extend((1..=self.segments).map(|j| format!("T_beta{j} [N]")));
        v
    }

    fn chain<S: Real>(&self, x: TailState<S>) -> Vec<LocalLink<S>> {
        // link 0 rolls about y_0 = y_P at T, its COM there; link 1 bends at
        // T too (Eq. 30, 33, 36, 40)
        let mut links = vec![LocalLink {
            joints: vec![local_joint(Axis::Y, &x, 0)],
            bodies: vec![self.base_link.local_body(Vector3::zeros())],
            end: Vector3::zeros(),
        }];
        for seg in 0..self.segments {
            // every joint of segment j turns by β_j about x_0 (Eq. 30)
            links.extend((0..self.links_per_segment).map(|_| {
                let joint = vec![local_joint(Axis::X, &x, 1 + seg)];
                self.link.link(joint, &self.com_offset, &self.joint_spacing)
            }));
        }
        links
    }

    /// Eq. 71–73: `u τ_α + Σ_j (links·R_cbl) u_βj T_βj`.
    fn add_actuation<S: Real>(&self, _kin: &TailKin<S>, a: &mut [S], ncols: usize, col0: usize) {
        a[6 * ncols + col0] = S::one();
        let k = S::c(self.links_per_segment as f64) * S::param(&self.cable_radius);
        for seg in 0..self.segments {
            a[(7 + seg) * ncols + col0 + 1 + seg] = k;
        }
    }

    fn validate(&self, c: &Check) -> Result<(), ModelError> {
        c.count("tail.segments", self.segments, limits::R3_SEGMENTS)?;
        c.count(
            "tail.links_per_segment",
            self.links_per_segment,
            limits::R3_LINKS_PER_SEGMENT,
        )?;
        let links = self.segments * self.links_per_segment;
        if links > limits::R3_LINKS {
            return Err(c.invalid(
                "tail.links_per_segment",
                self.links_per_segment,
                &format!(
                    "{} segments of {} links make {links} links; at most {} in all",
                    self.segments,
                    self.links_per_segment,
                    limits::R3_LINKS
                ),
            ));
        }
        c.within("tail.joint_spacing", self.joint_spacing, limits::LENGTH)?;
        c.within("tail.com_offset", self.com_offset, limits::OFFSET)?;
        c.within("tail.cable_radius", self.cable_radius, limits::LENGTH)?;
        self.base_link.validate(c, "tail.base_link")?;
        self.link.validate(c, "tail.link")
    }
}
