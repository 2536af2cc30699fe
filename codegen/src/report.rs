//! Operation counts of a function before and after simplification.

use core::fmt;

use crate::graph::{Op, OpKind};

/// Counts of nodes by kind. Trigonometric: sin, cos, atan2, acos, asin;
/// special: `x_over_sin`, `div_or_zero`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OpCounts {
    pub inputs: usize,
    pub constants: usize,
    pub add_sub: usize,
    pub mul: usize,
    pub div: usize,
    pub neg: usize,
    pub sqrt: usize,
    pub trig: usize,
    pub special: usize,
}

impl OpCounts {
    /// Operations (nodes other than inputs and constants).
    pub fn ops(&self) -> usize {
        self.add_sub + self.mul + self.div + self.neg + self.sqrt + self.trig + self.special
    }

    /// All nodes.
    pub fn nodes(&self) -> usize {
        self.ops() + self.inputs + self.constants
    }

    pub(crate) fn of(nodes: &[Op], live: &[bool]) -> OpCounts {
        let mut c = OpCounts::default();
        for (op, _) in nodes.iter().zip(live).filter(|(_, &l)| l) {
            *match op.kind() {
                OpKind::Input => &mut c.inputs,
                OpKind::Const => &mut c.constants,
                OpKind::AddSub => &mut c.add_sub,
                OpKind::Mul => &mut c.mul,
                OpKind::Div => &mut c.div,
                OpKind::Neg => &mut c.neg,
                OpKind::Sqrt => &mut c.sqrt,
                OpKind::Trig => &mut c.trig,
                OpKind::Special => &mut c.special,
            } += 1;
        }
        c
    }
}

/// The report of one generated function.
///
/// `before` counts every op call that contributes to the outputs, as a naive
/// tracer (no sharing, no folding) records them; `after` counts the nodes
/// retained after simplification, hash-consing and dead-code elimination.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Report {
    pub name: String,
    pub before: OpCounts,
    pub after: OpCounts,
    /// Sine/cosine pairs of one argument, emitted as one `sin_cos` call.
    pub sin_cos_pairs: usize,
    /// The longest chain of dependent operations, in estimated cycles of
    /// latency (`report::latency`): no schedule can run the function faster.
    pub critical_path: usize,
    /// Operations on four SIMD lanes ([`quadtail_model::Real::lanes`]: the
    /// legs), the nodes they compute, and their operands gathered lane by
    /// lane.
    pub lane_ops: usize,
    pub lane_nodes: usize,
    pub lane_gathers: usize,
    /// Multiply–adds the AVX2 body fuses: scalar ones and lane ops.
    pub fused: usize,
    pub fused_lane_ops: usize,
}

/// Rough latency in cycles of one op on a current x86-64 core (Agner Fog's
/// tables; the library calls of trig measured here), for the critical path.
pub(crate) fn latency(op: &Op) -> usize {
    match op.kind() {
        OpKind::Input | OpKind::Const => 0,
        OpKind::AddSub | OpKind::Mul | OpKind::Neg => 4,
        OpKind::Div => 14,
        OpKind::Sqrt => 18,
        OpKind::Trig => 40,
        OpKind::Special => 20,
    }
}

/// Length of the latency-weighted longest path through `nodes` (arguments
/// precede their users).
pub(crate) fn critical_path(nodes: &[Op]) -> usize {
    let mut finish = vec![0usize; nodes.len()];
    for (i, op) in nodes.iter().enumerate() {
        let start = op.args().map(|a| finish[a as usize]).max().unwrap_or(0);
        finish[i] = start + latency(op);
    }
    finish.into_iter().max().unwrap_or(0)
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (b, a) = (&self.before, &self.after);
        let rows = [
            ("add/sub", b.add_sub, a.add_sub),
            ("mul", b.mul, a.mul),
            ("div", b.div, a.div),
            ("neg", b.neg, a.neg),
            ("sqrt", b.sqrt, a.sqrt),
            ("trig", b.trig, a.trig),
            ("special", b.special, a.special),
            ("ops", b.ops(), a.ops()),
            ("inputs", b.inputs, a.inputs),
            ("constants", b.constants, a.constants),
            ("nodes", b.nodes(), a.nodes()),
        ];
        writeln!(f, "fn {}", self.name)?;
        writeln!(f, "  {:<10} {:>8} {:>8}", "", "before", "after")?;
        for (label, before, after) in rows {
            writeln!(f, "  {label:<10} {before:>8} {after:>8}")?;
        }
        writeln!(f, "  sin_cos pairs: {}", self.sin_cos_pairs)?;
        writeln!(
            f,
            "  lanes: {} ops on 4 lanes for {} nodes, {} operands gathered",
            self.lane_ops, self.lane_nodes, self.lane_gathers
        )?;
        writeln!(
            f,
            "  fused multiply-adds (AVX2 body): {} scalar, {} on lanes",
            self.fused, self.fused_lane_ops
        )?;
        writeln!(f, "  critical path: ~{} cycles", self.critical_path)
    }
}
