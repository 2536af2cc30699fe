//! Backends: one type per target, each rendering the same scheduled
//! statements ([`crate::schedule`]) as one body of a generated function, and
//! the [`Profile`] that says which bodies a function gets and in which order
//! its public function tries them.
//!
//! A backend decides four things: the body's name, the CPU it runs on
//! ([`Features`]), how a lane op is written (a 4-lane interface of the math
//! module, or lane by lane as scalar statements) and whether the FMA pass's
//! multiply–adds are used. Everything else (statement order, names, parts
//! of long functions) is shared, so every body computes the same nodes and
//! the bits differ only where a body fuses.
//!
//! A new target is a type here (say NEON: `arch: "aarch64"`, its lanes
//! module added to `templates/math.rs`) and one entry of
//! [`Profile::default`].

pub(crate) mod render;
pub(crate) mod split;

/// The CPU a body is compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Features {
    /// The `target_arch` the body exists on.
    pub arch: &'static str,
    /// The `target_feature`s it is compiled with, which the CPU must have;
    /// empty for the architecture's baseline (then the body is not `unsafe`).
    pub enable: &'static [&'static str],
    /// The math module's run-time check for `enable` (`m::has_avx2_fma()`),
    /// called under the generated crate's `dispatch` feature.
    pub detect: &'static str,
}

/// One target: how a body for it is written.
pub trait Backend: Sync {
    /// The body is `<function>_<suffix>`.
    fn suffix(&self) -> &'static str;
    /// Where it runs; `None`: on every CPU.
    fn features(&self) -> Option<Features>;
    /// The math module's interface for four lanes (`m::<lanes>::add`, …);
    /// `None`: each lane of a lane op is a scalar statement of its own.
    fn lanes(&self) -> Option<&'static str>;
    /// Whether the body uses the FMA pass's multiply–adds
    /// (`m::<lanes>::mul_add`, `fmadd`, …), a product read only by one add
    /// fused into it.
    fn fuses(&self) -> bool;
}

/// Every op a scalar statement, for any CPU: the portable body, and the
/// reference the others are tested against ([`crate::Function::eval`]).
#[derive(Clone, Copy, Debug)]
pub struct Scalar;

/// x86-64's baseline: lanes in pairs of SSE2 registers (`math::f4`).
#[derive(Clone, Copy, Debug)]
pub struct Sse2;

/// Lanes in one 256-bit register (`math::x4`) and fused multiply–adds.
#[derive(Clone, Copy, Debug)]
pub struct Avx2Fma;

impl Backend for Scalar {
    fn suffix(&self) -> &'static str {
        "scalar"
    }
    fn features(&self) -> Option<Features> {
        None
    }
    fn lanes(&self) -> Option<&'static str> {
        None
    }
    fn fuses(&self) -> bool {
        false
    }
}

impl Backend for Sse2 {
    fn suffix(&self) -> &'static str {
        "sse2"
    }
    fn features(&self) -> Option<Features> {
        Some(Features {
            arch: "x86_64",
            enable: &[],
            detect: "",
        })
    }
    fn lanes(&self) -> Option<&'static str> {
        Some("f4")
    }
    fn fuses(&self) -> bool {
        false
    }
}

impl Backend for Avx2Fma {
    fn suffix(&self) -> &'static str {
        "avx2"
    }
    fn features(&self) -> Option<Features> {
        Some(Features {
            arch: "x86_64",
            enable: &["avx2", "fma"],
            detect: "has_avx2_fma",
        })
    }
    fn lanes(&self) -> Option<&'static str> {
        Some("x4")
    }
    fn fuses(&self) -> bool {
        true
    }
}

/// One body of a profile.
#[derive(Clone, Copy)]
pub struct Target {
    pub backend: &'static dyn Backend,
    /// Only for states whose input angles all pass the math module's
    /// `all_in_kernel_n` (checked on entry): the angle batches then skip
    /// their range check and libm's fallback, with the same bits. Skipped
    /// for a function without input angles.
    pub kernel_only: bool,
}

impl Target {
    pub fn new(backend: &'static dyn Backend) -> Target {
        Target {
            backend,
            kernel_only: false,
        }
    }
    pub fn kernel_only(backend: &'static dyn Backend) -> Target {
        Target {
            backend,
            kernel_only: true,
        }
    }
    /// The body's name suffix.
    pub(crate) fn suffix(&self) -> String {
        let k = if self.kernel_only { "_kernel" } else { "" };
        format!("{}{k}", self.backend.suffix())
    }
}

impl std::fmt::Debug for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.suffix())
    }
}

impl PartialEq for Target {
    fn eq(&self, other: &Target) -> bool {
        self.suffix() == other.suffix()
    }
}

impl Eq for Target {}

/// The bodies every generated function gets, in the order its public
/// function tries them: the first whose CPU features hold (at compile time,
/// or at run time under `dispatch`) and, for a kernel-only body, whose
/// angles are in range. The target choices of the generator live here and
/// nowhere else.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Profile {
    targets: Vec<Target>,
}

impl Default for Profile {
    /// AVX2 + FMA (kernel-only, then general), SSE2 on x86-64, scalar
    /// elsewhere. The kernel-only copy is kept for its measured gain
    /// (USRT ID 1.21× on an AMD EPYC; BENCHMARKS.md, the variants).
    fn default() -> Profile {
        Profile::new(vec![
            Target::kernel_only(&Avx2Fma),
            Target::new(&Avx2Fma),
            Target::new(&Sse2),
            Target::new(&Scalar),
        ])
        .expect("the default profile ends in the scalar body")
    }
}

impl Profile {
    /// `targets` in the order they are tried. The last must run on every
    /// CPU (`features() == None`, e.g. [`Scalar`]), so that a function
    /// always has a body; a body that needs features comes before the
    /// baseline of its architecture; only a body that needs features can be
    /// kernel-only (a baseline is the last resort). `None` otherwise.
    pub fn new(targets: Vec<Target>) -> Option<Profile> {
        let last = targets.last()?;
        let ok = last.backend.features().is_none()
            && targets
                .iter()
                .enumerate()
                .all(|(i, t)| match t.backend.features() {
                    None => i == targets.len() - 1 && !t.kernel_only,
                    Some(f) => {
                        (!t.kernel_only || !f.enable.is_empty())
                            && targets[..i].iter().all(|u| {
                                u.backend
                                    .features()
                                    .is_none_or(|g| g.arch != f.arch || !g.enable.is_empty())
                            })
                    }
                });
        ok.then_some(Profile { targets })
    }

    /// The scalar body alone: the smallest code, for any CPU.
    pub fn scalar() -> Profile {
        Profile {
            targets: vec![Target::new(&Scalar)],
        }
    }

    pub fn targets(&self) -> &[Target] {
        &self.targets
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_profile_ends_in_a_body_for_every_cpu() {
        assert!(Profile::new(vec![]).is_none());
        assert!(Profile::new(vec![Target::new(&Avx2Fma)]).is_none());
        assert!(Profile::new(vec![Target::new(&Sse2)]).is_none());
        // the SSE2 baseline before the AVX2 body would hide it
        assert!(Profile::new(vec![
            Target::new(&Sse2),
            Target::new(&Avx2Fma),
            Target::new(&Scalar)
        ])
        .is_none());
        assert!(Profile::new(vec![Target::new(&Scalar), Target::new(&Scalar)]).is_none());
        assert!(Profile::new(vec![Target::kernel_only(&Scalar)]).is_none());
        assert!(Profile::new(vec![Target::kernel_only(&Sse2), Target::new(&Scalar)]).is_none());
        let p = Profile::default();
        let names: Vec<String> = p.targets().iter().map(Target::suffix).collect();
        assert_eq!(names, ["avx2_kernel", "avx2", "sse2", "scalar"]);
    }
}
