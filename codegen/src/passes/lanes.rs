//! SIMD lanes: the k-th op calls of the lanes of a region
//! ([`quadtail_model::Real::lanes`], the four legs) become one operation on
//! `[f64; 4]` where they are the same arithmetic op.
//!
//! Correctness does not rest on the grouping: every lane of a lane op computes
//! exactly its own node's op on its own node's operands (gathered from
//! wherever they are); the grouping only decides how much runs side by side.

use std::cmp::Reverse;
use std::collections::HashMap;

use crate::graph::{NodeId, Op};

/// Lanes of the emitted vector type.
pub(crate) const WIDTH: usize = 4;

/// An arithmetic op that runs lane-wise.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum LaneKind {
    Add,
    Sub,
    Mul,
    Div,
    Neg,
    Sqrt,
    Atan2,
    XOverSin,
}

impl LaneKind {
    fn of(op: &Op) -> Option<LaneKind> {
        Some(match op {
            Op::Add(..) => LaneKind::Add,
            Op::Sub(..) => LaneKind::Sub,
            Op::Mul(..) => LaneKind::Mul,
            Op::Div(..) => LaneKind::Div,
            Op::Neg(_) => LaneKind::Neg,
            Op::Sqrt(_) => LaneKind::Sqrt,
            Op::Atan2(..) => LaneKind::Atan2,
            Op::XOverSin(..) => LaneKind::XOverSin,
            _ => return None,
        })
    }

    fn commutes(self) -> bool {
        matches!(self, LaneKind::Add | LaneKind::Mul)
    }
}

/// A statement of the emitted function.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum Item {
    Node(NodeId),
    Lanes(usize),
}

/// Where an operand vector comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum Src {
    /// The result of lane op `k`.
    Vector(usize),
    /// One node in every lane.
    Splat(NodeId),
    /// A node per lane (`None`: a lane nobody reads; any value will do).
    Gather([Option<NodeId>; WIDTH]),
}

/// One operation on all lanes.
#[derive(Clone, Debug)]
pub(crate) struct LaneOp {
    pub(crate) kind: LaneKind,
    /// The node each lane computes (`None`: not needed in this function).
    pub(crate) lanes: [Option<NodeId>; WIDTH],
    /// One operand for `Neg`/`Sqrt`, two otherwise.
    pub(crate) args: Vec<Src>,
}

/// The lane ops of a function and which lane of which op computes a node.
#[derive(Clone, Debug, Default)]
pub(crate) struct LanePlan {
    pub(crate) ops: Vec<LaneOp>,
    pub(crate) owner: HashMap<NodeId, (usize, usize)>,
}

impl LanePlan {
    /// Chooses the lane ops of a function with `nodes` and `groups`: of a
    /// group, the lanes that make its most common arithmetic op and that no
    /// earlier group owns, if they are at least two distinct nodes (a lane
    /// that folded to another op sits out and is a statement of its own).
    /// Lane ops reusing each other's nodes crosswise could make a cycle:
    /// then one op of the cycle is dropped (its nodes become statements of
    /// their own), until the statements can be ordered.
    pub(crate) fn new(nodes: &[Op], groups: &[Vec<Option<NodeId>>]) -> LanePlan {
        // a region of any width runs WIDTH lanes at a time, the last padded
        let chunks: Vec<[Option<NodeId>; WIDTH]> = groups
            .iter()
            .flat_map(|g| g.chunks(WIDTH))
            .map(|c| {
                let mut grp = [None; WIDTH];
                grp[..c.len()].copy_from_slice(c);
                grp
            })
            .collect();
        let mut banned = std::collections::HashSet::new();
        loop {
            let (plan, chunk_of) = Self::build(nodes, &chunks, &banned);
            match plan.try_order(nodes, None) {
                Ok(_) => return plan,
                Err(k) => {
                    banned.insert(chunk_of[k]);
                }
            }
        }
    }

    fn build(
        nodes: &[Op],
        chunks: &[[Option<NodeId>; WIDTH]],
        banned: &std::collections::HashSet<usize>,
    ) -> (LanePlan, Vec<usize>) {
        // and the chunk each op came from
        let mut plan = LanePlan::default();
        let mut chunk_of = Vec::new();
        for (c, grp) in chunks.iter().enumerate() {
            if banned.contains(&c) {
                continue;
            }
            // the lanes that make the group's most common op (a lane whose
            // node folded to something else, or is another op's, sits out)
            let free = |id: &NodeId| !plan.owner.contains_key(id);
            let kinds: Vec<LaneKind> = (grp.iter().flatten().filter(|id| free(id)))
                .filter_map(|&id| LaneKind::of(&nodes[id as usize]))
                .collect();
            let Some(&kind) = kinds.iter().max_by_key(|k| {
                (
                    kinds.iter().filter(|x| x == k).count(),
                    Reverse(kinds.iter().position(|x| x == *k)),
                )
            }) else {
                continue;
            };
            let grp = grp.map(|l| {
                l.filter(|id| free(id) && LaneKind::of(&nodes[*id as usize]) == Some(kind))
            });
            let mut distinct: Vec<NodeId> = grp.iter().flatten().copied().collect();
            distinct.sort_unstable();
            distinct.dedup();
            if distinct.len() < 2 {
                continue;
            }
            let k = plan.ops.len();
            for (i, &id) in grp.iter().enumerate() {
                if let Some(id) = id {
                    plan.owner.entry(id).or_insert((k, i));
                }
            }
            plan.ops.push(LaneOp {
                kind,
                lanes: grp,
                args: Vec::new(),
            });
            chunk_of.push(c);
        }
        for k in 0..plan.ops.len() {
            let args = plan.operands(nodes, k);
            plan.ops[k].args = args;
        }
        (plan, chunk_of)
    }

    /// The operand vectors of lane op `k`, commutative operands swapped lane
    /// by lane where that lets a whole vector be used as it is.
    fn operands(&self, nodes: &[Op], k: usize) -> Vec<Src> {
        let op = &self.ops[k];
        let args = |id: Option<NodeId>| id.map(|id| nodes[id as usize].args().collect::<Vec<_>>());
        let per_lane: Vec<Option<Vec<NodeId>>> = op.lanes.iter().map(|&l| args(l)).collect();
        let column = |j: usize, swap: &[bool; WIDTH]| {
            let mut t = [None; WIDTH];
            for (i, a) in per_lane.iter().enumerate() {
                t[i] = a.as_ref().map(|a| a[if swap[i] { 1 - j } else { j }]);
            }
            t
        };
        let arity = if matches!(op.kind, LaneKind::Neg | LaneKind::Sqrt) {
            1
        } else {
            2
        };
        let no_swap = [false; WIDTH];
        let mut best: Vec<Src> = (0..arity)
            .map(|j| self.resolve(&column(j, &no_swap)))
            .collect();
        if op.kind.commutes() {
            // the op owning either operand of the first computed lane
            let first = per_lane
                .iter()
                .flatten()
                .next()
                .expect("a lane op has lanes");
            for cand in first.iter().filter_map(|a| self.owner.get(a).map(|o| o.0)) {
                let mut swap = [false; WIDTH];
                let ok = per_lane.iter().enumerate().all(|(i, a)| match a {
                    None => true,
                    Some(a) if self.owner.get(&a[0]) == Some(&(cand, i)) => true,
                    Some(a) if self.owner.get(&a[1]) == Some(&(cand, i)) => {
                        swap[i] = true;
                        true
                    }
                    Some(_) => false,
                });
                if ok {
                    let args: Vec<Src> = (0..2).map(|j| self.resolve(&column(j, &swap))).collect();
                    if cost(&args) < cost(&best) {
                        best = args;
                    }
                }
            }
        }
        best
    }

    /// One operand vector: a lane op's result, a splat, or a gather.
    fn resolve(&self, t: &[Option<NodeId>; WIDTH]) -> Src {
        let live: Vec<(usize, NodeId)> = t
            .iter()
            .enumerate()
            .filter_map(|(i, x)| x.map(|x| (i, x)))
            .collect();
        if live.iter().all(|&(_, x)| x == live[0].1) {
            return Src::Splat(live[0].1);
        }
        if let Some(&(k, _)) = self.owner.get(&live[0].1) {
            if live
                .iter()
                .all(|&(i, x)| self.owner.get(&x) == Some(&(k, i)))
            {
                return Src::Vector(k);
            }
        }
        Src::Gather(*t)
    }

    /// The statements in dependency order: each non-constant node not
    /// computed by a lane op, and each lane op; of those ready, the lowest
    /// `rank` first (a lane op: its lowest lane's).
    pub(crate) fn order(&self, nodes: &[Op], rank: &[NodeId]) -> Vec<Item> {
        self.try_order(nodes, Some(rank))
            .expect("LanePlan::new keeps only plans without cycles")
    }

    fn try_order(&self, nodes: &[Op], rank: Option<&[NodeId]>) -> Result<Vec<Item>, usize> {
        let rank_of = |id: NodeId| rank.map_or(id, |r| r[id as usize]);
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let n = nodes.len();
        let is_item =
            |id: usize| nodes[id].as_const().is_none() && !self.owner.contains_key(&(id as NodeId));
        // items: node ids 0..n, lane op k as n + k
        let item_of = |id: NodeId| match self.owner.get(&id) {
            Some(&(k, _)) => n + k,
            None => id as usize,
        };
        let mut deps: Vec<Vec<usize>> = vec![Vec::new(); n + self.ops.len()];
        for id in (0..n).filter(|&id| is_item(id)) {
            for a in nodes[id].args() {
                if nodes[a as usize].as_const().is_none() {
                    deps[id].push(item_of(a));
                }
            }
        }
        for (k, op) in self.ops.iter().enumerate() {
            for src in &op.args {
                match src {
                    Src::Vector(h) => deps[n + k].push(n + h),
                    Src::Splat(x) => deps[n + k].push(item_of(*x)),
                    Src::Gather(xs) => deps[n + k].extend(xs.iter().flatten().map(|&x| item_of(x))),
                }
            }
            deps[n + k].retain(|&d| d >= n || nodes[d].as_const().is_none());
        }
        let key = |item: usize| {
            if item < n {
                rank_of(item as NodeId)
            } else {
                self.ops[item - n]
                    .lanes
                    .iter()
                    .flatten()
                    .map(|&id| rank_of(id))
                    .min()
                    .unwrap_or(0)
            }
        };
        let mut users: Vec<Vec<usize>> = vec![Vec::new(); deps.len()];
        let mut pending = vec![0usize; deps.len()];
        let active = |item: usize| item >= n || is_item(item);
        for (item, d) in deps.iter_mut().enumerate() {
            d.sort_unstable();
            d.dedup();
            for &x in d.iter() {
                users[x].push(item);
            }
            pending[item] = d.len();
        }
        let mut ready: BinaryHeap<Reverse<(NodeId, usize)>> = (0..deps.len())
            .filter(|&i| active(i) && pending[i] == 0)
            .map(|i| Reverse((key(i), i)))
            .collect();
        let mut order = Vec::new();
        while let Some(Reverse((_, item))) = ready.pop() {
            order.push(if item < n {
                Item::Node(item as NodeId)
            } else {
                Item::Lanes(item - n)
            });
            for &u in &users[item] {
                pending[u] -= 1;
                if pending[u] == 0 {
                    ready.push(Reverse((key(u), u)));
                }
            }
        }
        let total = (0..deps.len()).filter(|&i| active(i)).count();
        if order.len() == total {
            return Ok(order);
        }
        // every item left waits on another one left: walk back to a cycle
        let left = |i: usize| active(i) && pending[i] > 0;
        let mut seen = vec![usize::MAX; deps.len()];
        let mut path = Vec::new();
        let mut at = (0..deps.len()).find(|&i| left(i)).expect("an item is left");
        while seen[at] == usize::MAX {
            seen[at] = path.len();
            path.push(at);
            at = *deps[at]
                .iter()
                .find(|&&d| left(d))
                .expect("it waits on one left");
        }
        let cycle = &path[seen[at]..];
        Err(cycle
            .iter()
            .filter(|&&i| i >= n)
            .map(|&i| i - n)
            .max()
            .expect("only lane ops can close a cycle"))
    }

    /// Nodes computed by lane ops.
    pub(crate) fn covered(&self) -> usize {
        self.owner.len()
    }

    /// Operand vectors gathered lane by lane.
    pub(crate) fn gathers(&self) -> usize {
        self.ops
            .iter()
            .flat_map(|o| &o.args)
            .filter(|a| matches!(a, Src::Gather(_)))
            .count()
    }
}

fn cost(args: &[Src]) -> usize {
    args.iter()
        .map(|a| match a {
            Src::Vector(_) => 0,
            Src::Splat(_) => 1,
            Src::Gather(_) => 3,
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use quadtail_model::{Model, TailKind};

    /// Two lane ops that each need the other's result in one lane: one is
    /// dropped, the other kept, and every node still gets a statement.
    #[test]
    fn a_cycle_drops_one_lane_op_not_all() {
        use super::{Item, LanePlan};
        use crate::graph::Op;
        let nodes = [
            Op::Input { arg: 0, index: 0 },
            Op::Input { arg: 0, index: 1 },
            Op::Add(0, 1), // n1
            Op::Mul(0, 1), // m1
            Op::Add(3, 0), // n2 needs m1
            Op::Mul(2, 1), // m2 needs n1
        ];
        let groups = [vec![Some(2), Some(4)], vec![Some(3), Some(5)]];
        let plan = LanePlan::new(&nodes, &groups);
        assert_eq!(plan.ops.len(), 1);
        let order = plan.order(&nodes, &[0, 1, 2, 3, 4, 5]);
        let mut stated: Vec<u32> = order
            .iter()
            .flat_map(|it| match *it {
                Item::Node(id) => vec![id],
                Item::Lanes(k) => plan.ops[k].lanes.iter().flatten().copied().collect(),
            })
            .collect();
        stated.sort_unstable();
        assert_eq!(stated, [0, 1, 2, 3, 4, 5]);
    }

    /// A lane whose node folded to another op (here a constant's sum where
    /// the others are products) sits out; the rest still run side by side.
    #[test]
    fn a_lane_of_another_op_sits_out() {
        use super::LanePlan;
        use crate::graph::Op;
        let nodes = [
            Op::Input { arg: 0, index: 0 },
            Op::Input { arg: 0, index: 1 },
            Op::constant(2.0),
            Op::Mul(0, 1), // 3
            Op::Mul(1, 1), // 4
            Op::Add(2, 0), // 5: the odd one out
            Op::Mul(0, 0), // 6
        ];
        let plan = LanePlan::new(&nodes, &[vec![Some(3), Some(4), Some(5), Some(6)]]);
        assert_eq!(plan.ops.len(), 1);
        assert_eq!(plan.ops[0].lanes, [Some(3), Some(4), None, Some(6)]);
        assert!(!plan.owner.contains_key(&5));
    }

    /// The legs' loads and mass run as lanes: most of each leg's operations
    /// (about 360 of the ID's per leg) are one op on four lanes, and the
    /// order of statements kept them (no cycle dropped them). Narrower
    /// regions (the mass matrix's column forces) fill at least two lanes.
    #[test]
    fn the_legs_run_as_four_lanes() {
        for kind in [TailKind::Pendulum, TailKind::R3, TailKind::Usrt] {
            let code = crate::trace_model(&Model::builtin(kind)).unwrap();
            for f in &code.functions {
                let r = &f.report;
                let full: Vec<&super::LaneOp> = (f.lanes.ops.iter())
                    .filter(|o| o.lanes.iter().all(Option::is_some))
                    .collect();
                eprintln!(
                    "{kind} {}: {} ops, {} lane ops for {} nodes ({} on four lanes), {} gathers",
                    f.name,
                    r.after.ops(),
                    r.lane_ops,
                    r.lane_nodes,
                    full.len(),
                    r.lane_gathers
                );
                assert!(
                    r.lane_nodes >= 2 * r.lane_ops && r.lane_nodes <= 4 * r.lane_ops,
                    "{kind} {}: lanes used",
                    f.name
                );
                assert!(
                    full.len() >= 25,
                    "{kind} {}: {} lane ops",
                    f.name,
                    full.len()
                );
                // the dynamics proper: the legs' four lanes, and fewer gathered
                // operands than lane ops (a gather costs about what a lane op
                // saves; the tail's regions gather more than the legs do)
                if ["inverse_dynamics", "mass_matrix", "bias"].contains(&f.name.as_str()) {
                    assert!(
                        full.len() >= 250,
                        "{kind} {}: {} four-lane ops",
                        f.name,
                        full.len()
                    );
                    assert!(
                        r.lane_gathers < r.lane_ops,
                        "{kind} {}: {} gathers for {} lane ops",
                        f.name,
                        r.lane_gathers,
                        r.lane_ops
                    );
                }
            }
        }
    }
}
