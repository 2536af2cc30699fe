//! The tails (Sect. 3.2, 4.2, 4.3). Each topology is one implementation of
//! [`TailTopology`]: its coordinates, its bodies, its passive loadings and its
//! actuation. A fourth tail is a new file here and one arm of [`TailParams`].

pub mod pendulum;
pub mod r3;
pub mod usrt;

use crate::body::Body;
use crate::chain::ChainLink;
use crate::kin::{FrameKin, JointAxis, PointKin};
use crate::local::{LocalBody, LocalJoint, LocalLink, Rot};
use crate::Real;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The tail part of the state, in ν (q̇_t and q̈_t are plain coordinate rates).
#[derive(Clone, Copy, Debug)]
pub struct TailState<'a, S> {
    pub q: &'a [S],
    pub qd: &'a [S],
    pub qdd: &'a [S],
}

/// The kinematics of a tail at one state.
#[derive(Clone, Debug)]
pub struct TailKin<S: Real> {
    pub bodies: Vec<Body<S>>,
    /// Frames of the links the joints connect: `frames[0]` is the frame the
    /// first joint is fixed in (the torso, or the R3's base link), then link 1, 2, …
    pub frames: Vec<FrameKin<S>>,
    /// Joint points `J_1 = T, J_2, …, J_{N+1}` (`joints[i]` is fixed in `frames[i]`
    /// and in `frames[i+1]`).
    pub joints: Vec<PointKin<S>>,
    /// The links as a chain for [`crate::chain`]: `links[ℓ]` hangs on
    /// `links[ℓ−1]` (on the torso for ℓ = 0) by its joint.
    pub links: Vec<ChainLink<S>>,
}

/// The joint rotation about `axis` by tail coordinate `k` (column `6 + k`).
pub(crate) fn local_joint<S: Real>(
    axis: crate::kin::Axis,
    x: &TailState<S>,
    k: usize,
) -> LocalJoint<S> {
    LocalJoint {
        rot: Rot::new(axis, x.q[k]),
        col: 6 + k,
        coef: 1.0,
        rate: x.qd[k],
        acc: x.qdd[k],
    }
}

/// One tail topology.
pub trait TailTopology {
    /// `m`, the number of tail coordinates.
    fn dof(&self) -> usize;
    /// Names of the tail coordinates (CSV columns, generated code).
    fn coordinate_names(&self) -> Vec<String>;
    /// Names of the tail's actuator inputs, with units.
    fn input_names(&self) -> Vec<String>;
    /// Link kinematics given the torso frame and the tail base point T.
    /// Tail coordinate k is column `6 + k` of every Jacobian.
    fn kinematics<S: Real>(
        &self,
        torso: &FrameKin<S>,
        t: &PointKin<S>,
        x: TailState<S>,
    ) -> TailKin<S>;
    /// The tail as a chain in link coordinates for the inverse dynamics
    /// ([`crate::local::rnea`]); the first link's offset is the tail base T
    /// from P, in P's axes. Tail coordinate k is column `6 + k` of ν.
    fn local_links<S: Real>(&self, tail_base: &Vector3<f64>, x: TailState<S>) -> Vec<LocalLink<S>>;
    /// Springs and damping, added to the right-hand side of Eq. 3, from the
    /// chain of [`local_links`](Self::local_links).
    fn add_passive_loads<S: Real>(
        &self,
        _links: &[LocalLink<S>],
        _x: TailState<S>,
        _out: &mut [S],
    ) {
    }
    /// The generalized actuation `J_taᵀ` (Eq. 70–78): column `c` of the tail's
    /// inputs into `a` (n rows × `ncols`, row-major) starting at column `col0`.
    fn add_actuation<S: Real>(&self, kin: &TailKin<S>, a: &mut [S], ncols: usize, col0: usize);
    /// Checks the parameters read from a model file (`tail.*` fields).
    fn validate(&self, c: &crate::file::Check) -> Result<(), crate::ModelError>;
    /// Checks the tail coordinates `q_t` of a state before the
    /// branch-free model code sees them (a pose where its laws are singular).
    fn check_state(&self, _q_t: &[f64]) -> Result<(), crate::ModelError> {
        Ok(())
    }
}

/// A tail as given in a model file (`[tail]`, tagged by `kind`).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum TailParams {
    Pendulum(pendulum::Pendulum),
    R3(r3::R3),
    Usrt(usrt::Usrt),
}

/// By hand, so that an error names its field (`tail.link.mass`).
impl<'de> Deserialize<'de> for TailParams {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use crate::file::{split_tag, variant};
        let (kind, rest) = split_tag(d, "kind", &["pendulum", "r3", "usrt"])?;
        match kind.as_str() {
            "pendulum" => variant(rest).map(TailParams::Pendulum),
            "r3" => variant(rest).map(TailParams::R3),
            _ => variant(rest).map(TailParams::Usrt),
        }
    }
}

/// Dispatches a call on the tail inside a [`TailParams`].
#[macro_export]
macro_rules! with_tail {
    ($tail:expr, $t:ident => $body:expr) => {
        match $tail {
            $crate::tail::TailParams::Pendulum($t) => $body,
            $crate::tail::TailParams::R3($t) => $body,
            $crate::tail::TailParams::Usrt($t) => $body,
        }
    };
}

impl TailParams {
    pub fn kind(&self) -> TailKind {
        match self {
            TailParams::Pendulum(_) => TailKind::Pendulum,
            TailParams::R3(_) => TailKind::R3,
            TailParams::Usrt(_) => TailKind::Usrt,
        }
    }
    pub fn dof(&self) -> usize {
        with_tail!(self, t => t.dof())
    }
    pub fn coordinate_names(&self) -> Vec<String> {
        with_tail!(self, t => t.coordinate_names())
    }
    pub fn input_names(&self) -> Vec<String> {
        with_tail!(self, t => t.input_names())
    }
    pub fn n_inputs(&self) -> usize {
        self.input_names().len()
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TailKind {
    Pendulum,
    R3,
    Usrt,
}

impl TailKind {
    pub fn name(self) -> &'static str {
        match self {
            TailKind::Pendulum => "pendulum",
            TailKind::R3 => "r3",
            TailKind::Usrt => "usrt",
        }
    }
}

impl std::fmt::Display for TailKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TailKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "pendulum" | "pt" => Ok(TailKind::Pendulum),
            "r3" => Ok(TailKind::R3),
            "usrt" => Ok(TailKind::Usrt),
            _ => Err(format!(
                "unknown tail `{s}` (expected pendulum, r3 or usrt)"
            )),
        }
    }
}

/// Mass and principal inertia (about the COM, in the link frame) of a link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkInertia {
    /// kg
    pub mass: f64,
    /// `diag(Ixx, Iyy, Izz)`, kg·m²
    #[serde(deserialize_with = "crate::file::vec3")]
    pub inertia: [f64; 3],
}

impl LinkInertia {
    /// The link as a rigid body of a [`LocalLink`], its COM at `com`.
    pub fn local_body(&self, com: Vector3<f64>) -> LocalBody {
        LocalBody::Rigid {
            mass: self.mass,
            com,
            inertia: self.inertia.into(),
        }
    }

    pub fn matrix(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::from(self.inertia))
    }
    pub fn validate(&self, c: &crate::file::Check, field: &str) -> Result<(), crate::ModelError> {
        c.within(
            &format!("{field}.mass"),
            self.mass,
            crate::file::limits::MASS,
        )?;
        c.inertia(&format!("{field}.inertia"), &self.inertia)
    }
}

impl<S: Real> TailKin<S> {
    /// Appends a link that hangs on the last joint point by the joint whose
    /// world axes are `axes`, with `frame` its frame: a rigid body with its COM
    /// `com_offset` down the link axis (−y), and the next joint point
    /// `joint_spacing` further (Eq. 31–32: `C_i = J_i − L_J2C·y_i`,
    /// `J_{i+1} = J_i − L_J2J·y_i`).
    pub(crate) fn push_link(
        &mut self,
        frame: FrameKin<S>,
        axes: Vec<JointAxis<S>>,
        com_offset: f64,
        joint_spacing: f64,
        link: &LinkInertia,
    ) {
        let j = self
            .joints
            .last()
            .expect("a tail starts at its base point T")
            .clone();
        self.links.push(ChainLink { pivot: j.p, axes });
        let com = j.offset_local(&frame, &crate::kin::v3(0.0, -com_offset, 0.0));
        self.bodies.push(Body::Rigid(crate::body::RigidBody {
            mass: link.mass,
            inertia: link.matrix(),
            frame: frame.clone(),
            com,
        }));
        self.joints
            .push(j.offset_local(&frame, &crate::kin::v3(0.0, -joint_spacing, 0.0)));
        self.frames.push(frame);
    }
}
