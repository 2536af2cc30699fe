//! Scheduling: the order of `let`s (dependency order, longest chains
//! first, each input read where it is first needed), sine/cosine pairing,
//! and variable names.

use std::collections::{BTreeMap, HashSet};

use crate::function::Function;
use crate::graph::{sin_cos_pairs, NodeId, Op};
use crate::passes::lanes::{Item, Src, WIDTH};

/// One statement of the function body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Step {
    /// `let name = <node>;`
    Let(NodeId),
    /// `let (s, c) = m::sin_cos(arg);`, placed at the first of the pair.
    SinCos { sin: NodeId, cos: NodeId },
    /// `let ([s0, …], [c0, …]) = m::f4::sin_cos([a0, …]);`: up to four pairs of
    /// inputs' angles side by side, placed at the first of them.
    SinCos4([Option<(NodeId, NodeId)>; WIDTH]),
    /// `let lanes_k = m::f4::add(a, b);` on four lanes, then `let [x, y, z, w] = m::f4::lanes(lanes_k);`
    Lanes(usize),
}

/// A function's body plan: parameter names, per-node variable names (none for
/// constants, which are printed inline), and the statements in order.
#[derive(Clone, Debug)]
pub(crate) struct Schedule {
    pub(crate) params: Vec<String>,
    pub(crate) names: Vec<Option<String>>,
    pub(crate) steps: Vec<Step>,
    /// The names of the lane ops' vectors (the ops are [`Function`]'s).
    pub(crate) lane_names: Vec<String>,
}

pub(crate) fn schedule(f: &Function) -> Schedule {
    let mut namer = Namer::default();
    namer.used.insert("m".to_owned()); // the math module alias
    let used_args: HashSet<u32> = f
        .nodes
        .iter()
        .filter_map(|op| match op {
            Op::Input { arg, .. } => Some(*arg),
            _ => None,
        })
        .collect();
    let params = f
        .inputs
        .iter()
        .enumerate()
        .map(|(p, arg)| {
            let name = sanitize(&arg.name);
            // an unused parameter is spelled `_q` so it does not warn
            namer.fresh(if used_args.contains(&(p as u32)) {
                name
            } else {
                format!("_{name}")
            })
        })
        .collect();

    let mut names: Vec<Option<String>> = Vec::with_capacity(f.nodes.len());
    for (id, op) in f.nodes.iter().enumerate() {
        let name = match (op, &f.hints[id]) {
            (Op::Const(_), _) => None,
            (Op::Input { arg, index }, _) => {
                Some(sanitize(&f.inputs[*arg as usize].elements[*index as usize]))
            }
            (_, Some(hint)) => Some(sanitize(hint)),
            // the argument of a sine is never a constant (it would fold)
            (Op::Sin(a), None) => Some(format!("s_{}", name_of(&names, *a, id))),
            (Op::Cos(a), None) => Some(format!("c_{}", name_of(&names, *a, id))),
            (_, None) => Some(format!("t{id}")),
        };
        names.push(name.map(|n| namer.fresh(n)));
    }

    let pairs = sin_cos_pairs(&f.nodes);
    let mut partner = BTreeMap::new();
    for &(s, c) in pairs.values() {
        partner.insert(s, (s, c));
        partner.insert(c, (s, c));
    }
    let order = inputs_at_first_use(f, f.lanes.order(&f.nodes, &height_rank(&f.nodes)));
    let lane_names = (0..f.lanes.ops.len())
        .map(|k| namer.fresh(format!("lanes_{k}")))
        .collect();
    // the pairs of inputs' angles (ready at once), four at a time, in the
    // order they are first needed; a batch of one stays a scalar call
    let mut batches: Vec<Vec<(NodeId, NodeId)>> = Vec::new();
    let mut batched = HashSet::new();
    for item in &order {
        let Item::Node(id) = *item else { continue };
        let Some(&(sin, cos)) = partner.get(&id) else {
            continue;
        };
        let Op::Sin(arg) = f.nodes[sin as usize] else {
            unreachable!("a pair starts from a sine")
        };
        if matches!(f.nodes[arg as usize], Op::Input { .. }) && batched.insert(sin) {
            if batches.last().is_none_or(|b| b.len() == WIDTH) {
                batches.push(Vec::new());
            }
            batches.last_mut().expect("just pushed").push((sin, cos));
        }
    }
    let batch_of: BTreeMap<NodeId, usize> = (batches.iter().enumerate())
        .filter(|(_, b)| b.len() > 1)
        .flat_map(|(k, b)| b.iter().map(move |&(sin, _)| (sin, k)))
        .collect();
    let mut steps = Vec::new();
    let mut paired = HashSet::new();
    let mut read = HashSet::new(); // the inputs read so far
    for item in order {
        let id = match item {
            Item::Lanes(k) => {
                steps.push(Step::Lanes(k));
                continue;
            }
            Item::Node(id) => id,
        };
        let Some(&(sin, cos)) = partner.get(&id) else {
            if !matches!(f.nodes[id as usize], Op::Input { .. }) || read.insert(id) {
                steps.push(Step::Let(id));
            }
            continue;
        };
        // the pair (or its batch) at the first of them in the order
        match batch_of.get(&sin) {
            Some(&b) => {
                if paired.insert(batches[b][0].0) {
                    let mut lanes = [None; WIDTH];
                    for (l, &p) in lanes.iter_mut().zip(&batches[b]) {
                        *l = Some(p);
                        // its angles read first (the later ones are read
                        // where their own sines were first needed)
                        let Op::Sin(arg) = f.nodes[p.0 as usize] else {
                            unreachable!("a pair starts from a sine")
                        };
                        if read.insert(arg) {
                            steps.push(Step::Let(arg));
                        }
                    }
                    steps.push(Step::SinCos4(lanes));
                }
            }
            None => {
                if paired.insert(sin) {
                    steps.push(Step::SinCos { sin, cos });
                }
            }
        }
    }
    Schedule {
        params,
        names,
        steps,
        lane_names,
    }
}

/// A priority per node, lower first: the inputs, then the rest by their
/// longest latency-weighted path to an output, longest first, so that the
/// long chains start early and the CPU overlaps the rest with them (USRT:
/// 10–15 % faster than in trace order).
fn height_rank(nodes: &[Op]) -> Vec<NodeId> {
    let mut height = vec![0usize; nodes.len()];
    for id in (0..nodes.len()).rev() {
        height[id] += crate::report::latency(&nodes[id]);
        for a in nodes[id].args() {
            height[a as usize] = height[a as usize].max(height[id]);
        }
    }
    let mut ids: Vec<usize> = (0..nodes.len()).collect();
    ids.sort_by_key(|&id| {
        (
            !matches!(nodes[id], Op::Input { .. }),
            std::cmp::Reverse(height[id]),
            id,
        )
    });
    let mut rank = vec![0; nodes.len()];
    for (r, id) in ids.into_iter().enumerate() {
        rank[id] = r as NodeId;
    }
    rank
}

/// The order with each input read just before its first user: read at the
/// top, an input stays live, and is spilled, until it is needed (USRT ID:
/// ~40 inputs stored to the stack and loaded again).
fn inputs_at_first_use(f: &Function, order: Vec<Item>) -> Vec<Item> {
    let is_input = |id: NodeId| matches!(f.nodes[id as usize], Op::Input { .. });
    let mut read = HashSet::new();
    let mut out = Vec::with_capacity(order.len());
    for item in order {
        let args: Vec<NodeId> = match item {
            Item::Node(id) if is_input(id) => continue,
            Item::Node(id) => f.nodes[id as usize].args().collect(),
            Item::Lanes(k) => (f.lanes.ops[k].args.iter())
                .flat_map(|src| match src {
                    Src::Splat(x) => vec![*x],
                    Src::Gather(xs) => xs.iter().flatten().copied().collect(),
                    Src::Vector(_) => Vec::new(),
                })
                .collect(),
        };
        for a in args {
            if is_input(a) && read.insert(a) {
                out.push(Item::Node(a));
            }
        }
        out.push(item);
    }
    // an input that is an output and nothing else
    let left = (0..f.nodes.len() as NodeId).filter(|&id| is_input(id) && !read.contains(&id));
    out.extend(left.map(Item::Node));
    out
}

fn name_of(names: &[Option<String>], arg: NodeId, id: usize) -> String {
    names[arg as usize]
        .clone()
        .unwrap_or_else(|| format!("t{id}"))
}

/// Hands out unique names, suffixing `_2`, `_3`, … on collisions.
#[derive(Default)]
struct Namer {
    used: HashSet<String>,
}

impl Namer {
    fn fresh(&mut self, preferred: String) -> String {
        let mut name = preferred.clone();
        let mut k = 2;
        while !self.used.insert(name.clone()) {
            name = format!("{preferred}_{k}");
            k += 1;
        }
        name
    }
}

/// A valid Rust identifier close to `hint`: other characters become `_`,
/// a leading digit gets a `v_` prefix, keywords get a `_` suffix.
pub(crate) fn sanitize(hint: &str) -> String {
    let mut s: String = hint
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert_str(0, "v_");
    }
    if syn::parse_str::<syn::Ident>(&s).is_err() {
        s.push('_');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An input is read right before the first statement that needs it, not
    /// at the top: here `q2` waits for the chain on `q0`, `q1` to reach it.
    #[test]
    fn an_input_is_read_where_first_needed() {
        use crate::{FnSpec, Output, Sym, Tracer};
        use quadtail_model::Real;
        let mut t = Tracer::new();
        let q = t.input_indexed("q", 3);
        let mut x = q[0] * q[1];
        for _ in 0..5 {
            x = x * x + q[0];
        }
        let y: Sym = x * q[2];
        let f = t
            .function(FnSpec::new("f", &["q"], Output::Vector(vec![y.sqrt()])))
            .unwrap();
        let s = schedule(&f);
        let at = |pred: &dyn Fn(&Op) -> bool| {
            (s.steps.iter())
                .position(|st| matches!(st, Step::Let(id) if pred(&f.nodes[*id as usize])))
                .expect("a step")
        };
        let read = |i: u32| at(&move |op: &Op| *op == Op::Input { arg: 0, index: i });
        let uses_q2 = at(&|op: &Op| {
            op.args()
                .any(|a| f.nodes[a as usize] == Op::Input { arg: 0, index: 2 })
        });
        assert!(read(0) < read(2) && read(1) < read(2));
        assert_eq!(read(2) + 1, uses_q2, "q2 read just before its user");
    }

    /// A square root off the long chain is scheduled after the chain's
    /// start: longest chain first, by height.
    #[test]
    fn the_long_chain_starts_first() {
        use crate::{FnSpec, Output, Sym, Tracer};
        use quadtail_model::Real;
        let mut t = Tracer::new();
        let q = t.input_indexed("q", 3);
        let mut x = q[0] * q[1];
        for _ in 0..8 {
            x = x * x + q[0];
        }
        let r: Sym = q[2] * q[2] + q[1];
        let spec = FnSpec::new("f", &["q"], Output::Vector(vec![x + r.sqrt()]));
        let f = t.function(spec).unwrap();
        let s = schedule(&f);
        let at = |pred: &dyn Fn(&Op) -> bool| {
            (s.steps.iter())
                .position(|st| matches!(st, Step::Let(id) if pred(&f.nodes[*id as usize])))
                .expect("a step")
        };
        let sqrt = at(&|op: &Op| matches!(op, Op::Sqrt(_)));
        let chain = at(&|op: &Op| matches!(op, Op::Mul(a, b) if a != b));
        assert!(chain < sqrt, "by height the chain starts first");
    }

    #[test]
    fn sanitize_makes_identifiers() {
        assert_eq!(sanitize("theta_k_2"), "theta_k_2");
        assert_eq!(sanitize("R[0,1]"), "R_0_1_");
        assert_eq!(sanitize("2nd"), "v_2nd");
        assert_eq!(sanitize("type"), "type_");
        assert_eq!(sanitize("self"), "self_");
        assert_eq!(sanitize("_"), "__");
        assert_eq!(sanitize(""), "v_");
    }

    #[test]
    fn namer_suffixes_duplicates() {
        let mut n = Namer::default();
        assert_eq!(n.fresh("a".into()), "a");
        assert_eq!(n.fresh("a".into()), "a_2");
        assert_eq!(n.fresh("a".into()), "a_3");
    }
}
