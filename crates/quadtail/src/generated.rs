//! The generated engine: the model's traced, flat functions from
//! `quadtail-generated` (twist coordinates), mapped to q by the base mode
//! with the model crate's own maps (`to_twist`, `base_map`, `force_to_q`).
//! The folded flavour when the model file is one the code was made from,
//! the parametric one (its parameters passed in) when only its parameters
//! differ.

use std::cell::RefCell;
use std::path::Path;
use std::sync::OnceLock;

use nalgebra::{DMatrix, DVector};
use quadtail_generated::{Module, ParametricModule, MODULES};
use quadtail_model::{BaseMode, Model, ModelError, ModelFile};

use crate::engine::{diagnose_legs, solve_spd_augmented, Engine, Reference};
use crate::qspace::{columns, q_derivatives, q_derivatives_into, TwistPartials};
use quadtail_model::derivatives::{ForwardDerivatives, Jacobian};

/// Why a model has no generated engine.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum GeneratedError {
    #[error("no generated code for model `{name}`; add it to generated/models.toml or use --engine reference")]
    NoCode { name: String },
    #[error(
        "the generated code for model `{name}` has another topology than its model file \
         (the tail kind, a count, a cable's end link or the damping law differ); list this \
         file in generated/models.toml and rebuild, or use --engine reference"
    )]
    Stale { name: String },
}

/// The model files the generated modules were made from, parsed once.
fn generated_files() -> &'static [Option<ModelFile>] {
    static FILES: OnceLock<Vec<Option<ModelFile>>> = OnceLock::new();
    FILES.get_or_init(|| {
        MODULES
            .iter()
            .map(|m| ModelFile::parse(m.model_file, Path::new(m.name)).ok())
            .collect()
    })
}

/// Which generated code an engine runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flavour {
    /// Every constant of the model file folded in.
    Folded,
    /// The model file's parameters a runtime input.
    Parametric,
}

/// The generated code for `model`: its module, and the parametric flavour
/// with `model`'s parameter values when the folded one is not `model`'s.
fn find_code(model: &Model) -> Result<(&'static Module, Option<Code>), GeneratedError> {
    let files = generated_files();
    let folded = |f: &Option<ModelFile>| f.as_ref().is_some_and(|f| f.same_dynamics(&model.file));
    if let Some(i) = files.iter().position(folded) {
        return Ok((&MODULES[i], None));
    }
    let topology = model.file.topology();
    let same = |(f, m): (&Option<ModelFile>, &Module)| {
        m.parametric.is_some() && f.as_ref().is_some_and(|f| f.topology() == topology)
    };
    // a module of the same name first, so its name says whose code it is
    let by_name = files
        .iter()
        .zip(MODULES)
        .position(|(f, m)| m.name == model.name() && same((f, m)));
    if let Some(i) = by_name.or_else(|| files.iter().zip(MODULES).position(same)) {
        let m = &MODULES[i];
        let pm = m.parametric.expect("checked above");
        let p: Box<[f64]> = model.file.parameter_values().into();
        assert_eq!(
            p.len(),
            pm.parameters.len(),
            "one topology, one parameter list"
        );
        return Ok((m, Some(Code { module: pm, p })));
    }
    let name = model.name().to_owned();
    if MODULES.iter().any(|m| m.name == name) {
        Err(GeneratedError::Stale { name })
    } else {
        Err(GeneratedError::NoCode { name })
    }
}

/// The generated module whose code gives `model`'s dynamics: folded, or
/// parametric ([`Flavour`]).
pub fn find_module(model: &Model) -> Result<(&'static Module, Flavour), GeneratedError> {
    let (m, p) = find_code(model)?;
    Ok((
        m,
        if p.is_some() {
            Flavour::Parametric
        } else {
            Flavour::Folded
        },
    ))
}

/// What the generated engine runs for `model`, in words (`--verbose`).
pub fn explain(model: &Model) -> String {
    match find_module(model) {
        Ok((m, Flavour::Folded)) => format!(
            "generated: the folded code of model `{}` (the file's numbers compiled in)",
            m.name
        ),
        Ok((m, Flavour::Parametric)) => format!(
            "generated-parametric: the parametric code of model `{}`'s topology, with the {} parameters of the file of `{}`",
            m.name,
            m.parametric.map_or(0, |p| p.parameters.len()),
            model.name()
        ),
        Err(e) => e.to_string(),
    }
}

/// Names of the models that have generated code.
pub fn available() -> impl Iterator<Item = &'static str> {
    MODULES.iter().map(|m| m.name)
}

/// `f` on `len` values of this thread's scratch (kept between calls, so the
/// simulator's right-hand side does not touch the heap; contents arbitrary).
fn with_scratch<T>(len: usize, f: impl FnOnce(&mut [f64]) -> T) -> T {
    thread_local! {
        static SCRATCH: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
    }
    SCRATCH.with(|s| match s.try_borrow_mut() {
        Ok(mut v) => {
            if v.len() < len {
                v.resize(len, 0.0);
            }
            f(&mut v[..len])
        }
        // re-entered (an engine inside an engine): a buffer of its own
        Err(_) => f(&mut vec![0.0; len]),
    })
}

/// The parametric flavour and the parameter values it is called with.
#[derive(Clone, Debug)]
struct Code {
    module: &'static ParametricModule,
    p: Box<[f64]>,
}

/// The generated functions of one model in one base mode.
#[derive(Clone, Debug)]
pub struct Generated {
    model: Model,
    mode: BaseMode,
    module: &'static Module,
    /// `None`: the folded functions of `module`.
    parametric: Option<Code>,
}

impl Generated {
    /// The engine for `model`: the folded code if its model file was
    /// generated, the parametric code if a file of its topology was.
    pub fn new(model: Model, mode: BaseMode) -> Result<Generated, GeneratedError> {
        let (module, parametric) = find_code(&model)?;
        Ok(Generated {
            model,
            mode,
            module,
            parametric,
        })
    }

    /// The generated module (fixed-size functions through its `name`).
    pub fn module(&self) -> &'static Module {
        self.module
    }

    pub fn flavour(&self) -> Flavour {
        match self.parametric {
            Some(_) => Flavour::Parametric,
            None => Flavour::Folded,
        }
    }

    // the six functions of the flavour in use
    fn id(&self, q: &[f64], nu: &[f64], nud: &[f64], out: &mut [f64]) {
        match &self.parametric {
            None => (self.module.inverse_dynamics)(q, nu, nud, out),
            Some(c) => (c.module.inverse_dynamics)(&c.p, q, nu, nud, out),
        }
    }
    fn bias_nu(&self, q: &[f64], nu: &[f64], out: &mut [f64]) {
        match &self.parametric {
            None => (self.module.bias)(q, nu, out),
            Some(c) => (c.module.bias)(&c.p, q, nu, out),
        }
    }
    fn mass(&self, q: &[f64], out: &mut [f64]) {
        match &self.parametric {
            None => (self.module.mass_matrix)(q, out),
            Some(c) => (c.module.mass_matrix)(&c.p, q, out),
        }
    }
    fn act(&self, q: &[f64], out: &mut [f64]) {
        match &self.parametric {
            None => (self.module.actuation)(q, out),
            Some(c) => (c.module.actuation)(&c.p, q, out),
        }
    }
    fn legs(&self, q: &[f64], out: &mut [f64]) {
        match &self.parametric {
            None => (self.module.leg_angles)(q, out),
            Some(c) => (c.module.leg_angles)(&c.p, q, out),
        }
    }
    fn id_derivatives(&self, q: &[f64], nu: &[f64], nud: &[f64], out: &mut [f64]) {
        match &self.parametric {
            None => (self.module.inverse_dynamics_derivatives)(q, nu, nud, out),
            Some(c) => (c.module.inverse_dynamics_derivatives)(&c.p, q, nu, nud, out),
        }
    }
    fn act_derivatives(&self, q: &[f64], u: &[f64], out: &mut [f64]) {
        match &self.parametric {
            None => (self.module.actuation_derivatives)(q, u, out),
            Some(c) => (c.module.actuation_derivatives)(&c.p, q, u, out),
        }
    }
    fn system(&self, q: &[f64], nu: &[f64], u: &[f64], out: &mut [f64]) {
        match &self.parametric {
            None => (self.module.forward_system)(q, nu, u, out),
            Some(c) => (c.module.forward_system)(&c.p, q, nu, u, out),
        }
    }

    /// `E(φ)` of the mode (`q̇` only enters `Ė q̇`, unused here).
    fn e(&self, q: &[f64]) -> nalgebra::Matrix3<f64> {
        let zero = [0.0; 6];
        Model::base_map(self.mode, q, &zero).0
    }

    /// Eq. 79 in q as the augmented system `[M | A u − ID(q, q̇, 0)]`,
    /// row-major n × (n + 1), into `sys`, from the generated
    /// `forward_system` in twist coordinates. With `ν = B q̇` and
    /// `ν̇ = B q̈ + Ḃ q̇`, `Bᵀ(M_ν ν̇ − f_ν) = 0` is
    /// `(Bᵀ M_ν B) q̈ = Bᵀ(f_ν − M_ν Ḃ q̇)`, `f_ν = A_ν u − ID_ν(q, ν, 0)`;
    /// `Ḃ q̇` lives in the rows of ω alone. `full`: also map M's rows and
    /// columns of ω (the tail block and the tail rows need neither).
    fn q_system(&self, q: &[f64], qd: &[f64], u: &[f64], sys: &mut [f64], full: bool) {
        let n = self.module.n;
        let (e, edot) = Model::base_map(self.mode, q, qd);
        let (sys, nu) = sys.split_at_mut(n * (n + 1));
        nu.copy_from_slice(qd);
        if self.mode == BaseMode::Exact {
            let w = e * nalgebra::Vector3::new(qd[3], qd[4], qd[5]);
            nu[3..6].copy_from_slice(w.as_slice());
        }
        self.system(q, nu, u, sys);
        if self.mode == BaseMode::Paper {
            return;
        }
        for row in sys.chunks_exact_mut(n + 1) {
            row[n] -= row[3] * edot[0] + row[4] * edot[1] + row[5] * edot[2];
        }
        if full {
            // Bᵀ on the rows (with the right-hand side), then B on the columns
            Model::force_to_q(&e, sys, n + 1);
            for row in sys.chunks_exact_mut(n + 1) {
                let g = e.transpose() * nalgebra::Vector3::new(row[3], row[4], row[5]);
                row[3..6].copy_from_slice(g.as_slice());
            }
        }
    }
}

impl Engine for Generated {
    fn model(&self) -> &Model {
        &self.model
    }

    fn mode(&self) -> BaseMode {
        self.mode
    }

    fn name(&self) -> &'static str {
        match self.flavour() {
            Flavour::Folded => "generated",
            Flavour::Parametric => "generated-parametric",
        }
    }

    fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
        let mut f = DVector::zeros(self.module.n);
        self.id_in_q(q, qd, Some(qdd), f.as_mut_slice());
        f
    }

    /// The traced q-space ID where there is one (folded code, exact base):
    /// the base map folded in saves a quarter of the call; equal to
    /// [`Engine::inverse_dynamics`] to round-off.
    fn inverse_dynamics_into(&self, q: &[f64], qd: &[f64], qdd: &[f64], out: &mut [f64]) {
        match (&self.parametric, self.mode, self.module.inverse_dynamics_q) {
            (None, BaseMode::Exact, Some(id_q)) => id_q(q, qd, qdd, out),
            _ => self.id_in_q(q, qd, Some(qdd), out),
        }
    }

    fn bias(&self, q: &[f64], qd: &[f64]) -> DVector<f64> {
        let n = self.module.n;
        match self.mode {
            // ν̇ = 0 exactly: the traced bias, and B = I
            BaseMode::Paper => {
                let mut f = DVector::zeros(n);
                self.bias_nu(q, qd, f.as_mut_slice());
                f
            }
            // ν̇ = Ė q̇ ≠ 0: the full inverse dynamics at q̈ = 0
            BaseMode::Exact => {
                let mut f = DVector::zeros(n);
                self.id_in_q(q, qd, None, f.as_mut_slice());
                f
            }
        }
    }

    fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        let n = self.module.n;
        let e = self.e(q);
        let mut m = vec![0.0; n * n];
        self.mass(q, &mut m);
        // Bᵀ M B = (Bᵀ (Bᵀ M)ᵀ)ᵀ, each Bᵀ applied to rows by force_to_q
        Model::force_to_q(&e, &mut m, n);
        // column-major storage of X is row-major Xᵀ
        let mut xt = DMatrix::from_row_slice(n, n, &m).as_slice().to_vec();
        Model::force_to_q(&e, &mut xt, n);
        DMatrix::from_column_slice(n, n, &xt)
    }

    fn actuation(&self, q: &[f64]) -> DMatrix<f64> {
        let (n, c) = (self.module.n, self.module.n_inputs);
        let mut a = vec![0.0; n * c];
        self.act(q, &mut a);
        Model::force_to_q(&self.e(q), &mut a, c);
        DMatrix::from_row_slice(n, c, &a)
    }

    fn leg_angles(&self, q: &[f64]) -> Vec<f64> {
        let mut a = vec![0.0; 12];
        self.legs(q, &mut a);
        a
    }

    /// M and `A u − bias` from one generated call, mapped to q in place and
    /// solved in place: the same checks, errors and result (to round-off)
    /// as [`default_forward_dynamics`](crate::engine::default_forward_dynamics).
    fn forward_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        qdd: &mut [f64],
    ) -> Result<(), ModelError> {
        self.check_state(q, qd)?;
        self.solve_q_system(q, qd, u, 0, qdd)
            .map_err(|e| diagnose_legs(&self.leg_angles(q)).unwrap_or(e))
    }

    /// The generated `inverse_dynamics_derivatives` (either flavour), mapped
    /// to q ([`crate::qspace`]).
    fn inverse_dynamics_derivatives(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> Result<(Jacobian, Jacobian), ModelError> {
        self.check_state(q, qd)?;
        let t = self.twist_partials(q, qd, qdd);
        let (dq, dqd) = q_derivatives(self.mode, q, qd, qdd, &t.borrow());
        check_jacobians(&[&dq, &dqd], q, qd)?;
        Ok((dq, dqd))
    }

    /// `∂q̈/∂x = M⁻¹ ∂r/∂x` of `r = A u − ID(q, q̇, q̈)` (zero along Eq. 79)
    /// from the generated derivatives (either flavour), mapped to q;
    /// `∂q̈/∂u = M⁻¹ A`.
    fn forward_dynamics_derivatives(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
    ) -> Result<ForwardDerivatives, ModelError> {
        let (n, c) = (self.module.n, self.module.n_inputs);
        let k = 2 * n + c;
        let (mut qdd, mut jac) = (vec![0.0; n], vec![0.0; n * k]);
        self.forward_dynamics_derivatives_into(q, qd, u, &mut qdd, &mut jac)?;
        Ok(ForwardDerivatives {
            dqdd_dq: columns(&jac, k, 0, n),
            dqdd_dqd: columns(&jac, k, n, n),
            dqdd_du: columns(&jac, k, 2 * n, c),
            qdd,
        })
    }

    /// The generated pieces in this thread's scratch, nothing allocated:
    /// `[M | A u − bias]` factored once for q̈ and reused for
    /// `∂q̈/∂x = M⁻¹ ∂(Bᵀ r)/∂x`, `r = A u − ID` (Eq. 79).
    fn forward_dynamics_derivatives_into(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        qdd: &mut [f64],
        jac: &mut [f64],
    ) -> Result<(), ModelError> {
        self.check_state(q, qd)?;
        crate::engine::check_inputs(&self.model, u)?;
        crate::engine::check_derivative_buffers(&self.model, qdd, jac)?;
        let (n, c) = (self.module.n, self.module.n_inputs);
        let k = 2 * n + c;
        let sizes = [
            n * (n + 2),
            n,
            n,
            2 * n * n,
            n * c,
            n * n,
            n * n,
            n * n,
            n * n,
            n,
        ];
        with_scratch(sizes.iter().sum(), |s| {
            let [sys, nu, nud, d, a, dau, jq, jnu, ja, f] = split(s, sizes);
            let (l, inv) = self.solve_at(q, qd, u, sys, qdd, nu, nud)?;
            self.id_derivatives(q, nu, nud, d);
            self.act(q, a);
            self.act_derivatives(q, u, dau);
            // partials of r_ν = A_ν u − ID_ν; r itself is zero at this q̈,
            // so the ∂(Bᵀ)/∂φ · r term of the chain rule drops out
            for (i, row) in d.chunks_exact(2 * n).enumerate() {
                for j in 0..n {
                    jq[i * n + j] = dau[i * n + j] - row[j];
                    jnu[i * n + j] = -row[n + j];
                }
            }
            if self.mode == BaseMode::Exact {
                self.mass(q, ja);
                ja.iter_mut().for_each(|x| *x = -*x);
            }
            f.fill(0.0);
            let t = TwistPartials { f, jq, jnu, ja };
            q_derivatives_into(self.mode, q, qd, qdd, &t, jac, k);
            // ∂q̈/∂u = M⁻¹ Bᵀ A
            Model::force_to_q(&self.e(q), a, c);
            for (row, ar) in jac.chunks_exact_mut(k).zip(a.chunks_exact(c)) {
                row[2 * n..].copy_from_slice(ar);
            }
            solve_cholesky_rows(l, n + 1, inv, jac, k);
            crate::engine::check_result("derivative", jac, q, qd)
        })
    }

    /// `∂q̈/∂p = M⁻¹ Bᵀ ∂(A u − ID)/∂p` from the parametric flavour's
    /// generated parameter derivatives, at this model file's values (for
    /// the folded flavour, the values it was folded with); the duals where
    /// the module has no parametric flavour.
    fn forward_dynamics_parameter_derivatives(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
    ) -> Result<Jacobian, ModelError> {
        self.check_state(q, qd)?;
        crate::engine::check_inputs(&self.model, u)?;
        let Some(pm) = self.module.parametric else {
            return self
                .model
                .forward_dynamics_parameter_derivatives(self.mode, q, qd, u);
        };
        let values;
        let p: &[f64] = match &self.parametric {
            Some(c) => &c.p,
            None => {
                values = self.model.file.parameter_values();
                &values
            }
        };
        let (n, np) = (self.module.n, pm.parameters.len());
        let sizes = [n * (n + 2), n, n, n, n * np, n * np];
        with_scratch(sizes.iter().sum(), |s| {
            let [sys, qdd, nu, nud, didp, daup] = split(s, sizes);
            let (l, inv) = self.solve_at(q, qd, u, sys, qdd, nu, nud)?;
            (pm.inverse_dynamics_parameter_derivatives)(p, q, nu, nud, didp);
            (pm.actuation_parameter_derivatives)(p, q, u, daup);
            // ∂r/∂p in q (B does not depend on p), then solved
            for (a, d) in daup.iter_mut().zip(didp.iter()) {
                *a -= d;
            }
            Model::force_to_q(&self.e(q), daup, np);
            solve_cholesky_rows(l, n + 1, inv, daup, np);
            crate::engine::check_result("derivative", daup, q, qd)?;
            Ok(columns(daup, np, 0, np))
        })
    }

    /// As [`Engine::forward_dynamics`] on the tail block (rows and columns
    /// 6..n, which `B` leaves alone).
    fn tail_dynamics(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        qdd_tail: &mut [f64],
    ) -> Result<(), ModelError> {
        self.check_state(q, qd)?;
        self.solve_q_system(q, qd, u, 6, qdd_tail)
    }
}

/// `ID_ν` and its partials at one point, owned ([`TwistPartials`] borrows).
struct OwnedPartials {
    f: Vec<f64>,
    jq: Vec<f64>,
    jnu: Vec<f64>,
    /// `∂ID_ν/∂ν̇ = M_ν` (Exact mode only; empty in Paper mode, unread there).
    ja: Vec<f64>,
}

impl OwnedPartials {
    fn borrow(&self) -> TwistPartials<'_> {
        TwistPartials {
            f: &self.f,
            jq: &self.jq,
            jnu: &self.jnu,
            ja: &self.ja,
        }
    }
}

/// `s` cut into consecutive pieces of `sizes` (their sum at most its length).
fn split<const K: usize>(mut s: &mut [f64], sizes: [usize; K]) -> [&mut [f64]; K] {
    sizes.map(|len| {
        let (head, tail) = std::mem::take(&mut s).split_at_mut(len);
        s = tail;
        head
    })
}

/// `L Lᵀ X = B` in place for B's k columns, row-major in `x` (n × k), with
/// L the lower triangle of `l` (row stride `stride`) and `inv` its inverted
/// pivots, as [`solve_spd_augmented`] leaves them. Eight columns at a time,
/// their partial sums held in registers (a column at a time is 10× slower,
/// a whole row at a time is bound by loads and stores of the row).
fn solve_cholesky_rows(l: &[f64], stride: usize, inv: &[f64], x: &mut [f64], k: usize) {
    let mut c = 0;
    while c + 8 <= k {
        solve_columns::<8>(l, stride, inv, x, k, c);
        c += 8;
    }
    for c in c..k {
        solve_columns::<1>(l, stride, inv, x, k, c);
    }
}

/// [`solve_cholesky_rows`] on columns `c..c + W`.
fn solve_columns<const W: usize>(
    l: &[f64],
    stride: usize,
    inv: &[f64],
    x: &mut [f64],
    k: usize,
    c: usize,
) {
    let n = inv.len();
    // row i's columns c..c + W less Σ_j L[at + j·by] · row j's, over its pivot
    let step = |x: &mut [f64], i: usize, js: std::ops::Range<usize>, at: usize, by: usize| {
        let row = |i: usize| i * k + c..i * k + c + W;
        let mut acc: [f64; W] = x[row(i)].try_into().expect("W columns");
        for j in js {
            let lij = l[at + j * by];
            for (a, b) in acc.iter_mut().zip(&x[row(j)]) {
                *a -= lij * b;
            }
        }
        for (y, a) in x[row(i)].iter_mut().zip(acc) {
            *y = a * inv[i];
        }
    };
    // L y = b, then Lᵀ x = y
    for i in 0..n {
        step(x, i, 0..i, i * stride, 1);
    }
    for i in (0..n).rev() {
        step(x, i, i + 1..n, i, stride);
    }
}

/// A Jacobian with NaN or an infinity is an error naming the state.
fn check_jacobians(js: &[&Jacobian], q: &[f64], qd: &[f64]) -> Result<(), ModelError> {
    for j in js {
        crate::engine::check_result("derivative", &j.concat(), q, qd)?;
    }
    Ok(())
}

impl Generated {
    /// `ID_ν(q, ν, ν̇)` with `ν, ν̇` of `(q, q̇, q̈)`, and its generated
    /// partials.
    fn twist_partials(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> OwnedPartials {
        let n = self.module.n;
        let (mut nu, mut nud) = (vec![0.0; n], vec![0.0; n]);
        Model::to_twist_into(self.mode, q, qd, qdd, &mut nu, &mut nud);
        let mut f = vec![0.0; n];
        self.id(q, &nu, &nud, &mut f);
        let mut d = vec![0.0; 2 * n * n];
        self.id_derivatives(q, &nu, &nud, &mut d);
        let (mut jq, mut jnu) = (Vec::with_capacity(n * n), Vec::with_capacity(n * n));
        for row in d.chunks_exact(2 * n) {
            jq.extend_from_slice(&row[..n]);
            jnu.extend_from_slice(&row[n..]);
        }
        let mut ja = Vec::new();
        if self.mode == BaseMode::Exact {
            ja.resize(n * n, 0.0);
            self.mass(q, &mut ja);
        }
        OwnedPartials { f, jq, jnu, ja }
    }
}

impl Generated {
    /// q̈ of Eq. 79 into `qdd` and its twist `ν, ν̇` into `nu`, `nud`, from the
    /// system factored in `sys` (n (n + 2)): returns M's Cholesky factor
    /// (row stride n + 1) and its inverted pivots, for more columns.
    #[allow(clippy::too_many_arguments)]
    fn solve_at<'s>(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        sys: &'s mut [f64],
        qdd: &mut [f64],
        nu: &mut [f64],
        nud: &mut [f64],
    ) -> Result<(&'s [f64], &'s [f64]), ModelError> {
        let n = self.module.n;
        self.q_system(q, qd, u, sys, true);
        let (l, inv) = sys.split_at_mut(n * (n + 1));
        solve_spd_augmented(l, n + 1, 0, n, n, qdd, inv)
            .map_err(|e| diagnose_legs(&self.leg_angles(q)).unwrap_or(e))?;
        Model::to_twist_into(self.mode, q, qd, qdd, nu, nud);
        Ok((l, inv))
    }

    /// The inverse dynamics in q at `qdd` (`None`: q̈ = 0) into `f`, the
    /// twist in this thread's scratch, so the caller's result is the one
    /// allocation.
    fn id_in_q(&self, q: &[f64], qd: &[f64], qdd: Option<&[f64]>, f: &mut [f64]) {
        let n = self.module.n;
        with_scratch(3 * n, |s| {
            let (nu, rest) = s.split_at_mut(n);
            let (nud, zero) = rest.split_at_mut(n);
            let qdd = qdd.unwrap_or_else(|| {
                zero.fill(0.0);
                zero
            });
            let e = Model::to_twist_into(self.mode, q, qd, qdd, nu, nud);
            self.id(q, nu, nud, f);
            Model::force_to_q(&e, f, 1);
        });
    }

    /// Eq. 79's block from row and column `lo` on (0: all of it; 6: the tail
    /// with the torso held) at a checked state, solved in this thread's scratch.
    fn solve_q_system(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        lo: usize,
        out: &mut [f64],
    ) -> Result<(), ModelError> {
        let n = self.module.n;
        with_scratch(n * (n + 2), |sys| {
            self.q_system(q, qd, u, sys, lo == 0);
            let (sys, scratch) = sys.split_at_mut(n * (n + 1));
            solve_spd_augmented(sys, n + 1, lo, n - lo, n, out, scratch)
        })
    }
}

/// Which engine evaluates the dynamics (`--engine generated|reference`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum EngineKind {
    /// The traced, flat code of `quadtail-generated` (the default).
    #[default]
    Generated,
    /// The generic model code on `f64`.
    Reference,
}

impl EngineKind {
    /// The engine of this kind for `model` in `mode`.
    pub fn build(
        self,
        model: Model,
        mode: BaseMode,
    ) -> Result<Box<dyn Engine + Send + Sync>, GeneratedError> {
        Ok(match self {
            EngineKind::Generated => Box::new(Generated::new(model, mode)?),
            EngineKind::Reference => Box::new(Reference::new(model, mode)),
        })
    }
}

impl std::str::FromStr for EngineKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "generated" => Ok(EngineKind::Generated),
            "reference" => Ok(EngineKind::Reference),
            _ => Err(format!(
                "unknown engine `{s}` (expected generated or reference)"
            )),
        }
    }
}

impl std::fmt::Display for EngineKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            EngineKind::Generated => "generated",
            EngineKind::Reference => "reference",
        })
    }
}
