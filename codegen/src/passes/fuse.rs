//! Fused multiply–add for the AVX2 body: an add or subtract one of whose
//! operands is a product read nowhere else becomes one `fma` (one rounding
//! instead of two), for scalars and for whole lane ops. The baseline body
//! keeps the separate product; [`Function::eval_fma`](crate::Function::eval_fma)
//! gives the fused body's bits.

use std::collections::{HashMap, HashSet};

use crate::graph::{NodeId, Op};
use crate::passes::lanes::{LaneKind, LanePlan, Src};

/// `x y + c`, `x y − c` or `c − x y`, each rounded once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum FmaKind {
    Add,
    Sub,
    NegAdd,
}

/// One fused node: `kind` of `x y` and `c`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Fma {
    pub(crate) x: NodeId,
    pub(crate) y: NodeId,
    pub(crate) c: NodeId,
    pub(crate) kind: FmaKind,
}

impl Fma {
    pub(crate) fn eval(&self, val: impl Fn(NodeId) -> f64) -> f64 {
        let (x, y, c) = (val(self.x), val(self.y), val(self.c));
        match self.kind {
            FmaKind::Add => x.mul_add(y, c),
            FmaKind::Sub => x.mul_add(y, -c),
            FmaKind::NegAdd => (-x).mul_add(y, c),
        }
    }
}

/// A lane op fused with the product lane op `prod`, its operand `operand`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct LaneFma {
    pub(crate) prod: usize,
    pub(crate) operand: usize,
    pub(crate) kind: FmaKind,
}

/// The fusions of one function.
#[derive(Clone, Debug, Default)]
pub(crate) struct Fusion {
    /// Every fused node, scalar or a lane of a fused lane op.
    pub(crate) nodes: HashMap<NodeId, Fma>,
    /// Scalar products not stated: their one reader fuses them.
    pub(crate) absorbed: HashSet<NodeId>,
    /// Fused lane ops by index.
    pub(crate) lane_ops: HashMap<usize, LaneFma>,
    /// Product lane ops not stated.
    pub(crate) absorbed_ops: HashSet<usize>,
}

impl Fusion {
    pub(crate) fn new(nodes: &[Op], outputs: &[NodeId], plan: &LanePlan) -> Fusion {
        let mut users = vec![0usize; nodes.len()];
        for op in nodes {
            for a in op.args() {
                users[a as usize] += 1;
            }
        }
        for &o in outputs {
            users[o as usize] += 1;
        }
        let mut fusion = Fusion::default();
        // the node-level fma of `sum` (an add or subtract) reading product `p`
        let fma_of = |sum: NodeId, p: NodeId| -> Fma {
            let Op::Mul(x, y) = nodes[p as usize] else {
                unreachable!("only products fuse")
            };
            let (kind, c) = match nodes[sum as usize] {
                Op::Add(a, b) => (FmaKind::Add, if a == p { b } else { a }),
                Op::Sub(a, b) if a == p => (FmaKind::Sub, b),
                Op::Sub(a, _) => (FmaKind::NegAdd, a),
                _ => unreachable!("only sums fuse"),
            };
            Fma { x, y, c, kind }
        };

        // scalars: the first operand that is a lone product, else the second
        let scalar = |id: NodeId| !plan.owner.contains_key(&id);
        for (id, op) in nodes.iter().enumerate() {
            let id = id as NodeId;
            let (Op::Add(a, b) | Op::Sub(a, b)) = *op else {
                continue;
            };
            if !scalar(id) {
                continue;
            }
            let lone = |p: NodeId| {
                matches!(nodes[p as usize], Op::Mul(..)) && scalar(p) && users[p as usize] == 1
            };
            if let Some(p) = [a, b].into_iter().find(|&p| lone(p)) {
                fusion.nodes.insert(id, fma_of(id, p));
                fusion.absorbed.insert(p);
            }
        }

        // lane ops: a sum whose operand is the whole vector of a product op
        // that nothing else reads, every lane of both owned by its op
        let mut vector_uses = vec![0usize; plan.ops.len()];
        for op in &plan.ops {
            for src in &op.args {
                if let Src::Vector(h) = src {
                    vector_uses[*h] += 1;
                }
            }
        }
        let owns_all = |k: usize| {
            (plan.ops[k].lanes.iter().enumerate())
                .all(|(i, l)| l.is_none_or(|id| plan.owner.get(&id) == Some(&(k, i))))
        };
        for (k, op) in plan.ops.iter().enumerate() {
            if !matches!(op.kind, LaneKind::Add | LaneKind::Sub) || !owns_all(k) {
                continue;
            }
            let found = op.args.iter().enumerate().find_map(|(j, src)| {
                let Src::Vector(h) = *src else { return None };
                let ok = plan.ops[h].kind == LaneKind::Mul
                    && vector_uses[h] == 1
                    && owns_all(h)
                    && (plan.ops[h].lanes.iter().zip(&op.lanes)).all(|(p, s)| match (p, s) {
                        (None, _) => true,
                        (Some(p), Some(s)) => {
                            users[*p as usize] == 1 && nodes[*s as usize].args().any(|a| a == *p)
                        }
                        (Some(_), None) => false,
                    });
                ok.then_some((h, j))
            });
            let Some((h, j)) = found else { continue };
            let mut kind = None;
            for (p, s) in plan.ops[h].lanes.iter().zip(&op.lanes) {
                if let (Some(p), Some(s)) = (p, s) {
                    let fma = fma_of(*s, *p);
                    debug_assert!(kind.is_none_or(|k| k == fma.kind), "one kind per op");
                    kind = Some(fma.kind);
                    fusion.nodes.insert(*s, fma);
                }
            }
            let kind = kind.expect("a product op has a lane");
            let lane = LaneFma {
                prod: h,
                operand: j,
                kind,
            };
            fusion.lane_ops.insert(k, lane);
            fusion.absorbed_ops.insert(h);
        }
        fusion
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lone_product_fuses_a_shared_one_does_not() {
        let nodes = [
            Op::Input { arg: 0, index: 0 }, // 0: x
            Op::Input { arg: 0, index: 1 }, // 1: y
            Op::Mul(0, 1),                  // 2: read once
            Op::Add(2, 0),                  // 3: x y + x
            Op::Mul(0, 0),                  // 4: read twice
            Op::Sub(1, 4),                  // 5
            Op::Sub(4, 1),                  // 6
            Op::Mul(1, 1),                  // 7: read once
            Op::Sub(0, 7),                  // 8: x − y y
            Op::Mul(1, 0),                  // 9: an output
            Op::Add(9, 1),                  // 10
        ];
        let f = Fusion::new(&nodes, &[3, 5, 6, 8, 9, 10], &LanePlan::default());
        let fma = |x, y, c, kind| Fma { x, y, c, kind };
        assert_eq!(f.nodes.len(), 2);
        assert_eq!(f.nodes[&3], fma(0, 1, 0, FmaKind::Add));
        assert_eq!(f.nodes[&8], fma(1, 1, 0, FmaKind::NegAdd));
        assert_eq!(f.absorbed, HashSet::from([2, 7]));
        // one rounding: x y − c where the product alone rounds to c
        let (x, y) = (1.0 + f64::EPSILON, 1.0 - f64::EPSILON);
        let c = x * y;
        let sub = fma(0, 1, 2, FmaKind::Sub).eval(|id| [x, y, c][id as usize]);
        assert_eq!(sub, x.mul_add(y, -c));
        assert_ne!(sub, 0.0);
        let neg = fma(0, 1, 2, FmaKind::NegAdd).eval(|id| [x, y, c][id as usize]);
        assert_eq!(neg, -sub);
    }
}
