//! Pendulum tail, PT (Sect. 3.2.1): one ideal bar on a universal joint at T,
//! `q_t = [θ_ta, θ_tb]`, `P_t = Rx(θ_ta)·Rz(θ_tb)·[0, −L_t, 0]` (Eq. 24–29).

use super::{local_joint, TailKin, TailState, TailTopology};
use crate::file::{limits, Check};
use crate::kin::Axis;
use crate::local::{LocalBody, LocalLink};
use crate::params::Parameters;
use crate::{ModelError, Real};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pendulum {
    /// `L_t` (m)
    pub length: f64,
    /// `m_t` (kg)
    pub mass: f64,
}

impl TailTopology for Pendulum {
    fn parameters<'a>(&'a mut self, p: &mut Parameters<'a>) {
        p.scalar("tail.length", "m", &mut self.length);
        p.scalar("tail.mass", "kg", &mut self.mass);
    }

    fn dof(&self) -> usize {
        2
    }
    fn coordinate_names(&self) -> Vec<String> {
        vec!["theta_ta".into(), "theta_tb".into()]
    }
    fn input_names(&self) -> Vec<String> {
        vec!["tau_ta [N·m]".into(), "tau_tb [N·m]".into()]
    }

    fn chain<S: Real>(&self, x: TailState<S>) -> Vec<LocalLink<S>> {
        // pitch joint about x_P, then yaw joint about the rotated z (Eq. 25);
        // the bar from T to the tip N = T + t (Eq. 24, 26–29)
        let tip = Vector3::new(S::zero(), -S::param(&self.length), S::zero());
        vec![LocalLink {
            joints: vec![local_joint(Axis::X, &x, 0), local_joint(Axis::Z, &x, 1)],
            bodies: vec![LocalBody::Bar {
                mass: S::param(&self.mass),
                ends: [Vector3::zeros(), tip],
            }],
            end: tip,
        }]
    }

    /// Eq. 70: the torques act on θ_ta, θ_tb directly.
    fn add_actuation<S: Real>(&self, _kin: &TailKin<S>, a: &mut [S], ncols: usize, col0: usize) {
        a[6 * ncols + col0] = S::one();
        a[7 * ncols + col0 + 1] = S::one();
    }

    fn validate(&self, c: &Check) -> Result<(), ModelError> {
        c.within("tail.length", self.length, limits::LENGTH)?;
        c.within("tail.mass", self.mass, limits::MASS)
    }
}
