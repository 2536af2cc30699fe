//! The symbolic scalar and the tracer scope that owns its graph.
//!
//! A `Sym` is a small `Copy` handle (node indices) into the graph of the
//! [`Tracer`] active on the current thread. Every arithmetic operation on
//! `Sym`s appends to that graph, simplified and hash-consed as it goes.
//! `Sym`s of one trace must not be mixed with another trace's; doing so, or
//! using a `Sym` after its tracer is dropped, panics.

use core::cell::RefCell;
use core::fmt;
use core::marker::PhantomData;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};
use std::sync::atomic::{AtomicU32, Ordering};

use crate::diff::Sweep;
use crate::error::CodegenError;
use crate::function::{Function, Shape};
use crate::graph::{Graph, NodeId, Op};

thread_local! {
    static ACTIVE: RefCell<Option<Graph>> = const { RefCell::new(None) };
}

/// The one output of a function.
#[derive(Clone, Debug)]
pub enum Output {
    /// Returned as `[f64; N]`.
    Vector(Vec<Sym>),
    /// Returned as `[[f64; cols]; rows]`; `data` is row-major.
    Matrix {
        rows: usize,
        cols: usize,
        data: Vec<Sym>,
    },
}

/// What to extract from a trace.
#[derive(Clone, Debug)]
pub struct FnSpec {
    /// The Rust name of the function.
    pub name: String,
    /// Doc comment; may span lines.
    pub doc: String,
    /// Names of declared inputs ([`crate::Tracer::input`]), in parameter order.
    pub inputs: Vec<String>,
    pub output: Output,
}

impl FnSpec {
    pub fn new(name: impl Into<String>, inputs: &[&str], output: Output) -> FnSpec {
        FnSpec {
            name: name.into(),
            doc: String::new(),
            inputs: inputs.iter().map(|s| (*s).to_owned()).collect(),
            output,
        }
    }

    pub fn doc(mut self, doc: impl Into<String>) -> FnSpec {
        self.doc = doc.into();
        self
    }
}

/// Trace ids, unique per process, so a stale `Sym` is caught.
static NEXT_TRACE: AtomicU32 = AtomicU32::new(0);

/// Runs `f` on the active graph, after checking that `syms` belong to it.
fn with_graph<R>(syms: &[Sym], f: impl FnOnce(&mut Graph) -> R) -> R {
    ACTIVE.with(|cell| {
        let mut slot = cell.borrow_mut();
        let g = slot
            .as_mut()
            .expect("Sym used with no active Tracer on this thread");
        for s in syms {
            assert_eq!(
                s.trace, g.trace,
                "Sym from another trace (Syms of different Tracers must not be mixed)"
            );
        }
        f(g)
    })
}

/// A symbolic `f64`: a handle to a node of the active trace's graph.
///
/// `==` is node identity: equal means "the same expression after
/// simplification"; unequal proves nothing about the values.
#[derive(Clone, Copy)]
pub struct Sym {
    /// Node in the simplified graph.
    id: NodeId,
    /// Node in the raw record (for the "before" report).
    raw: NodeId,
    trace: u32,
}

impl Sym {
    /// The value if this `Sym` simplified to a constant.
    pub fn as_const(self) -> Option<f64> {
        with_graph(&[self], |g| g.as_const(self.id))
    }

    fn constant(v: f64) -> Sym {
        with_graph(&[], |g| Sym {
            raw: g.record_raw(Op::constant(v)),
            id: {
                g.begin_call();
                let id = g.constant(v);
                g.log(id)
            },
            trace: g.trace,
        })
    }

    fn unary(self, op: fn(NodeId) -> Op) -> Sym {
        with_graph(&[self], |g| {
            g.begin_call();
            let id = g.make(op(self.id));
            Sym {
                raw: g.record_call(op(self.raw), id),
                id,
                trace: g.trace,
            }
        })
    }

    fn binary(self, other: Sym, op: fn(NodeId, NodeId) -> Op) -> Sym {
        with_graph(&[self, other], |g| {
            g.begin_call();
            let id = g.make(op(self.id, other.id));
            Sym {
                raw: g.record_call(op(self.raw, other.raw), id),
                id,
                trace: g.trace,
            }
        })
    }
}

impl PartialEq for Sym {
    fn eq(&self, other: &Sym) -> bool {
        self.id == other.id && self.trace == other.trace
    }
}

impl fmt::Debug for Sym {
    // No graph access: Debug may run after the tracer is gone.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Sym(#{})", self.id)
    }
}

macro_rules! binary_ops {
    ($($Trait:ident $method:ident $Assign:ident $assign:ident $Op:ident;)*) => {$(
        impl $Trait for Sym {
            type Output = Sym;
            fn $method(self, rhs: Sym) -> Sym {
                self.binary(rhs, Op::$Op)
            }
        }
        impl $Assign for Sym {
            fn $assign(&mut self, rhs: Sym) {
                *self = self.binary(rhs, Op::$Op);
            }
        }
    )*};
}

binary_ops! {
    Add add AddAssign add_assign Add;
    Sub sub SubAssign sub_assign Sub;
    Mul mul MulAssign mul_assign Mul;
    Div div DivAssign div_assign Div;
}

impl Neg for Sym {
    type Output = Sym;
    fn neg(self) -> Sym {
        self.unary(Op::Neg)
    }
}

impl num_traits::Zero for Sym {
    fn zero() -> Sym {
        Sym::constant(0.0)
    }
    /// True only for the constant 0 (nalgebra relies on this for `T::zero()`).
    fn is_zero(&self) -> bool {
        self.as_const() == Some(0.0)
    }
}

impl num_traits::One for Sym {
    fn one() -> Sym {
        Sym::constant(1.0)
    }
    fn is_one(&self) -> bool {
        self.as_const() == Some(1.0)
    }
}

impl quadtail_model::Real for Sym {
    fn c(x: f64) -> Sym {
        Sym::constant(x)
    }
    /// The input declared for this field by [`Tracer::parameters`], if any;
    /// else its value, a constant.
    fn param(x: &f64) -> Sym {
        let addr = core::ptr::from_ref(x) as usize;
        let input = with_graph(&[], |g| {
            g.params.get_mut(&addr).map(|(ids, read)| {
                *read = true;
                *ids
            })
        });
        match input {
            Some((id, raw)) => with_graph(&[], |g| Sym {
                id,
                raw,
                trace: g.trace,
            }),
            None => Sym::constant(*x),
        }
    }
    fn sin(self) -> Sym {
        self.unary(Op::Sin)
    }
    fn cos(self) -> Sym {
        self.unary(Op::Cos)
    }
    fn sqrt(self) -> Sym {
        self.unary(Op::Sqrt)
    }
    fn atan2(self, x: Sym) -> Sym {
        self.binary(x, Op::Atan2)
    }
    fn acos(self) -> Sym {
        self.unary(Op::Acos)
    }
    fn asin(self) -> Sym {
        self.unary(Op::Asin)
    }
    fn x_over_sin(self, sin: Sym) -> Sym {
        self.binary(sin, Op::XOverSin)
    }
    fn div_or_zero(self, den: Sym) -> Sym {
        self.binary(den, Op::DivOrZero)
    }
    fn named(self, name: &str) -> Sym {
        with_graph(&[self], |g| g.name(self.id, name));
        self
    }
    /// Each lane's op calls are noted, so that the k-th calls of the lanes
    /// can be emitted as one SIMD operation (a nested region is traced flat).
    fn lanes<T, const N: usize>(mut f: impl FnMut(usize) -> T) -> [T; N] {
        let mut out: [Option<T>; N] = core::array::from_fn(|_| None);
        Self::lanes_for(N, |i| out[i] = Some(f(i)));
        out.map(|x| x.expect("every lane ran"))
    }
    fn lanes_for(n: usize, mut f: impl FnMut(usize)) {
        let region = with_graph(&[], |g| g.begin_lanes(n));
        for i in 0..n {
            if region {
                with_graph(&[], |g| g.set_lane(i));
            }
            f(i);
        }
        if region {
            with_graph(&[], |g| g.end_lanes());
        }
    }
}

/// A tracing scope: owns the graph that `Sym`s on this thread record into.
///
/// One tracer may be active per thread at a time; dropping it ends the trace
/// (the extracted [`Function`]s live on). Not `Send`: the graph is
/// thread-local.
pub struct Tracer {
    trace: u32,
    _not_send: PhantomData<*const ()>,
}

impl Tracer {
    /// Starts a trace on this thread.
    ///
    /// # Panics
    /// If another tracer is active on this thread.
    pub fn new() -> Tracer {
        let trace = NEXT_TRACE.fetch_add(1, Ordering::Relaxed);
        ACTIVE.with(|cell| {
            let mut slot = cell.borrow_mut();
            assert!(slot.is_none(), "a Tracer is already active on this thread");
            *slot = Some(Graph::new(trace));
        });
        Tracer {
            trace,
            _not_send: PhantomData,
        }
    }

    /// Declares the input argument `name`, one `Sym` per element; the
    /// element names become the variable names in emitted code.
    ///
    /// # Panics
    /// If an input of this name was already declared.
    pub fn input<S: AsRef<str>>(&mut self, name: &str, elements: &[S]) -> Vec<Sym> {
        with_graph(&[], |g| {
            assert!(
                g.inputs.iter().all(|(n, _)| n != name),
                "input `{name}` declared twice"
            );
            let arg = u32::try_from(g.inputs.len()).expect("too many inputs");
            let names: Vec<String> = elements.iter().map(|e| e.as_ref().to_owned()).collect();
            let syms = (0..names.len())
                .map(|i| {
                    let op = Op::Input {
                        arg,
                        index: u32::try_from(i).expect("input too long"),
                    };
                    let id = g.intern(op);
                    g.name(id, &names[i]);
                    let raw = g.record_raw(op);
                    g.raw_of.insert(id, raw);
                    Sym {
                        id,
                        raw,
                        trace: g.trace,
                    }
                })
                .collect();
            g.inputs.push((name.to_owned(), names));
            syms
        })
    }

    /// Declares the input argument `name` whose elements are model
    /// parameters: `(element name, the field's address)`. While this
    /// tracer is active, the model's `Real::param(&field)` of a field at one
    /// of these addresses reads its input element (any other field stays a
    /// constant). The fields must stay where they are until the trace ends.
    ///
    /// # Panics
    /// As [`Tracer::input`]; or if an address is given twice.
    pub fn parameters(&mut self, name: &str, fields: &[(String, *const f64)]) -> Vec<Sym> {
        let names: Vec<&str> = fields.iter().map(|(n, _)| n.as_str()).collect();
        let syms = self.input(name, &names);
        with_graph(&[], |g| {
            for (s, (n, addr)) in syms.iter().zip(fields) {
                let old = g.params.insert(*addr as usize, ((s.id, s.raw), false));
                assert!(old.is_none(), "parameter `{n}` given twice");
            }
        });
        syms
    }

    /// The parameters ([`Tracer::parameters`]) the model has not read so
    /// far, by element name: a field the model copies before `Real::param`
    /// would silently be a constant, so a complete trace has none.
    pub fn unread_parameters(&self) -> Vec<String> {
        with_graph(&[], |g| {
            let mut unread: Vec<(NodeId, String)> = (g.params.values())
                .filter(|(_, read)| !read)
                .map(|((id, _), _)| (*id, g.names[*id as usize].clone().unwrap_or_default()))
                .collect();
            unread.sort();
            unread.into_iter().map(|(_, n)| n).collect()
        })
    }

    /// `∂outputs/∂wrt`, row-major (`outputs.len()` × `wrt.len()`), as new
    /// nodes of this trace ([`Sweep`]). A `wrt` element that is not an input
    /// is held fixed (its own arguments carry no derivative through it).
    /// With [`Sweep::Smaller`] both sweeps are built and the Jacobian whose
    /// code needs fewer nodes is returned (the other's nodes are dead code).
    ///
    /// # Panics
    /// If a `Sym` is from another trace.
    pub fn jacobian(&self, outputs: &[Sym], wrt: &[Sym], sweep: Sweep) -> Vec<Sym> {
        let all: Vec<Sym> = outputs.iter().chain(wrt).copied().collect();
        with_graph(&all, |g| {
            let outs: Vec<NodeId> = outputs.iter().map(|s| s.id).collect();
            let ins: Vec<NodeId> = wrt.iter().map(|s| s.id).collect();
            let jac = match sweep {
                Sweep::Smaller => {
                    let f = g.jacobian(&outs, &ins, Sweep::Forward);
                    let r = g.jacobian(&outs, &ins, Sweep::Reverse);
                    let size = |j: &[NodeId]| {
                        crate::graph::live_set(&g.nodes, j.iter().copied())
                            .iter()
                            .filter(|l| **l)
                            .count()
                    };
                    if size(&r) < size(&f) {
                        r
                    } else {
                        f
                    }
                }
                s => g.jacobian(&outs, &ins, s),
            };
            jac.into_iter()
                .map(|id| Sym {
                    raw: g.raw_node(id),
                    id,
                    trace: g.trace,
                })
                .collect()
        })
    }

    /// The number of distinct nodes `syms` need (inputs and constants
    /// included): what extracting them as one function would keep.
    pub fn cone_size(&self, syms: &[Sym]) -> usize {
        with_graph(syms, |g| {
            crate::graph::live_set(&g.nodes, syms.iter().map(|s| s.id))
                .iter()
                .filter(|l| **l)
                .count()
        })
    }

    /// [`Tracer::input`] with elements named `{name}_0`, `{name}_1`, ….
    pub fn input_indexed(&mut self, name: &str, len: usize) -> Vec<Sym> {
        let names: Vec<String> = (0..len).map(|i| format!("{name}_{i}")).collect();
        self.input(name, &names)
    }

    /// Extracts one function: the nodes its outputs need (dead code gone),
    /// renumbered into a self-contained [`Function`].
    pub fn function(&self, spec: FnSpec) -> Result<Function, CodegenError> {
        let FnSpec {
            name,
            doc,
            inputs,
            output,
        } = spec;
        let (shape, syms) = match output {
            Output::Vector(v) => (Shape::Vector(v.len()), v),
            Output::Matrix { rows, cols, data } => {
                if data.len() != rows * cols {
                    return Err(CodegenError::MatrixShape {
                        function: name,
                        rows,
                        cols,
                        len: data.len(),
                    });
                }
                (Shape::Matrix { rows, cols }, data)
            }
        };
        if syms.iter().any(|s| s.trace != self.trace) {
            return Err(CodegenError::ForeignSym { function: name });
        }
        let outputs: Vec<(NodeId, NodeId)> = syms.iter().map(|s| (s.id, s.raw)).collect();
        with_graph(&[], |g| {
            Function::extract(g, name, doc, &inputs, shape, &outputs)
        })
    }

    /// Nodes in the simplified graph so far (inputs and constants included).
    pub fn node_count(&self) -> usize {
        with_graph(&[], |g| g.nodes.len())
    }

    /// Op calls recorded so far, as a naive tracer would have made nodes.
    pub fn op_calls(&self) -> usize {
        with_graph(&[], |g| g.raw.len())
    }
}

impl Default for Tracer {
    fn default() -> Tracer {
        Tracer::new()
    }
}

impl Drop for Tracer {
    fn drop(&mut self) {
        ACTIVE.with(|cell| {
            let mut slot = cell.borrow_mut();
            if slot.as_ref().is_some_and(|g| g.trace == self.trace) {
                *slot = None;
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_traits::{One, Zero};
    use quadtail_model::Real;

    #[test]
    fn equal_expressions_are_equal_syms() {
        let mut t = Tracer::new();
        let x = t.input("x", &["a", "b"]);
        assert_eq!(x[0] + x[1], x[1] + x[0]);
        assert_ne!(x[0], x[1]);
        assert_eq!(Sym::zero(), Sym::c(0.0));
        assert!(Sym::zero().is_zero() && !x[0].is_zero() && Sym::one().is_one());
        assert_eq!(t.trace, x[0].trace);
    }

    #[test]
    #[should_panic(expected = "no active Tracer")]
    fn a_sym_outlives_its_tracer_only_as_a_handle() {
        let x = {
            let mut t = Tracer::new();
            t.input("x", &["a"])[0]
        };
        let _ = x.sin();
    }

    #[test]
    #[should_panic(expected = "another trace")]
    fn syms_of_two_traces_do_not_mix() {
        let x = {
            let mut t = Tracer::new();
            t.input("x", &["a"])[0]
        };
        let mut t = Tracer::new();
        let y = t.input("y", &["b"])[0];
        let _ = x + y;
    }

    #[test]
    fn named_does_not_create_a_node_and_the_first_name_wins() {
        let mut t = Tracer::new();
        let x = t.input("x", &["a"])[0];
        let s = x.sin();
        let n = t.node_count();
        let s2 = s.named("first").named("second");
        assert_eq!(s2, s);
        assert_eq!(t.node_count(), n);
        with_graph(&[], |g| {
            assert_eq!(g.names[s.id as usize].as_deref(), Some("first"))
        });
        assert_eq!(s.raw + 1, t.op_calls() as u32);
    }

    #[test]
    fn a_parameter_is_read_by_its_address_and_a_copy_is_a_constant() {
        let (a, b) = (2.0_f64, 3.0_f64);
        let mut t = Tracer::new();
        let p = t.parameters("p", &[("a".into(), &a), ("b".into(), &b)]);
        assert_eq!(t.unread_parameters(), ["a", "b"]);
        assert_eq!(Sym::param(&a), p[0]);
        let copy = b;
        assert_eq!(Sym::param(&copy).as_const(), Some(3.0));
        assert_eq!(t.unread_parameters(), ["b"]);
        assert_eq!(Sym::param(&b), p[1]);
        assert!(t.unread_parameters().is_empty());
    }
}
