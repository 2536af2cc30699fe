//! Differentiation of the traced graph: the Jacobian of some nodes with
//! respect to others, as new nodes of the same graph, so the derivative
//! code is simplified, hash-consed, extracted and emitted like any other.
//!
//! Each op's local partials (`∂node/∂arg`, nodes themselves: `cos a` for
//! `sin a`, `1/b` and `−(a/b)/b` for `a/b`, …) are made once and shared by
//! every direction. Two sweeps over them (docs/codegen.md, "Derivatives"):
//!
//! - **forward**: one tangent per wrt-node, pushed through the nodes that
//!   depend on it (dependency bit sets skip the rest);
//! - **reverse**: one adjoint per output, pulled back through the nodes it
//!   depends on.
//!
//! Both give the same values up to round-off; [`Sweep::Smaller`] builds both
//! and keeps the one with fewer operations.

use std::collections::HashMap;

use crate::graph::{live_set, Graph, NodeId, Op};

/// Which sweep builds a Jacobian.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sweep {
    Forward,
    Reverse,
    /// Both, keeping the one whose extracted code has fewer operations.
    Smaller,
}

/// No tangent or adjoint: an exact zero.
const ZERO: NodeId = NodeId::MAX;

/// `(arg, ∂node/∂arg)` for each argument of a node that can carry a
/// derivative.
type Partials = [(NodeId, NodeId); 2];

impl Graph {
    /// The raw-record node of `id`: the call that made it, or else a copy of
    /// its op over its arguments' raw nodes (a node a rewrite made).
    pub(crate) fn raw_node(&mut self, id: NodeId) -> NodeId {
        if let Some(&r) = self.raw_of.get(&id) {
            return r;
        }
        let op = self.nodes[id as usize];
        let args: Vec<NodeId> = op.args().collect();
        let raw_args: Vec<NodeId> = args.iter().map(|&a| self.raw_node(a)).collect();
        let mut k = 0;
        let raw_op = op.map_args(|_| {
            k += 1;
            raw_args[k - 1]
        });
        let r = self.record_raw(raw_op);
        self.raw_of.insert(id, r);
        r
    }

    /// `op` made (simplified) and recorded as one call of the raw record.
    fn derived(&mut self, op: Op) -> NodeId {
        let raw_args: Vec<NodeId> = op.args().map(|a| self.raw_node(a)).collect();
        let id = self.make(op);
        let mut k = 0;
        let raw_op = op.map_args(|_| {
            k += 1;
            raw_args[k - 1]
        });
        self.record_call(raw_op, id);
        id
    }

    fn c(&mut self, v: f64) -> NodeId {
        self.derived(Op::constant(v))
    }

    /// The local partials of node `id` (made on first use).
    fn partials(&mut self, id: NodeId, memo: &mut HashMap<NodeId, Partials>) -> Partials {
        if let Some(p) = memo.get(&id) {
            return *p;
        }
        let none = (ZERO, ZERO);
        let one = self.c(1.0);
        let p = match self.nodes[id as usize] {
            Op::Input { .. } | Op::Const(_) => [none, none],
            Op::Add(a, b) => [(a, one), (b, one)],
            Op::Sub(a, b) => [(a, one), (b, self.c(-1.0))],
            Op::Neg(a) => [(a, self.c(-1.0)), none],
            Op::Mul(a, b) => [(a, b), (b, a)],
            // d(a/b) = da/b − (a/b)·db/b
            Op::Div(a, b) => {
                let inv = self.derived(Op::Div(one, b));
                let r = self.derived(Op::Mul(id, inv));
                [(a, inv), (b, self.derived(Op::Neg(r)))]
            }
            // 0 where b = 0, as the op itself
            Op::DivOrZero(a, b) => {
                let inv = self.derived(Op::DivOrZero(one, b));
                let r = self.derived(Op::Neg(id));
                [(a, inv), (b, self.derived(Op::DivOrZero(r, b)))]
            }
            Op::Sqrt(a) => {
                let half = self.c(0.5);
                [(a, self.derived(Op::Div(half, id))), none]
            }
            Op::Sin(a) => [(a, self.derived(Op::Cos(a))), none],
            Op::Cos(a) => {
                let s = self.derived(Op::Sin(a));
                [(a, self.derived(Op::Neg(s))), none]
            }
            // d acos a = −da / √(1 − a²), d asin a = da / √(1 − a²)
            Op::Acos(a) | Op::Asin(a) => {
                let a2 = self.derived(Op::Mul(a, a));
                let d = self.derived(Op::Sub(one, a2));
                let r = self.derived(Op::Sqrt(d));
                let sign = if matches!(self.nodes[id as usize], Op::Acos(_)) {
                    -1.0
                } else {
                    1.0
                };
                let s = self.c(sign);
                [(a, self.derived(Op::Div(s, r))), none]
            }
            // d atan2(y, x) = (x dy − y dx) / (x² + y²)
            Op::Atan2(y, x) => {
                let (x2, y2) = (self.derived(Op::Mul(x, x)), self.derived(Op::Mul(y, y)));
                let r2 = self.derived(Op::Add(x2, y2));
                let inv = self.derived(Op::Div(one, r2));
                let dy = self.derived(Op::Mul(x, inv));
                let yi = self.derived(Op::Mul(y, inv));
                [(y, dy), (x, self.derived(Op::Neg(yi)))]
            }
            Op::XOverSin(a, s) => [
                (a, self.derived(Op::XOverSinDx(a, s))),
                (s, self.derived(Op::XOverSinDs(a, s))),
            ],
            Op::XOverSinDx(..) | Op::XOverSinDs(..) => {
                panic!("second derivatives of x / sin x are not defined")
            }
        };
        memo.insert(id, p);
        p
    }

    /// `acc + factor·d` (with `ZERO` as 0).
    fn accumulate(&mut self, acc: NodeId, factor: NodeId, d: NodeId) -> NodeId {
        if d == ZERO || factor == ZERO {
            return acc;
        }
        let term = self.derived(Op::Mul(factor, d));
        if acc == ZERO {
            term
        } else {
            self.derived(Op::Add(acc, term))
        }
    }

    /// Which of `wrt` each node depends on, as bit sets of `words` u64s.
    fn dependencies(&self, len: usize, wrt: &[NodeId], live: &[bool]) -> (Vec<u64>, usize) {
        let words = wrt.len().div_ceil(64).max(1);
        let mut deps = vec![0u64; len * words];
        for (k, &w) in wrt.iter().enumerate() {
            deps[w as usize * words + k / 64] |= 1 << (k % 64);
        }
        for id in 0..len {
            if !live[id] {
                continue;
            }
            for a in self.nodes[id].args() {
                for w in 0..words {
                    deps[id * words + w] |= deps[a as usize * words + w];
                }
            }
        }
        (deps, words)
    }

    /// `∂outputs/∂wrt`, row-major (`outputs.len()` × `wrt.len()`), by
    /// `sweep` (`Smaller` is decided by the caller, who can count).
    pub(crate) fn jacobian(
        &mut self,
        outputs: &[NodeId],
        wrt: &[NodeId],
        sweep: Sweep,
    ) -> Vec<NodeId> {
        let len = self.nodes.len();
        let live = live_set(&self.nodes, outputs.iter().copied());
        let (deps, words) = self.dependencies(len, wrt, &live);
        let has = |id: NodeId, k: usize| deps[id as usize * words + k / 64] >> (k % 64) & 1 == 1;
        let any = |id: NodeId| {
            deps[id as usize * words..(id as usize + 1) * words]
                .iter()
                .any(|w| *w != 0)
        };
        let mut memo = HashMap::new();
        let (m, n) = (outputs.len(), wrt.len());
        let mut jac = vec![ZERO; m * n];
        match sweep {
            Sweep::Forward | Sweep::Smaller => {
                for k in 0..n {
                    let mut tan = vec![ZERO; len];
                    tan[wrt[k] as usize] = self.c(1.0);
                    for id in 0..len as NodeId {
                        if !live[id as usize] || !has(id, k) || id == wrt[k] {
                            continue;
                        }
                        let p = self.partials(id, &mut memo);
                        let mut acc = ZERO;
                        for (arg, factor) in p {
                            if arg != ZERO && has(arg, k) {
                                acc = self.accumulate(acc, factor, tan[arg as usize]);
                            }
                        }
                        tan[id as usize] = acc;
                    }
                    for (i, &o) in outputs.iter().enumerate() {
                        jac[i * n + k] = tan[o as usize];
                    }
                }
            }
            Sweep::Reverse => {
                let index: HashMap<NodeId, usize> =
                    wrt.iter().enumerate().map(|(k, &w)| (w, k)).collect();
                for (i, &o) in outputs.iter().enumerate() {
                    let mut adj = vec![ZERO; len];
                    adj[o as usize] = self.c(1.0);
                    for id in (0..=o).rev() {
                        let a = adj[id as usize];
                        if a == ZERO || !any(id) {
                            continue;
                        }
                        if let Some(&k) = index.get(&id) {
                            jac[i * n + k] = a;
                            // an input has no arguments; a wrt-node that has
                            // some is held fixed, as in the forward sweep
                            continue;
                        }
                        let p = self.partials(id, &mut memo);
                        for (arg, factor) in p {
                            if arg != ZERO && any(arg) {
                                adj[arg as usize] = self.accumulate(adj[arg as usize], factor, a);
                            }
                        }
                    }
                }
            }
        }
        let zero = self.c(0.0);
        jac.into_iter()
            .map(|d| if d == ZERO { zero } else { d })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn graph_of(
        f: impl FnOnce(&mut Graph, &[NodeId]) -> Vec<NodeId>,
        n: usize,
    ) -> (Graph, Vec<NodeId>, Vec<NodeId>) {
        let mut g = Graph::new(0);
        let x: Vec<NodeId> = (0..n as u32)
            .map(|i| g.intern(Op::Input { arg: 0, index: i }))
            .collect();
        let y = f(&mut g, &x);
        (g, x, y)
    }

    fn eval(g: &Graph, x: &[f64], ids: &[NodeId]) -> Vec<f64> {
        let mut v = Vec::with_capacity(g.nodes.len());
        for op in &g.nodes {
            v.push(match *op {
                Op::Input { index, .. } => x[index as usize],
                op => op.eval(|a| v[a as usize]),
            });
        }
        ids.iter().map(|&i| v[i as usize]).collect()
    }

    #[test]
    fn both_sweeps_match_central_differences_for_every_op() {
        let f = |g: &mut Graph, x: &[NodeId]| {
            let (a, b) = (x[0], x[1]);
            let s = g.make(Op::Sin(a));
            let c = g.make(Op::Cos(b));
            let m = g.make(Op::Mul(s, c));
            let d = g.make(Op::Div(m, b));
            let q = g.make(Op::Sqrt(b));
            let k = g.constant(0.3);
            let h = g.make(Op::Mul(a, k));
            let ac = g.make(Op::Acos(h));
            let asn = g.make(Op::Asin(h));
            let t = g.make(Op::Atan2(a, c));
            let sa = g.make(Op::Sin(h));
            let xs = g.make(Op::XOverSin(h, sa));
            let dz = g.make(Op::DivOrZero(a, q));
            let n = g.make(Op::Neg(d));
            let e = g.make(Op::Sub(n, ac));
            vec![e, asn, t, xs, dz, g.make(Op::Add(q, m))]
        };
        for sweep in [Sweep::Forward, Sweep::Reverse] {
            let (mut g, x, y) = graph_of(f, 2);
            let jac = g.jacobian(&y, &x, sweep);
            for p in [[0.7, 1.3], [-0.02, 0.4], [1e-3, 2.0]] {
                let j = eval(&g, &p, &jac);
                for k in 0..2 {
                    let h = 1e-6;
                    let (mut lo, mut hi) = (p, p);
                    lo[k] -= h;
                    hi[k] += h;
                    let (yl, yh) = (eval(&g, &lo, &y), eval(&g, &hi, &y));
                    for i in 0..y.len() {
                        let fd = (yh[i] - yl[i]) / (2.0 * h);
                        let d = j[i * 2 + k];
                        assert!(
                            (d - fd).abs() < 1e-7 * (1.0 + fd.abs()),
                            "{sweep:?} ∂y{i}/∂x{k} at {p:?}: {d} vs {fd}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_derivative_that_is_zero_is_the_constant_zero() {
        let (mut g, x, y) = graph_of(|g, x| vec![g.make(Op::Sin(x[0]))], 2);
        for sweep in [Sweep::Forward, Sweep::Reverse] {
            let jac = g.jacobian(&y, &x, sweep);
            assert_eq!(g.as_const(jac[1]), Some(0.0));
            assert_eq!(g.nodes[jac[0] as usize], Op::Cos(x[0]));
        }
    }
}
