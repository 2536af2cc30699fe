//! Extracted functions: the retained subgraph of a trace for one set of
//! outputs, self-contained so it outlives the tracer, with the passes'
//! plans (lanes, fused multiply–adds).

use crate::error::CodegenError;
use crate::graph::{live_set, sin_cos_pairs, Graph, NodeId, Op};
use crate::passes::fuse::Fusion;
use crate::passes::lanes::LanePlan;
use crate::report::{critical_path, OpCounts, Report};

/// An input argument of a generated function, emitted as `name: &[f64; N]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InputArg {
    pub name: String,
    /// One name per element; their count is `N`.
    pub elements: Vec<String>,
}

/// The shape of an output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    Vector(usize),
    Matrix { rows: usize, cols: usize },
}

impl Shape {
    pub fn len(self) -> usize {
        match self {
            Shape::Vector(n) => n,
            Shape::Matrix { rows, cols } => rows * cols,
        }
    }

    pub fn is_empty(self) -> bool {
        self.len() == 0
    }
}

/// One function, ready to evaluate ([`Function::eval`]) or emit
/// ([`crate::emit_module`]). Its nodes are in dependency order; inputs refer
/// to parameter positions.
#[derive(Clone, Debug)]
pub struct Function {
    pub(crate) name: String,
    pub(crate) doc: String,
    pub(crate) inputs: Vec<InputArg>,
    pub(crate) shape: Shape,
    pub(crate) nodes: Vec<Op>,
    pub(crate) hints: Vec<Option<String>>,
    /// Output elements (row-major), as node indices.
    pub(crate) outputs: Vec<NodeId>,
    /// The lane ops ([`crate::passes::lanes`]) chosen from the trace's lane groups.
    pub(crate) lanes: LanePlan,
    /// The multiply–adds the AVX2 body fuses ([`crate::passes::fuse`]).
    pub(crate) fusion: Fusion,
    pub(crate) report: Report,
}

impl Function {
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn doc(&self) -> &str {
        &self.doc
    }

    pub fn inputs(&self) -> &[InputArg] {
        &self.inputs
    }

    pub fn shape(&self) -> Shape {
        self.shape
    }

    /// Operation counts before and after simplification.
    pub fn report(&self) -> &Report {
        &self.report
    }

    /// A constant of the code that is NaN or infinite, if any: a model's
    /// magnitudes overflowed while it was traced.
    pub fn non_finite_constant(&self) -> Option<f64> {
        self.nodes.iter().find_map(|op| match op {
            Op::Const(bits) if !f64::from_bits(*bits).is_finite() => Some(f64::from_bits(*bits)),
            _ => None,
        })
    }

    /// The function of `outputs` (nodes of `g`, and their nodes in the raw
    /// record for the report), with `inputs` as its parameters.
    pub(crate) fn extract(
        g: &Graph,
        name: String,
        doc: String,
        inputs: &[String],
        shape: Shape,
        outputs: &[(NodeId, NodeId)],
    ) -> Result<Function, CodegenError> {
        if syn::parse_str::<syn::Ident>(&name).is_err() {
            return Err(CodegenError::BadFunctionName(name));
        }
        let args = parameter_args(g, &name, inputs)?;
        let live = live_set(&g.nodes, outputs.iter().map(|o| o.0));
        let mut local = vec![NodeId::MAX; g.nodes.len()];
        let mut nodes = Vec::new();
        let mut hints = Vec::new();
        for id in (0..g.nodes.len()).filter(|&id| live[id]) {
            let op = match g.nodes[id] {
                Op::Input { arg, index } => {
                    let Some(p) = args.iter().position(|&a| a == arg) else {
                        return Err(CodegenError::MissingInput {
                            function: name,
                            input: g.inputs[arg as usize].0.clone(),
                        });
                    };
                    Op::Input {
                        arg: p as u32,
                        index,
                    }
                }
                op => op.map_args(|a| local[a as usize]),
            };
            local[id] = nodes.len() as NodeId;
            nodes.push(op);
            hints.push(g.names[id].clone());
        }
        let raw_outputs = outputs.iter().map(|o| o.1);
        let outputs: Vec<NodeId> = outputs.iter().map(|o| local[o.0 as usize]).collect();
        let lane_groups = g
            .lane_groups
            .iter()
            .map(|grp| {
                grp.iter()
                    .map(|&id| (local[id as usize] != NodeId::MAX).then(|| local[id as usize]))
                    .collect::<Vec<_>>()
            })
            .filter(|grp| grp.iter().flatten().count() >= 2)
            .collect::<Vec<_>>();
        // the passes, on the trace's lane groups in this function's
        // numbering (`None`: not computed here)
        let lanes = LanePlan::new(&nodes, &lane_groups);
        let fusion = Fusion::new(&nodes, &outputs, &lanes);

        let raw_live = live_set(&g.raw, raw_outputs);
        let report = Report {
            name: name.clone(),
            before: OpCounts::of(&g.raw, &raw_live),
            after: OpCounts::of(&nodes, &vec![true; nodes.len()]),
            sin_cos_pairs: sin_cos_pairs(&nodes).len(),
            critical_path: critical_path(&nodes),
            lane_ops: lanes.ops.len(),
            lane_nodes: lanes.covered(),
            lane_gathers: lanes.gathers(),
            fused: fusion.absorbed.len(),
            fused_lane_ops: fusion.lane_ops.len(),
        };
        let inputs = args
            .iter()
            .map(|&a| {
                let (name, elements) = &g.inputs[a as usize];
                InputArg {
                    name: name.clone(),
                    elements: elements.clone(),
                }
            })
            .collect();
        Ok(Function {
            name,
            doc,
            inputs,
            shape,
            nodes,
            hints,
            outputs,
            lanes,
            fusion,
            report,
        })
    }
}

/// The graph's input index of each parameter.
fn parameter_args(g: &Graph, function: &str, inputs: &[String]) -> Result<Vec<u32>, CodegenError> {
    let mut args: Vec<u32> = Vec::new();
    for input in inputs {
        let err = |dup: bool| {
            let (function, input) = (function.to_owned(), input.clone());
            if dup {
                CodegenError::DuplicateInput { function, input }
            } else {
                CodegenError::UnknownInput { function, input }
            }
        };
        let arg = g
            .inputs
            .iter()
            .position(|(n, _)| n == input)
            .ok_or_else(|| err(false))? as u32;
        if args.contains(&arg) {
            return Err(err(true));
        }
        args.push(arg);
    }
    Ok(args)
}
