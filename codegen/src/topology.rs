//! The model traced: the five functions a controller needs and the
//! simulator's linear system of Eq. 79, in twist coordinates
//! `ν = [v; ω; q̇_t]`, from the model crate's own generic code.
//!
//! Twist coordinates make one set of functions serve both base modes: in
//! `Paper` mode `B = I` so they are the q-space functions as they are, and
//! in `Exact` mode the runtime applies the cheap 3×3 map `E(φ)`.

use quadtail_model::controller::{LEG_INPUTS, TASK_POINTS};
use quadtail_model::{BaseMode, Model, Real};

use crate::diff::Sweep;
use crate::error::CodegenError;
use crate::function::Function;
use crate::trace::{FnSpec, Output, Sym, Tracer};

/// Names of the generated functions, in the order [`trace_model`] returns them.
pub const FUNCTION_NAMES: [&str; 6] = [
    "inverse_dynamics",
    "mass_matrix",
    "bias",
    "actuation",
    "leg_angles",
    "forward_system",
];

/// Names of the derivative functions (both flavours), in the order of
/// [`ModelCode::derivatives`].
pub const DERIVATIVE_NAMES: [&str; 2] = ["inverse_dynamics_derivatives", "actuation_derivatives"];

/// The parametric flavour's derivatives w.r.t. its parameters `p`, after
/// [`DERIVATIVE_NAMES`] in [`ModelCode::derivatives`].
pub const PARAMETER_DERIVATIVE_NAMES: [&str; 2] = [
    "inverse_dynamics_parameter_derivatives",
    "actuation_parameter_derivatives",
];

/// The functions in q-space and task space, for controllers (the folded
/// flavour's by default, the parametric one's only when named), in the
/// build's base mode. `forward_dynamics`, `min_norm_actuation` and
/// `min_norm_leg_torques` are traced as `…_unchecked` (the result and the
/// pivots) and checked by a wrapper of that name.
pub const CONTROLLER_NAMES: [&str; 9] = [
    "inverse_dynamics_q",
    "mass_matrix_q",
    "bias_q",
    "actuation_q",
    "forward_dynamics",
    "min_norm_actuation",
    "min_norm_leg_torques",
    "hybrid_dynamics",
    "task_space",
];

/// The suffix of a traced function that a checked wrapper calls.
pub const UNCHECKED: &str = "_unchecked";

/// Every function a build can emit ([`crate::Builder::functions`]).
pub fn all_function_names() -> Vec<&'static str> {
    (FUNCTION_NAMES.iter().chain(&DERIVATIVE_NAMES))
        .chain(&PARAMETER_DERIVATIVE_NAMES)
        .chain(&CONTROLLER_NAMES)
        .copied()
        .collect()
}

/// Which functions to trace, in which flavours and base mode.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Selection {
    /// `None`: all (the parametric flavour: its twist-space functions).
    pub functions: Option<Vec<String>>,
    pub folded: bool,
    pub parametric: bool,
    /// The base mode of the q-space functions.
    pub base: BaseMode,
}

impl Default for Selection {
    fn default() -> Selection {
        Selection {
            functions: None,
            folded: true,
            parametric: true,
            base: BaseMode::default(),
        }
    }
}

impl Selection {
    /// Whether function `name` of the flavour is wanted.
    pub fn wants(&self, name: &str, parametric: bool) -> bool {
        let name = name.strip_suffix(UNCHECKED).unwrap_or(name);
        match &self.functions {
            Some(v) => v.iter().any(|f| f == name),
            None => !parametric || !CONTROLLER_NAMES.contains(&name),
        }
    }
}

/// The traced functions of one model.
#[derive(Clone, Debug)]
pub struct ModelCode {
    /// `n = 6 + m`
    pub n: usize,
    pub n_inputs: usize,
    pub coordinate_names: Vec<String>,
    pub input_names: Vec<String>,
    /// The parametric flavour's parameters (`p`): `(path, unit, the traced
    /// file's value)`, in [`quadtail_model::ModelFile::parameters_mut`]'s
    /// order; empty for folded code.
    pub parameters: Vec<(String, &'static str, f64)>,
    /// In the order of [`FUNCTION_NAMES`].
    pub functions: Vec<Function>,
    /// The derivative functions ([`DERIVATIVE_NAMES`], then for the
    /// parametric flavour [`PARAMETER_DERIVATIVE_NAMES`]),
    /// emitted with their own profile.
    pub derivatives: Vec<Function>,
}

impl ModelCode {
    /// The function called `name` (one of [`FUNCTION_NAMES`] or
    /// [`DERIVATIVE_NAMES`]).
    pub fn function(&self, name: &str) -> Option<&Function> {
        self.all().find(|f| f.name() == name)
    }

    /// Every function, the six then the derivatives.
    pub fn all(&self) -> impl Iterator<Item = &Function> {
        self.functions.iter().chain(&self.derivatives)
    }
}

/// Element names of ν and ν̇ (`v_x`, `w_x`, `d_theta_1`; `dv_x`, `dd_theta_1`).
fn twist_names(coords: &[String]) -> (Vec<String>, Vec<String>) {
    let base = ["v_x", "v_y", "v_z", "w_x", "w_y", "w_z"];
    let nu = base
        .iter()
        .map(|s| (*s).to_owned())
        .chain(coords[6..].iter().map(|c| format!("d_{c}")))
        .collect();
    let nud = base
        .iter()
        .map(|s| format!("d{s}"))
        .chain(coords[6..].iter().map(|c| format!("dd_{c}")))
        .collect();
    (nu, nud)
}

/// Traces the model: ID(q, ν, ν̇), the composite mass matrix (Eq. 80–83),
/// the bias ID(q, ν, 0), the actuation `[J_qaᵀ J_taᵀ]`, the leg angles and
/// the forward-dynamics system `[M | A u − ID(q, ν, 0)]`. One trace for
/// all six, so they share the kinematics' nodes while tracing; each
/// function keeps only what its outputs need.
pub fn trace_model(model: &Model) -> Result<ModelCode, CodegenError> {
    trace(model, false, &Selection::default())
}

/// [`trace_model`] or [`trace_parametric`] of the functions `selection`
/// wants (for `parametric` or the folded flavour).
pub fn trace_selected(
    model: &Model,
    parametric: bool,
    selection: &Selection,
) -> Result<ModelCode, CodegenError> {
    trace(model, parametric, selection)
}

/// [`trace_model`] with the model file's parameters as the first input of
/// every function, `p` (the parametric flavour): every length, mass,
/// inertia, stiffness, damping, cable angle and gravity a runtime input.
pub fn trace_parametric(model: &Model) -> Result<ModelCode, CodegenError> {
    trace(model, true, &Selection::default())
}

/// The variable name of parameter `path` (`tail.link.mass` → `p_tail_link_mass`).
fn parameter_variable(path: &str) -> String {
    let tail: String = path
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    format!("p_{tail}")
}

fn trace(model: &Model, parametric: bool, sel: &Selection) -> Result<ModelCode, CodegenError> {
    let wants = |name: &str| sel.wants(name, parametric);
    let (n, c) = (model.n(), model.n_inputs());
    let coords = model.coordinate_names();
    let (nu_names, nud_names) = twist_names(&coords);
    let mut t = Tracer::new();
    // traced on a copy whose fields stay put, so their addresses name them
    let mut copy = model.clone();
    let mut p_syms = Vec::new();
    let parameters: Vec<(String, &'static str, f64)> = if parametric {
        let params = copy.file.parameters_mut();
        let fields: Vec<(String, *const f64)> = (params.iter())
            .map(|p| (parameter_variable(&p.path), core::ptr::from_ref(&*p.value)))
            .collect();
        let list = params
            .iter()
            .map(|p| (p.path.clone(), p.unit, *p.value))
            .collect();
        drop(params);
        p_syms = t.parameters("p", &fields);
        list
    } else {
        Vec::new()
    };
    let model = &copy;
    let q = t.input("q", &coords);
    let nu = t.input("nu", &nu_names);
    let nud = t.input("nud", &nud_names);
    let u_names: Vec<String> = model
        .input_names()
        .iter()
        .map(|s| format!("u_{}", s.split(' ').next().unwrap_or_default()))
        .collect();
    let u = t.input("u", &u_names);
    let zero = vec![Sym::c(0.0); n];

    let id = model.inverse_dynamics_twist(&q, &nu, &nud);
    // M is symmetric: the lower triangle is the upper one mirrored, so both
    // are one set of nodes whatever order a model sums its terms in
    // (`examples/id_breakdown.rs` counts the two triangles traced apart)
    let m = model.mass_matrix_twist(&q);
    let mass: Vec<Sym> = (0..n * n)
        .map(|i| {
            let (r, c) = (i / n, i % n);
            m[r.min(c) * n + r.max(c)]
        })
        .collect();
    let bias = model.inverse_dynamics_twist(&q, &nu, &zero);
    let act = model.actuation_twist(&q);
    let legs = model.leg_angles(&q);
    // Eq. 79's system augmented, row r = [M row r | (A u − bias)_r]: the
    // mass matrix's and the bias's kinematics computed once, A never formed
    let system: Vec<Sym> = (0..n * (n + 1))
        .map(|i| {
            let (r, k) = (i / (n + 1), i % (n + 1));
            if k < n {
                mass[r * n + k]
            } else {
                let au = (0..c).fold(Sym::c(0.0), |s, j| s + act[r * c + j] * u[j]);
                au - bias[r]
            }
        })
        .collect();
    let specs = [
        FnSpec::new("inverse_dynamics", &["q", "nu", "nud"], Output::Vector(id.clone()))
            .doc(
                "Right-hand side of Eq. 3 in twist coordinates: `ID(q, ν, ν̇)`,\n\
                 `ν = [v; ω; q̇_t]`.",
            ),
        FnSpec::new(
            "mass_matrix",
            &["q"],
            Output::Matrix {
                rows: n,
                cols: n,
                data: mass,
            },
        )
        .doc("Mass matrix w.r.t. the twist, composite form (Eq. 80–83); exactly\nsymmetric (the upper triangle, mirrored)."),
        FnSpec::new("bias", &["q", "nu"], Output::Vector(bias))
            .doc("Bias `ID(q, ν, 0)`: gravity, velocity terms, springs and damping."),
        FnSpec::new(
            "actuation",
            &["q"],
            Output::Matrix {
                rows: n,
                cols: c,
                data: act.clone(),
            },
        )
        .doc("Generalized actuation `[J_qaᵀ J_taᵀ]` w.r.t. the twist (Eq. 68–78)."),
        FnSpec::new("leg_angles", &["q"], Output::Vector(legs))
            .doc("The 12 leg joint angles `[θ_ha,1, θ_hb,1, θ_k,1, …]` (Eq. 8–10)."),
        FnSpec::new(
            "forward_system",
            &["q", "nu", "u"],
            Output::Matrix {
                rows: n,
                cols: n + 1,
                data: system,
            },
        )
        .doc(
            "Eq. 79 in twist coordinates as one augmented system, n × (n + 1):\n\
             row r is `[M row r | (A u − ID(q, ν, 0))_r]`, M as `mass_matrix`,\n\
             `A = [J_qaᵀ J_taᵀ]` as `actuation` (never formed) and the bias as\n\
             `bias`, all from one kinematics pass. Solve `M ν̇ = A u − bias`.",
        ),
    ];
    let controller_specs = controller_specs(&mut t, model, sel.base, &q, &u, &wants);
    // the derivatives, by the sweep with fewer operations (docs/codegen.md)
    let derivative_specs = {
        let x: Vec<Sym> = q.iter().chain(&nu).copied().collect();
        let au: Vec<Sym> = (0..n)
            .map(|r| (0..c).fold(Sym::c(0.0), |s, j| s + act[r * c + j] * u[j]))
            .collect();
        // a Jacobian only where its function is wanted (they take seconds)
        let jacobian = |name: &str, f: &[Sym], x: &[Sym], sweep| {
            if wants(name) {
                t.jacobian(f, x, sweep)
            } else {
                Vec::new()
            }
        };
        let did = jacobian("inverse_dynamics_derivatives", &id, &x, Sweep::Smaller);
        let dau = jacobian("actuation_derivatives", &au, &q, Sweep::Smaller);
        let mut specs = vec![
            FnSpec::new(
                "inverse_dynamics_derivatives",
                &["q", "nu", "nud"],
                Output::Matrix {
                    rows: n,
                    cols: 2 * n,
                    data: did,
                },
            )
            .doc(
                "`[∂ID/∂q | ∂ID/∂ν]` of `inverse_dynamics` (Eq. 3 in twist coordinates),\n\
                 n × 2n: row i is output i, column j < n is q_j, column n + j is ν_j\n\
                 (`∂ID/∂ν̇` is `mass_matrix`).",
            ),
            FnSpec::new(
                "actuation_derivatives",
                &["q", "u"],
                Output::Matrix {
                    rows: n,
                    cols: n,
                    data: dau,
                },
            )
            .doc("`∂(A u)/∂q` of the generalized actuation force `A(q) u` (`actuation`), n × n."),
        ];
        if parametric {
            // fewer outputs (n) than parameters: the reverse sweep
            let np = p_syms.len();
            let didp = jacobian(PARAMETER_DERIVATIVE_NAMES[0], &id, &p_syms, Sweep::Reverse);
            let daup = jacobian(PARAMETER_DERIVATIVE_NAMES[1], &au, &p_syms, Sweep::Reverse);
            specs.push(
                FnSpec::new(
                    "inverse_dynamics_parameter_derivatives",
                    &["q", "nu", "nud"],
                    Output::Matrix {
                        rows: n,
                        cols: np,
                        data: didp,
                    },
                )
                .doc(
                    "`∂ID/∂p` of `inverse_dynamics`, n × P: row i is output i, column j is `p_j`.",
                ),
            );
            specs.push(
                FnSpec::new(
                    "actuation_parameter_derivatives",
                    &["q", "u"],
                    Output::Matrix {
                        rows: n,
                        cols: np,
                        data: daup,
                    },
                )
                .doc("`∂(A u)/∂p` of the generalized actuation force, n × P."),
            );
        }
        specs
    };
    if let Some(p) = t.unread_parameters().into_iter().next() {
        return Err(CodegenError::UnreadParameter { variable: p });
    }
    let with_p = |mut s: FnSpec| {
        if parametric {
            s.inputs.insert(0, "p".to_owned());
        }
        t.function(s)
    };
    let functions: Vec<Function> = (specs.into_iter().chain(controller_specs))
        .filter(|s| wants(&s.name))
        .map(with_p)
        .collect::<Result<_, _>>()?;
    let derivatives: Vec<Function> = (derivative_specs.into_iter())
        .filter(|s| wants(&s.name))
        .map(with_p)
        .collect::<Result<_, _>>()?;
    if let Some((f, v)) =
        (functions.iter().chain(&derivatives)).find_map(|f| Some((f, f.non_finite_constant()?)))
    {
        return Err(CodegenError::NonFiniteConstant {
            function: f.name().to_owned(),
            value: v.to_string(),
        });
    }
    Ok(ModelCode {
        n,
        n_inputs: c,
        coordinate_names: coords,
        input_names: model.input_names(),
        parameters,
        functions,
        derivatives,
    })
}

/// The q-space and task-space functions ([`CONTROLLER_NAMES`]) in `base`,
/// those `wants` wants.
fn controller_specs(
    t: &mut Tracer,
    model: &Model,
    base: BaseMode,
    q: &[Sym],
    u: &[Sym],
    wants: &dyn Fn(&str) -> bool,
) -> Vec<FnSpec> {
    if !CONTROLLER_NAMES.iter().any(|f| wants(f)) {
        return Vec::new();
    }
    let (n, c) = (model.n(), model.n_inputs());
    let coords = model.coordinate_names();
    let qd_names: Vec<String> = coords.iter().map(|c| format!("d_{c}")).collect();
    let qdd_names: Vec<String> = coords.iter().map(|c| format!("dd_{c}")).collect();
    let qd = t.input("qd", &qd_names);
    let qdd = t.input("qdd", &qdd_names);
    let tail_names: Vec<String> = (model.input_names().iter().skip(LEG_INPUTS))
        .map(|s| format!("ut_{}", s.split(' ').next().unwrap_or_default()))
        .collect();
    let u_tail = t.input("u_tail", &tail_names);
    let qdd_torso = t.input("qdd_torso", &qdd_names[..6]);
    let zero = vec![Sym::c(0.0); n];
    let mode = match base {
        BaseMode::Exact => "exact",
        BaseMode::Paper => "paper",
    };
    let matrix = |rows, cols, data| Output::Matrix { rows, cols, data };
    let mut specs = Vec::new();
    let mut add = |name: &str, inputs: &[&str], f: &dyn Fn() -> Output, doc: String| {
        if wants(name) {
            specs.push(FnSpec::new(name, inputs, f()).doc(doc));
        }
    };
    add(
        "inverse_dynamics_q",
        &["q", "qd", "qdd"],
        &|| Output::Vector(model.inverse_dynamics(base, q, &qd, &qdd)),
        format!("Right-hand side of Eq. 3 in q ({mode} base): `ID(q, q̇, q̈) = Bᵀ ID_ν(q, B q̇, B q̈ + Ḃ q̇)`."),
    );
    add(
        "mass_matrix_q",
        &["q"],
        &|| {
            let m = model.mass_matrix(base, q);
            // exactly symmetric, as the twist-space one
            let data = (0..n * n)
                .map(|i| m[(i / n).min(i % n) * n + (i / n).max(i % n)])
                .collect();
            matrix(n, n, data)
        },
        format!("Mass matrix in q ({mode} base): `Bᵀ M_ν B`, exactly symmetric."),
    );
    add(
        "bias_q",
        &["q", "qd"],
        &|| Output::Vector(model.inverse_dynamics(base, q, &qd, &zero)),
        format!("Bias in q ({mode} base): `ID(q, q̇, 0)`, so that `M q̈ + bias = A u`."),
    );
    add(
        "actuation_q",
        &["q"],
        &|| matrix(n, c, model.actuation(base, q)),
        format!("Generalized actuation in q ({mode} base): `Bᵀ [J_qaᵀ J_taᵀ]`, n × inputs."),
    );
    add(
        "forward_dynamics_unchecked",
        &["q", "qd", "u"],
        &|| {
            let (qdd, pivots) = model.forward_dynamics_solved(base, q, &qd, u);
            matrix(2, n, qdd.into_iter().chain(pivots).collect())
        },
        format!(
            "Eq. 79 solved in q ({mode} base), unchecked: row 0 is `q̈`, row 1 the LDLᵀ\n\
             pivots of M (all positive iff M is positive definite). `forward_dynamics`\n\
             checks them."
        ),
    );
    add(
        "min_norm_actuation_unchecked",
        &["q", "qd", "qdd"],
        &|| {
            let (u, r) = model.min_norm_actuation(base, q, &qd, &qdd);
            Output::Vector(u.into_iter().chain(r).collect())
        },
        format!(
            "The minimum-norm inputs for `q̈` ({mode} base), unchecked: `A⁺ ID(q, q̇, q̈)`\n\
             (the inputs), then the n diagonal entries of R in `Aᵀ = Q R`.\n\
             `min_norm_actuation` checks them."
        ),
    );
    add(
        "min_norm_leg_torques_unchecked",
        &["q", "qd", "qdd", "u_tail"],
        &|| {
            let (u, r) = model.min_norm_leg_torques(base, q, &qd, &qdd, &u_tail);
            Output::Vector(u.into_iter().chain(r).collect())
        },
        format!(
            "The minimum-norm leg torques for the torso rows of Eq. 3 at `q̈`, the tail's\n\
             inputs given ({mode} base), unchecked: the 12 torques, then the 6 diagonal\n\
             entries of R. `min_norm_leg_torques` checks them."
        ),
    );
    add(
        "hybrid_dynamics_unchecked",
        &["q", "qd", "qdd_torso", "u_tail"],
        &|| {
            let parts = model.hybrid_dynamics(base, q, &qd, &qdd_torso, &u_tail);
            Output::Vector(parts.into_iter().flatten().collect())
        },
        format!(
            "Hybrid dynamics of the stance ({mode} base), unchecked: the torso's `q̈` (6)\n\
             and the tail's inputs given, the 12 minimum-norm leg torques, the tail's\n\
             `q̈` (n − 6), the LDLᵀ pivots of the tail's mass block (n − 6) and R's\n\
             diagonal of the legs' block (6). `hybrid_dynamics` checks them."
        ),
    );
    add(
        "task_space",
        &["q", "qd"],
        &|| {
            let rows: Vec<Sym> = (model.task_space(base, q, &qd).iter())
                .flat_map(|p| {
                    (0..3).flat_map(move |r| {
                        std::iter::once(p.x[r])
                            .chain(p.j[r * n..(r + 1) * n].iter().copied())
                            .chain(std::iter::once(p.jdqd[r]))
                    })
                })
                .collect();
            matrix(3 * TASK_POINTS.len(), n + 2, rows)
        },
        format!(
            "The task-space points ({mode} base), three rows each in the order of\n\
             `TASK_POINTS`; row `[x | J | J̇ q̇]` with `ẋ = J q̇` (n columns)."
        ),
    );
    specs
}
