//! The tails (Sect. 3.2, 4.2, 4.3). Each topology is one implementation of
//! [`TailTopology`]. To add a tail, write a new file here that describes the
//! tail once, as a chain of links in link coordinates
//! ([`TailTopology::chain`]: each link's joint rotations, bodies and distal
//! joint point), from which the model derives both its world-frame
//! kinematics ([`TailKin::new`]) and its link-frame recursive passes
//! ([`crate::local`]); add its passive loads, its actuation and the checks of
//! its parameters (and of its states, where a law is singular); then give it
//! an arm of [`TailParams`] (and of its `Deserialize`), of `with_tail!` and
//! of [`TailKind`].

pub mod pendulum;
pub mod r3;
pub mod usrt;

use crate::body::{Bar, Body, RigidBody};
use crate::chain::ChainLink;
use crate::kin::{pv, FrameKin, PointKin};
use crate::local::{LocalBody, LocalJoint, LocalLink, Rot};
use crate::Real;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The tail part of the state, in ν (q̇_t and q̈_t are plain coordinate rates).
#[derive(Clone, Copy, Debug)]
pub struct TailState<'a, S> {
    pub q: &'a [S],
    pub qd: &'a [S],
    pub qdd: &'a [S],
}

/// The world-frame kinematics of a tail at one state, from its chain
/// ([`TailKin::new`]).
#[derive(Clone, Debug)]
pub struct TailKin<S: Real> {
    /// The links' bodies, link by link.
    pub bodies: Vec<Body<S>>,
    /// `frames[0]` is the torso's frame, `frames[ℓ+1]` link ℓ's.
    pub frames: Vec<FrameKin<S>>,
    /// Joint points `J_1 = T, J_2, …, J_{N+1}` of N links: link ℓ hangs on
    /// `joints[ℓ]` and ends at `joints[ℓ+1]`, so `joints[i]` is fixed in
    /// `frames[i]` and `frames[i+1]`; the last is the tip. (The R3's roll
    /// link ends where it starts: T twice.)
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
    /// The tail, described once: its chain of links in link coordinates,
    /// link 0 hanging on the torso at T, each further link at its parent's
    /// `end`. Tail coordinate k is column `6 + k` of ν. The model derives
    /// the world-frame kinematics ([`TailKin::new`]) and the link-frame
    /// passes ([`crate::local::rnea`], [`crate::local::crba`]) from it.
    fn chain<S: Real>(&self, x: TailState<S>) -> Vec<LocalLink<S>>;
    /// Springs and damping, added to the right-hand side of Eq. 3, from the
    /// chain of [`chain`](Self::chain).
    fn add_passive_loads<S: Real>(
        &self,
        _links: &[LocalLink<S>],
        _x: TailState<S>,
        _out: &mut [S],
    ) {
    }
    /// The generalized actuation `J_taᵀ` (Eq. 70–78), `kin` the kinematics of
    /// [`chain`](Self::chain): column `c` of the tail's inputs into `a`
    /// (n rows × `ncols`, row-major) starting at column `col0`.
    fn add_actuation<S: Real>(&self, kin: &TailKin<S>, a: &mut [S], ncols: usize, col0: usize);
    /// Checks the parameters read from a model file (`tail.*` fields).
    fn validate(&self, c: &crate::file::Check) -> Result<(), crate::ModelError>;
    /// Its continuous parameters under `tail.` ([`crate::params`]), each
    /// read by the model through [`Real::param`].
    fn parameters<'a>(&'a mut self, p: &mut crate::params::Parameters<'a>);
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
    pub fn local_body<S: Real>(&self, com: Vector3<S>) -> LocalBody<S> {
        LocalBody::Rigid {
            mass: S::param(&self.mass),
            com,
            inertia: pv(&self.inertia),
        }
    }

    /// A link of this inertia on the joint `joints`, pointing down its −y
    /// axis: its COM `com_offset` and its distal joint point `joint_spacing`
    /// from its pivot (Eq. 31–32: `C_i = J_i − L_J2C·y_i`,
    /// `J_{i+1} = J_i − L_J2J·y_i`).
    pub fn link<S: Real>(
        &self,
        joints: Vec<LocalJoint<S>>,
        com_offset: &f64,
        joint_spacing: &f64,
    ) -> LocalLink<S> {
        let down = |x: &f64| Vector3::new(S::zero(), -S::param(x), S::zero());
        LocalLink {
            joints,
            bodies: vec![self.local_body(down(com_offset))],
            end: down(joint_spacing),
        }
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
    /// The world-frame kinematics of the chain `links` on the torso (frame
    /// `torso`), its base at `t`: each link's frame turned from its parent's
    /// by its joint's rotations in turn (Eq. 33, 36, 40, 45–47), its bodies
    /// and its distal joint point fixed in it from its pivot (Eq. 34–35,
    /// 37–38, 41–42).
    pub fn new(torso: &FrameKin<S>, t: &PointKin<S>, links: &[LocalLink<S>]) -> Self {
        let mut kin = TailKin {
            bodies: Vec::with_capacity(links.len()),
            frames: vec![torso.clone()],
            joints: vec![t.clone()],
            links: Vec::with_capacity(links.len()),
        };
        for (l, link) in links.iter().enumerate() {
            let pivot = kin.joints[l].clone();
            let mut frame = kin.frames[l].clone();
            let mut axes = Vec::with_capacity(link.joints.len());
            for j in &link.joints {
                let (f, ax) = frame.joint(j);
                frame = f;
                axes.push(ax);
            }
            // a point of the link from its pivot; the pivot itself as it is
            // (the R3's roll link: its COM and its end)
            let at = |r: &Vector3<S>| {
                if *r == Vector3::zeros() {
                    pivot.clone()
                } else {
                    pivot.offset_local(&frame, r)
                }
            };
            kin.bodies.extend(link.bodies.iter().map(|b| match b {
                LocalBody::Rigid { mass, com, inertia } => Body::Rigid(RigidBody {
                    mass: *mass,
                    inertia: Matrix3::from_diagonal(inertia),
                    frame: frame.clone(),
                    com: at(com),
                }),
                LocalBody::Bar { mass, ends } => Body::Bar(Bar {
                    mass: *mass,
                    ends: ends.each_ref().map(at),
                }),
            }));
            kin.joints.push(at(&link.end));
            kin.links.push(ChainLink {
                pivot: pivot.p,
                axes,
            });
            kin.frames.push(frame);
        }
        kin
    }

    /// The point fixed in `frames[i]` at `r` (in its axes) from `joints[i]`:
    /// on the torso from T (i = 0), on link i−1 from its distal joint point.
    pub fn point(&self, i: usize, r: &Vector3<S>) -> PointKin<S> {
        self.joints[i].offset_local(&self.frames[i], r)
    }
}
