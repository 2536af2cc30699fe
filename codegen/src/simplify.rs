//! Local rewriting applied as each node is made: constant folding, algebraic
//! identities, sign normalisation and canonical argument order. Every rule
//! maps to a strictly simpler form, so the recursion through `make` ends.
//!
//! Rules that are not exact in IEEE arithmetic, accepted for a model that
//! stays finite: `x·0 = 0`, `0 / x = 0`, `x − x = 0`, `x / x = 1`,
//! `x / c = (1/c)·x` (one rounding more unless c is a power of two), the reassociation
//! `c1·(c2·x) = (c1c2)·x`, `c1 + (c2 + x) = (c1 + c2) + x`, and the trig
//! identities that save calls: `sin(acos x) = √(1 − x²)` (and its three
//! siblings) and the sum formulas where no new sine or cosine is needed.

use crate::graph::{Graph, NodeId, Op};

/// What a rule made of an op: an existing node, or an op to intern as is.
enum Rewritten {
    Node(NodeId),
    Op(Op),
}

use Rewritten::{Node, Op as New};

impl Graph {
    /// The node for `op` after simplification.
    pub(crate) fn make(&mut self, op: Op) -> NodeId {
        let id = match self.rewrite(op) {
            Node(id) => id,
            New(op) => self.intern(op),
        };
        // every node a rewrite makes, so that lanes line up inside it too
        self.log(id)
    }

    fn rewrite(&mut self, op: Op) -> Rewritten {
        if let Some(v) = self.fold(op) {
            return Node(self.constant(v));
        }
        match op {
            Op::Add(a, b) => self.add(a, b),
            Op::Sub(a, b) => self.sub(a, b),
            Op::Mul(a, b) => self.mul(a, b),
            Op::Div(a, b) => self.div(a, b),
            Op::Neg(a) => self.neg(a),
            Op::Sin(a) => match self.negated(a) {
                // sin(−x) = −sin x, so sin and cos of x can pair
                Some(x) => {
                    let s = self.make(Op::Sin(x));
                    Node(self.make(Op::Neg(s)))
                }
                None => self.trig_of(a, true).map_or(New(op), Node),
            },
            Op::Cos(a) => match self.negated(a) {
                Some(x) => Node(self.make(Op::Cos(x))),
                None => self.trig_of(a, false).map_or(New(op), Node),
            },
            Op::DivOrZero(a, b) => self.div_or_zero(a, b),
            _ => New(op),
        }
    }

    /// The value of `op` when all its arguments are constants.
    fn fold(&self, op: Op) -> Option<f64> {
        if matches!(op, Op::Input { .. } | Op::Const(_)) {
            return None;
        }
        if op.args().all(|a| self.as_const(a).is_some()) {
            Some(op.eval(|a| self.as_const(a).expect("checked constant")))
        } else {
            None
        }
    }

    /// Compares as `f64` (so `−0` is zero).
    fn is(&self, id: NodeId, v: f64) -> bool {
        self.as_const(id) == Some(v)
    }

    /// `x` if the node is `−x`.
    fn negated(&self, id: NodeId) -> Option<NodeId> {
        match self.op(id) {
            Op::Neg(x) => Some(x),
            _ => None,
        }
    }

    /// Argument order of commutative ops: constant first, then by index.
    fn ordered(&self, a: NodeId, b: NodeId) -> (NodeId, NodeId) {
        let key = |id: NodeId| (self.as_const(id).is_none(), id);
        if key(a) <= key(b) {
            (a, b)
        } else {
            (b, a)
        }
    }

    /// `(c, x)` if the node is `c ∘ x` for the given op with constant `c`.
    fn const_and(&self, id: NodeId, mul: bool) -> Option<(f64, NodeId)> {
        match self.op(id) {
            Op::Mul(c, x) if mul => self.as_const(c).map(|c| (c, x)),
            Op::Add(c, x) if !mul => self.as_const(c).map(|c| (c, x)),
            _ => None,
        }
    }

    fn add(&mut self, a: NodeId, b: NodeId) -> Rewritten {
        let (a, b) = self.ordered(a, b);
        if self.is(a, 0.0) {
            return Node(b);
        }
        if let Some(x) = self.negated(b) {
            return Node(self.make(Op::Sub(a, x)));
        }
        if let Some(x) = self.negated(a) {
            return Node(self.make(Op::Sub(b, x)));
        }
        if let (Some(c1), Some((c2, x))) = (self.as_const(a), self.const_and(b, false)) {
            let c = self.constant(c1 + c2);
            return Node(self.make(Op::Add(c, x)));
        }
        New(Op::Add(a, b))
    }

    fn sub(&mut self, a: NodeId, b: NodeId) -> Rewritten {
        if self.is(b, 0.0) {
            return Node(a);
        }
        if self.is(a, 0.0) {
            return Node(self.make(Op::Neg(b)));
        }
        if a == b {
            return Node(self.constant(0.0));
        }
        // x − c = (−c) + x exactly: one form whatever the constant's sign, so
        // that the legs' `x ± c` (their corners' signs differ) run as lanes
        if let Some(c) = self.as_const(b) {
            let c = self.constant(-c);
            return Node(self.make(Op::Add(c, a)));
        }
        // a − b where b − a exists: its negation (one node for both signs)
        if let Some(&ba) = self.intern_id(Op::Sub(b, a)) {
            return New(Op::Neg(ba));
        }
        if let Some(y) = self.negated(b) {
            return Node(self.make(Op::Add(a, y)));
        }
        if let Some(x) = self.negated(a) {
            let s = self.make(Op::Add(x, b));
            return Node(self.make(Op::Neg(s)));
        }
        New(Op::Sub(a, b))
    }

    fn mul(&mut self, a: NodeId, b: NodeId) -> Rewritten {
        let (a, b) = self.ordered(a, b);
        if self.is(a, 0.0) {
            return Node(self.constant(0.0));
        }
        if self.is(a, 1.0) {
            return Node(b);
        }
        if self.is(a, -1.0) {
            return Node(self.make(Op::Neg(b)));
        }
        match (self.negated(a), self.negated(b)) {
            (Some(x), Some(y)) => return Node(self.make(Op::Mul(x, y))),
            (Some(x), None) => {
                let m = self.make(Op::Mul(x, b));
                return Node(self.make(Op::Neg(m)));
            }
            (None, Some(y)) => {
                let m = self.make(Op::Mul(a, y));
                return Node(self.make(Op::Neg(m)));
            }
            (None, None) => {}
        }
        if let (Some(c1), Some((c2, x))) = (self.as_const(a), self.const_and(b, true)) {
            let c = self.constant(c1 * c2);
            return Node(self.make(Op::Mul(c, x)));
        }
        New(Op::Mul(a, b))
    }

    fn div(&mut self, a: NodeId, b: NodeId) -> Rewritten {
        if self.is(a, 0.0) {
            return Node(self.constant(0.0));
        }
        // a division by a constant is a product by its reciprocal (a division
        // costs several products)
        if let Some(c) = self.as_const(b).filter(|c| c.is_finite() && *c != 0.0) {
            let r = self.constant(1.0 / c);
            return Node(self.make(Op::Mul(r, a)));
        }
        if a == b {
            return Node(self.constant(1.0));
        }
        match (self.negated(a), self.negated(b)) {
            (Some(x), Some(y)) => Node(self.make(Op::Div(x, y))),
            (Some(x), None) => {
                let d = self.make(Op::Div(x, b));
                Node(self.make(Op::Neg(d)))
            }
            (None, Some(y)) => {
                let d = self.make(Op::Div(a, y));
                Node(self.make(Op::Neg(d)))
            }
            (None, None) => New(Op::Div(a, b)),
        }
    }

    fn neg(&mut self, a: NodeId) -> Rewritten {
        match self.op(a) {
            Op::Neg(x) => Node(x),
            // −(x − y) stays a negation (`y − x` is made as one too, see
            // `sub`), which a product or sum that uses it can absorb
            Op::Sub(..) => New(Op::Neg(a)),
            Op::Mul(c, x) if self.as_const(c).is_some() => {
                let c = self.constant(-self.as_const(c).expect("checked constant"));
                Node(self.make(Op::Mul(c, x)))
            }
            _ => New(Op::Neg(a)),
        }
    }

    /// `sin a` (or `cos a`) without a call where that is cheaper: of an
    /// inverse sine or cosine it is algebraic, and of a sum whose terms are
    /// cheap in turn it expands (`sin(x + y) = sx·cy + cx·sy`).
    fn trig_of(&mut self, a: NodeId, sin: bool) -> Option<NodeId> {
        let one = self.constant(1.0);
        let root = |g: &mut Graph, x: NodeId| {
            let x2 = g.make(Op::Mul(x, x));
            let d = g.make(Op::Sub(one, x2));
            g.make(Op::Sqrt(d))
        };
        match (self.op(a), sin) {
            (Op::Asin(x), true) | (Op::Acos(x), false) => Some(x),
            // asin ∈ [−π/2, π/2] and acos ∈ [0, π]: the root's sign is +
            (Op::Asin(x), false) | (Op::Acos(x), true) => Some(root(self, x)),
            (Op::Add(x, y) | Op::Sub(x, y), _) if self.cheap_trig(x) && self.cheap_trig(y) => {
                let plus = matches!(self.op(a), Op::Add(..));
                let (sx, cx) = (self.make(Op::Sin(x)), self.make(Op::Cos(x)));
                let (sy, cy) = (self.make(Op::Sin(y)), self.make(Op::Cos(y)));
                let (l, r, add) = if sin {
                    (self.make(Op::Mul(sx, cy)), self.make(Op::Mul(cx, sy)), plus)
                } else {
                    (
                        self.make(Op::Mul(cx, cy)),
                        self.make(Op::Mul(sx, sy)),
                        !plus,
                    )
                };
                Some(self.make(if add { Op::Add(l, r) } else { Op::Sub(l, r) }))
            }
            _ => None,
        }
    }

    /// Whether sine and cosine of `x` cost no new call: a constant, an
    /// inverse sine or cosine, a sum of such, or an argument already paired.
    fn cheap_trig(&self, x: NodeId) -> bool {
        match self.op(x) {
            Op::Const(_) | Op::Asin(_) | Op::Acos(_) => true,
            Op::Add(a, b) | Op::Sub(a, b) => self.cheap_trig(a) && self.cheap_trig(b),
            Op::Neg(a) => self.cheap_trig(a),
            _ => self.has(Op::Sin(x)) && self.has(Op::Cos(x)),
        }
    }

    fn div_or_zero(&mut self, a: NodeId, b: NodeId) -> Rewritten {
        if self.is(a, 0.0) || self.is(b, 0.0) {
            return Node(self.constant(0.0));
        }
        if self.as_const(b).is_some() {
            return Node(self.make(Op::Div(a, b)));
        }
        New(Op::DivOrZero(a, b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn graph_with_inputs(n: u32) -> (Graph, Vec<NodeId>) {
        let mut g = Graph::new(0);
        let xs = (0..n)
            .map(|i| g.intern(Op::Input { arg: 0, index: i }))
            .collect();
        (g, xs)
    }

    #[test]
    fn commutative_ops_share_one_node_whatever_the_order() {
        let (mut g, x) = graph_with_inputs(2);
        assert_eq!(g.make(Op::Add(x[0], x[1])), g.make(Op::Add(x[1], x[0])));
        assert_eq!(g.make(Op::Mul(x[0], x[1])), g.make(Op::Mul(x[1], x[0])));
    }

    #[test]
    fn negation_moves_out_of_products_and_into_constants() {
        let (mut g, x) = graph_with_inputs(2);
        let nx = g.make(Op::Neg(x[0]));
        let p = g.make(Op::Mul(nx, x[1]));
        let q = g.make(Op::Mul(x[0], x[1]));
        assert_eq!(g.op(p), Op::Neg(q));
        let two = g.constant(2.0);
        let r = g.make(Op::Mul(two, nx));
        let m2 = g.constant(-2.0);
        assert_eq!(g.op(r), Op::Mul(m2, x[0]));
    }

    #[test]
    fn subtracting_a_constant_is_adding_its_negation() {
        let (mut g, x) = graph_with_inputs(1);
        let (m, h) = (g.constant(-0.5), g.constant(0.5));
        let s = g.make(Op::Sub(x[0], h));
        assert_eq!(g.op(s), Op::Add(m, x[0]));
        assert_eq!(g.make(Op::Add(x[0], m)), s);
        // and it folds into a constant sum
        let t = g.make(Op::Sub(s, m));
        assert_eq!(t, x[0]);
    }

    #[test]
    fn sin_of_negation_pairs_with_cos() {
        let (mut g, x) = graph_with_inputs(1);
        let nx = g.make(Op::Neg(x[0]));
        let c = g.make(Op::Cos(nx));
        assert_eq!(g.op(c), Op::Cos(x[0]));
        let s = g.make(Op::Sin(nx));
        let s0 = g.make(Op::Sin(x[0]));
        assert_eq!(g.op(s), Op::Neg(s0));
    }

    #[test]
    fn div_or_zero_by_a_constant_is_a_division_or_zero() {
        let (mut g, x) = graph_with_inputs(1);
        let z = g.constant(0.0);
        let two = g.constant(2.0);
        assert_eq!(g.make(Op::DivOrZero(x[0], z)), z);
        let d = g.make(Op::DivOrZero(x[0], two));
        let half = g.constant(0.5);
        assert_eq!(g.op(d), Op::Mul(half, x[0]));
    }

    #[test]
    fn a_difference_and_its_reverse_share_one_node() {
        let (mut g, x) = graph_with_inputs(2);
        let ab = g.make(Op::Sub(x[0], x[1]));
        let ba = g.make(Op::Sub(x[1], x[0]));
        assert_eq!(g.op(ba), Op::Neg(ab));
        assert_eq!(g.make(Op::Neg(ab)), ba);
        // and the sign is absorbed by a product that uses it
        let p = g.make(Op::Mul(ba, x[0]));
        assert_eq!(g.op(p), Op::Neg(g.make(Op::Mul(ab, x[0]))));
    }

    #[test]
    fn division_by_a_constant_is_a_product_and_zero_over_x_is_zero() {
        let (mut g, x) = graph_with_inputs(2);
        let four = g.constant(4.0);
        let d = g.make(Op::Div(x[0], four));
        let quarter = g.constant(0.25);
        assert_eq!(g.op(d), Op::Mul(quarter, x[0]));
        let z = g.constant(0.0);
        assert_eq!(g.make(Op::Div(z, x[1])), z);
        // a division by a variable stays
        let q = g.make(Op::Div(x[0], x[1]));
        assert_eq!(g.op(q), Op::Div(x[0], x[1]));
    }
}
