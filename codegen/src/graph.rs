//! The expression graph: hash-consed nodes in creation (= topological) order,
//! plus the raw record of every op call, kept only for the "before" report.

use std::collections::{BTreeMap, HashMap};

/// Index of a node; arguments always have smaller indices than their users.
pub(crate) type NodeId = u32;

/// One operation. Arguments are node indices into the graph that owns the op.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum Op {
    /// Element `index` of input argument `arg`.
    Input {
        arg: u32,
        index: u32,
    },
    /// A constant, by its bits so that hashing is exact.
    Const(u64),
    Add(NodeId, NodeId),
    Sub(NodeId, NodeId),
    Mul(NodeId, NodeId),
    Div(NodeId, NodeId),
    Neg(NodeId),
    Sqrt(NodeId),
    Sin(NodeId),
    Cos(NodeId),
    Acos(NodeId),
    Asin(NodeId),
    /// `atan2(y, x)`.
    Atan2(NodeId, NodeId),
    /// `x / sin x` given `sin x` (second argument).
    XOverSin(NodeId, NodeId),
    DivOrZero(NodeId, NodeId),
    /// `∂/∂x` of `XOverSin(x, s)` (made by differentiation, [`crate::diff`]).
    XOverSinDx(NodeId, NodeId),
    /// `∂/∂s` of `XOverSin(x, s)`.
    XOverSinDs(NodeId, NodeId),
}

/// Operation classes of the report.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum OpKind {
    Input,
    Const,
    AddSub,
    Mul,
    Div,
    Neg,
    Sqrt,
    Trig,
    Special,
}

impl Op {
    pub(crate) fn constant(v: f64) -> Op {
        Op::Const(v.to_bits())
    }

    pub(crate) fn as_const(&self) -> Option<f64> {
        match *self {
            Op::Const(bits) => Some(f64::from_bits(bits)),
            _ => None,
        }
    }

    /// The arguments, in order (at most two).
    pub(crate) fn args(&self) -> impl Iterator<Item = NodeId> {
        let (a, b) = match *self {
            Op::Input { .. } | Op::Const(_) => (None, None),
            Op::Neg(a) | Op::Sqrt(a) | Op::Sin(a) | Op::Cos(a) | Op::Acos(a) | Op::Asin(a) => {
                (Some(a), None)
            }
            Op::Add(a, b)
            | Op::Sub(a, b)
            | Op::Mul(a, b)
            | Op::Div(a, b)
            | Op::Atan2(a, b)
            | Op::XOverSin(a, b)
            | Op::DivOrZero(a, b)
            | Op::XOverSinDx(a, b)
            | Op::XOverSinDs(a, b) => (Some(a), Some(b)),
        };
        a.into_iter().chain(b)
    }

    /// The same op with every argument passed through `f`.
    pub(crate) fn map_args(self, mut f: impl FnMut(NodeId) -> NodeId) -> Op {
        match self {
            Op::Input { .. } | Op::Const(_) => self,
            Op::Add(a, b) => Op::Add(f(a), f(b)),
            Op::Sub(a, b) => Op::Sub(f(a), f(b)),
            Op::Mul(a, b) => Op::Mul(f(a), f(b)),
            Op::Div(a, b) => Op::Div(f(a), f(b)),
            Op::Atan2(a, b) => Op::Atan2(f(a), f(b)),
            Op::DivOrZero(a, b) => Op::DivOrZero(f(a), f(b)),
            Op::Neg(a) => Op::Neg(f(a)),
            Op::Sqrt(a) => Op::Sqrt(f(a)),
            Op::Sin(a) => Op::Sin(f(a)),
            Op::Cos(a) => Op::Cos(f(a)),
            Op::Acos(a) => Op::Acos(f(a)),
            Op::Asin(a) => Op::Asin(f(a)),
            Op::XOverSin(a, s) => Op::XOverSin(f(a), f(s)),
            Op::XOverSinDx(a, s) => Op::XOverSinDx(f(a), f(s)),
            Op::XOverSinDs(a, s) => Op::XOverSinDs(f(a), f(s)),
        }
    }

    pub(crate) fn kind(&self) -> OpKind {
        match self {
            Op::Input { .. } => OpKind::Input,
            Op::Const(_) => OpKind::Const,
            Op::Add(..) | Op::Sub(..) => OpKind::AddSub,
            Op::Mul(..) => OpKind::Mul,
            Op::Div(..) => OpKind::Div,
            Op::Neg(_) => OpKind::Neg,
            Op::Sqrt(_) => OpKind::Sqrt,
            Op::Sin(_) | Op::Cos(_) | Op::Acos(_) | Op::Asin(_) | Op::Atan2(..) => OpKind::Trig,
            Op::XOverSin(..) | Op::DivOrZero(..) | Op::XOverSinDx(..) | Op::XOverSinDs(..) => {
                OpKind::Special
            }
        }
    }

    /// Value of a non-input op given its arguments' values. The one place
    /// that defines the numeric meaning of each op: constant folding and the
    /// interpreter both use it, and it matches `quadtail_model::Real for f64`.
    pub(crate) fn eval(&self, val: impl Fn(NodeId) -> f64) -> f64 {
        use quadtail_model::Real;
        match *self {
            Op::Input { .. } => panic!("inputs have no value of their own"),
            Op::Const(bits) => f64::from_bits(bits),
            Op::Add(a, b) => val(a) + val(b),
            Op::Sub(a, b) => val(a) - val(b),
            Op::Mul(a, b) => val(a) * val(b),
            Op::Div(a, b) => val(a) / val(b),
            Op::Neg(a) => -val(a),
            // through the trait: f64's inherent methods would shadow it
            Op::Sqrt(a) => Real::sqrt(val(a)),
            Op::Sin(a) => Real::sin(val(a)),
            Op::Cos(a) => Real::cos(val(a)),
            Op::Acos(a) => Real::acos(val(a)),
            Op::Asin(a) => Real::asin(val(a)),
            Op::Atan2(y, x) => Real::atan2(val(y), val(x)),
            Op::XOverSin(a, s) => quadtail_model::scalar::x_over_sin(val(a), val(s)),
            Op::DivOrZero(a, b) => Real::div_or_zero(val(a), val(b)),
            Op::XOverSinDx(a, s) => quadtail_model::scalar::x_over_sin_partials(val(a), val(s)).0,
            Op::XOverSinDs(a, s) => quadtail_model::scalar::x_over_sin_partials(val(a), val(s)).1,
        }
    }
}

/// Marks the nodes reachable from `roots` (one reverse pass suffices since
/// arguments precede their users).
pub(crate) fn live_set(nodes: &[Op], roots: impl IntoIterator<Item = NodeId>) -> Vec<bool> {
    let mut live = vec![false; nodes.len()];
    for r in roots {
        live[r as usize] = true;
    }
    for id in (0..nodes.len()).rev() {
        if live[id] {
            for a in nodes[id].args() {
                live[a as usize] = true;
            }
        }
    }
    live
}

/// The simplified, hash-consed graph of one trace, and the raw record.
#[derive(Debug)]
pub(crate) struct Graph {
    /// Which trace this is, to catch `Sym`s from another one.
    pub(crate) trace: u32,
    pub(crate) nodes: Vec<Op>,
    /// Name hints by node (first name wins).
    pub(crate) names: Vec<Option<String>>,
    intern: HashMap<Op, NodeId>,
    /// Every op call as made, without sharing or folding.
    pub(crate) raw: Vec<Op>,
    /// Declared inputs: argument name and element names, by `Op::Input::arg`.
    pub(crate) inputs: Vec<(String, Vec<String>)>,
    /// The lane region being traced ([`quadtail_model::Real::lanes`]).
    lane_log: Option<LaneLog>,
    /// Lane groups of finished regions: the k-th op call of each lane, for
    /// every k; the lanes of a group may run as one SIMD operation.
    pub(crate) lane_groups: Vec<Vec<NodeId>>,
    /// Model parameters read as inputs ([`crate::Tracer::parameters`]): by
    /// the address of their field, the `(id, raw)` of their input node and
    /// whether the model has read them.
    pub(crate) params: HashMap<usize, ((NodeId, NodeId), bool)>,
    /// The raw-record node of a node: the first call that made it.
    pub(crate) raw_of: HashMap<NodeId, NodeId>,
}

/// The op calls of a lane region so far, by lane: per call, every node its
/// simplification made (the result last).
#[derive(Debug)]
struct LaneLog {
    lane: usize,
    calls: Vec<Vec<Vec<NodeId>>>,
}

impl Graph {
    pub(crate) fn new(trace: u32) -> Self {
        Graph {
            trace,
            nodes: Vec::new(),
            names: Vec::new(),
            intern: HashMap::new(),
            raw: Vec::new(),
            inputs: Vec::new(),
            lane_log: None,
            lane_groups: Vec::new(),
            params: HashMap::new(),
            raw_of: HashMap::new(),
        }
    }

    /// Starts a region of `n` lanes; false (and nothing logged) inside one.
    pub(crate) fn begin_lanes(&mut self, n: usize) -> bool {
        if self.lane_log.is_some() || n < 2 {
            return false;
        }
        self.lane_log = Some(LaneLog {
            lane: 0,
            calls: vec![Vec::new(); n],
        });
        true
    }

    pub(crate) fn set_lane(&mut self, lane: usize) {
        if let Some(log) = &mut self.lane_log {
            log.lane = lane;
        }
    }

    /// An op call begins (for the lane being traced).
    pub(crate) fn begin_call(&mut self) {
        if let Some(log) = &mut self.lane_log {
            log.calls[log.lane].push(Vec::new());
        }
    }

    /// A node made in the current op call, noted for the lane being traced.
    pub(crate) fn log(&mut self, id: NodeId) -> NodeId {
        if let Some(log) = &mut self.lane_log {
            if let Some(call) = log.calls[log.lane].last_mut() {
                call.push(id);
            }
        }
        id
    }

    /// Ends the region: the j-th node made in the k-th call of each lane
    /// form a group, where all lanes' k-th calls made as many nodes (else
    /// only their results do). Nothing if the lanes made different numbers
    /// of calls (they were not the same code). Groups of one node in every
    /// lane are shared values, not lanes.
    pub(crate) fn end_lanes(&mut self) {
        let Some(log) = self.lane_log.take() else {
            return;
        };
        let len = log.calls[0].len();
        if log.calls.iter().any(|c| c.len() != len) {
            return;
        }
        let mut seen = std::collections::HashSet::new();
        for k in 0..len {
            let made: Vec<&Vec<NodeId>> = log.calls.iter().map(|c| &c[k]).collect();
            let m = made[0].len();
            let range = if made.iter().all(|c| c.len() == m) {
                0..m
            } else {
                0..0 // the results alone, below
            };
            let pick = |j: Option<usize>| -> Option<Vec<NodeId>> {
                made.iter()
                    .map(|c| match j {
                        Some(j) => c.get(j).copied(),
                        None => c.last().copied(),
                    })
                    .collect()
            };
            let groups = range.map(Some).chain(std::iter::once(None));
            for group in groups.filter_map(pick) {
                if group.iter().any(|&id| id != group[0]) && seen.insert(group.clone()) {
                    self.lane_groups.push(group);
                }
            }
        }
    }

    /// The node for `op` exactly as given, creating it if new.
    pub(crate) fn intern(&mut self, op: Op) -> NodeId {
        if let Some(&id) = self.intern.get(&op) {
            return id;
        }
        let id = NodeId::try_from(self.nodes.len()).expect("graph exceeds u32 nodes");
        self.nodes.push(op);
        self.names.push(None);
        self.intern.insert(op, id);
        id
    }

    /// The node of `op` if it exists (without making it).
    pub(crate) fn intern_id(&self, op: Op) -> Option<&NodeId> {
        self.intern.get(&op)
    }

    /// Whether `op` is a node already (without making it).
    pub(crate) fn has(&self, op: Op) -> bool {
        self.intern.contains_key(&op)
    }

    pub(crate) fn record_raw(&mut self, op: Op) -> NodeId {
        let id = NodeId::try_from(self.raw.len()).expect("trace exceeds u32 op calls");
        self.raw.push(op);
        id
    }

    /// Records the call `op`, simplified to node `id`: as a constant when
    /// its arguments were constants, as the model's own `f64` arithmetic
    /// on them would have been (a folded parameter costs no "before" ops).
    pub(crate) fn record_call(&mut self, op: Op, id: NodeId) -> NodeId {
        let constant_args = op.args().all(|a| self.raw[a as usize].as_const().is_some());
        let raw = match self.as_const(id) {
            Some(v) if constant_args => self.record_raw(Op::constant(v)),
            _ => self.record_raw(op),
        };
        self.raw_of.entry(id).or_insert(raw);
        raw
    }

    pub(crate) fn constant(&mut self, v: f64) -> NodeId {
        self.intern(Op::constant(v))
    }

    pub(crate) fn op(&self, id: NodeId) -> Op {
        self.nodes[id as usize]
    }

    pub(crate) fn as_const(&self, id: NodeId) -> Option<f64> {
        self.op(id).as_const()
    }

    /// Attaches a name hint unless the node has one; constants take none
    /// since they are printed inline.
    pub(crate) fn name(&mut self, id: NodeId, name: &str) {
        let slot = &mut self.names[id as usize];
        if slot.is_none() && self.nodes[id as usize].as_const().is_none() {
            *slot = Some(name.to_owned());
        }
    }
}

/// Arguments that have both a sine and a cosine: `arg → (sin, cos)`.
pub(crate) fn sin_cos_pairs(nodes: &[Op]) -> BTreeMap<NodeId, (NodeId, NodeId)> {
    let mut sin = BTreeMap::new();
    let mut cos = BTreeMap::new();
    for (id, op) in nodes.iter().enumerate() {
        match *op {
            Op::Sin(a) => sin.insert(a, id as NodeId),
            Op::Cos(a) => cos.insert(a, id as NodeId),
            _ => None,
        };
    }
    sin.into_iter()
        .filter_map(|(a, s)| cos.get(&a).map(|&c| (a, (s, c))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intern_returns_the_same_node_for_the_same_op() {
        let mut g = Graph::new(0);
        let a = g.intern(Op::Input { arg: 0, index: 0 });
        let x = g.intern(Op::Sin(a));
        assert_eq!(g.intern(Op::Sin(a)), x);
        assert_eq!(g.nodes.len(), 2);
    }

    #[test]
    fn live_set_follows_arguments_only() {
        let nodes = [
            Op::Input { arg: 0, index: 0 },
            Op::Input { arg: 0, index: 1 },
            Op::Sin(0),
            Op::Cos(1),
        ];
        assert_eq!(live_set(&nodes, [2]), vec![true, false, true, false]);
    }
}
