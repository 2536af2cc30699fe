//! The continuous parameters of a model file: every length, mass, inertia,
//! stiffness, damping, cable geometry and gravity, by the dotted path that
//! names it in the file (`tail.link.inertia.2`). They are what the model
//! reads through [`crate::Real::param`], and the runtime input `p` of the
//! parametric generated code. The rest of a file — the tail kind, counts,
//! which link a cable ends on, the damping law — is its topology.

use crate::file::ModelFile;
use crate::tail::LinkInertia;

/// One parameter of a model file, borrowed from it.
#[derive(Debug)]
pub struct Parameter<'a> {
    /// Dotted path in the model file, array entries by index.
    pub path: String,
    pub unit: &'static str,
    pub value: &'a mut f64,
}

/// The parameters of a file, collected in a fixed order.
#[derive(Debug, Default)]
pub struct Parameters<'a>(pub Vec<Parameter<'a>>);

impl<'a> Parameters<'a> {
    pub fn scalar(&mut self, path: &str, unit: &'static str, value: &'a mut f64) {
        self.0.push(Parameter {
            path: path.to_owned(),
            unit,
            value,
        });
    }

    /// Each entry as `{path}.{i}`.
    pub fn array(&mut self, path: &str, unit: &'static str, values: &'a mut [f64]) {
        for (i, value) in values.iter_mut().enumerate() {
            self.scalar(&format!("{path}.{i}"), unit, value);
        }
    }

    /// `{path}.mass` and `{path}.inertia.0..2`.
    pub fn link(&mut self, path: &str, link: &'a mut LinkInertia) {
        self.scalar(&format!("{path}.mass"), "kg", &mut link.mass);
        self.array(&format!("{path}.inertia"), "kg·m²", &mut link.inertia);
    }
}

impl ModelFile {
    /// Every parameter, in an order fixed by the topology: two files of
    /// one topology list the same paths in the same order.
    pub fn parameters_mut(&mut self) -> Vec<Parameter<'_>> {
        let mut p = Parameters::default();
        p.scalar("gravity", "m/s²", &mut self.gravity);
        let q = &mut self.quadruped;
        p.scalar("quadruped.torso_width", "m", &mut q.torso_width);
        p.scalar("quadruped.torso_length", "m", &mut q.torso_length);
        p.scalar("quadruped.torso_mass", "kg", &mut q.torso_mass);
        p.scalar("quadruped.thigh_length", "m", &mut q.thigh_length);
        p.scalar("quadruped.shank_length", "m", &mut q.shank_length);
        p.scalar("quadruped.thigh_mass", "kg", &mut q.thigh_mass);
        p.scalar("quadruped.shank_mass", "kg", &mut q.shank_mass);
        p.array("quadruped.tail_base", "m", &mut q.tail_base);
        crate::with_tail!(&mut self.tail, t => crate::tail::TailTopology::parameters(t, &mut p));
        p.0
    }

    /// `(path, unit)` of every parameter, in [`ModelFile::parameters_mut`]'s order.
    pub fn parameter_names(&self) -> Vec<(String, &'static str)> {
        let mut f = self.clone();
        let names = f.parameters_mut().into_iter().map(|p| (p.path, p.unit));
        names.collect()
    }

    /// The parameters' values, in [`ModelFile::parameters_mut`]'s order.
    pub fn parameter_values(&self) -> Vec<f64> {
        let mut f = self.clone();
        let values = f.parameters_mut().into_iter().map(|p| *p.value);
        values.collect()
    }

    /// Sets the parameters to `values` (in [`ModelFile::parameters_mut`]'s
    /// order); false, and nothing set, if their number differs.
    pub fn set_parameters(&mut self, values: &[f64]) -> bool {
        let params = self.parameters_mut();
        if params.len() != values.len() {
            return false;
        }
        for (p, v) in params.into_iter().zip(values) {
            *p.value = *v;
        }
        true
    }

    /// The file's topology: what stays when the name, the parameters, the
    /// initial position and the controller are set aside. Two files of one
    /// topology differ in the parametric generated code's input alone.
    pub fn topology(&self) -> ModelFile {
        let mut f = self.clone();
        for p in f.parameters_mut() {
            *p.value = 0.0;
        }
        f.name.clear();
        f.quadruped.initial_position = [0.0; 3];
        f.control = None;
        f
    }

    /// Whether `self` and `other` give the same dynamics: the same name,
    /// topology and parameter values (the bits; the initial position and the
    /// controller aside).
    pub fn same_dynamics(&self, other: &ModelFile) -> bool {
        let bits = |f: &ModelFile| -> Vec<u64> {
            f.parameter_values().iter().map(|v| v.to_bits()).collect()
        };
        self.name == other.name && self.topology() == other.topology() && bits(self) == bits(other)
    }
}

#[cfg(test)]
mod tests {
    use crate::{Model, TailKind};

    #[test]
    fn every_tail_lists_its_parameters_once_and_they_round_trip() {
        for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
            let f = Model::builtin(kind).file;
            let names = f.parameter_names();
            let mut paths: Vec<&str> = names.iter().map(|(p, _)| p.as_str()).collect();
            paths.sort_unstable();
            paths.dedup();
            assert_eq!(paths.len(), names.len(), "{kind:?}: a path listed twice");
            assert!(paths.contains(&"gravity") && paths.contains(&"quadruped.tail_base.2"));
            let v = f.parameter_values();
            let mut g = f.clone();
            let w: Vec<f64> = v.iter().map(|x| x * 1.5 + 1.0).collect();
            assert!(g.set_parameters(&w));
            assert_eq!(g.parameter_values(), w);
            assert_ne!(g, f);
            assert_eq!(g.topology(), f.topology());
            assert!(!g.same_dynamics(&f) && f.same_dynamics(&f.clone()));
            assert!(!g.set_parameters(&w[1..]), "a short list is refused");
            assert_eq!(g.parameter_values(), w, "and sets nothing");
        }
    }

    #[test]
    fn topology_tells_the_tails_and_their_counts_apart() {
        let pt = Model::builtin(TailKind::Pendulum).file;
        let usrt = Model::builtin(TailKind::Usrt).file;
        assert_ne!(pt.topology(), usrt.topology());
        let mut fewer = usrt.clone();
        if let crate::TailParams::Usrt(u) = &mut fewer.tail {
            u.cables.end_link[0] += 1;
        }
        assert_ne!(fewer.topology(), usrt.topology());
        let mut moved = usrt.clone();
        moved.quadruped.initial_position[2] += 0.01;
        moved.name = "other".into();
        assert_eq!(moved.topology(), usrt.topology());
        assert!(!moved.same_dynamics(&usrt), "the name differs");
    }
}
