//! Rendering one body: each scheduled statement as tokens, the way the
//! body's [`Backend`] writes lanes and multiply–adds.

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;

use super::Backend;
use crate::function::{Function, Shape};
use crate::graph::{NodeId, Op};
use crate::passes::fuse::{FmaKind, Fusion};
use crate::passes::lanes::{LaneKind, Src, WIDTH};
use crate::schedule::{Schedule, Step};

/// Lints that straight-line generated code trips by its nature.
/// `lanes`: lane ops name every lane they own, read or not.
pub(crate) fn allow_lints(lanes: bool) -> TokenStream {
    let unused = lanes.then(|| quote!(unused_variables,));
    quote! {
        #[allow(
            non_snake_case,
            #unused
            clippy::approx_constant,
            clippy::excessive_precision,
            clippy::many_single_char_names,
            clippy::similar_names,
            clippy::too_many_lines,
            clippy::unreadable_literal
        )]
    }
}

fn calls_math(op: &Op) -> bool {
    !matches!(
        op,
        Op::Input { .. }
            | Op::Const(_)
            | Op::Add(..)
            | Op::Sub(..)
            | Op::Mul(..)
            | Op::Div(..)
            | Op::Neg(_)
    )
}

pub(crate) fn ident(name: &str) -> Ident {
    Ident::new(name, Span::call_site())
}

/// A constant that reads back to the same bits: shortest round-trip digits.
fn literal(v: f64) -> TokenStream {
    if v.is_nan() {
        return quote!(f64::NAN);
    }
    if v.is_infinite() {
        return if v > 0.0 {
            quote!(f64::INFINITY)
        } else {
            quote!(f64::NEG_INFINITY)
        };
    }
    let lit: Literal = format!("{:?}_f64", v.abs())
        .parse()
        .expect("f64 Debug output is a float literal");
    if v.is_sign_negative() {
        quote!(-#lit)
    } else {
        quote!(#lit)
    }
}

pub(crate) struct Emitter<'a> {
    pub(crate) f: &'a Function,
    pub(crate) s: &'a Schedule,
    pub(crate) backend: &'a dyn Backend,
    /// A kernel-only body ([`super::Target::kernel_only`]).
    pub(crate) kernel: bool,
}

impl Emitter<'_> {
    /// The function's doc comment, one `#[doc]` per line.
    pub(crate) fn docs(&self) -> TokenStream {
        let docs = self.f.doc.lines().map(|l| {
            let l = if l.is_empty() {
                String::new()
            } else {
                format!(" {l}")
            };
            quote!(#[doc = #l])
        });
        quote!(#(#docs)*)
    }

    /// `q: &[f64; N]` for each input; with `used`, one not used is `_q`.
    pub(crate) fn params(&self, used: Option<&[bool]>) -> Vec<TokenStream> {
        let f = self.f;
        f.inputs
            .iter()
            .zip(&self.s.params)
            .enumerate()
            .map(|(i, (arg, p))| {
                let p = match used {
                    Some(u) if !u[i] && !p.starts_with('_') => ident(&format!("_{p}")),
                    _ => ident(p),
                };
                let n = Literal::usize_unsuffixed(arg.elements.len());
                quote!(#p: &[f64; #n])
            })
            .collect()
    }

    /// The parameters as call arguments.
    pub(crate) fn args(&self) -> Vec<TokenStream> {
        self.s
            .params
            .iter()
            .map(|p| {
                let p = ident(p);
                quote!(#p)
            })
            .collect()
    }

    /// The multiply–adds this body fuses, if its backend fuses.
    pub(crate) fn fusion(&self) -> Option<&Fusion> {
        self.backend.fuses().then_some(&self.f.fusion)
    }

    /// `steps` without the products that a fused multiply–add computes.
    pub(crate) fn stated(&self, steps: &[Step]) -> Vec<Step> {
        let Some(fu) = self.fusion() else {
            return steps.to_vec();
        };
        (steps.iter().copied())
            .filter(|st| match st {
                Step::Let(id) => !fu.absorbed.contains(id),
                Step::Lanes(k) => !fu.absorbed_ops.contains(k),
                _ => true,
            })
            .collect()
    }

    /// `use <math> as m;` if any of `steps` calls math.
    pub(crate) fn use_math(&self, steps: &[Step], math: &TokenStream) -> Option<TokenStream> {
        steps
            .iter()
            .any(|st| match st {
                Step::SinCos { .. } | Step::SinCos4(_) => true,
                Step::Lanes(k) => {
                    self.backend.lanes().is_some()
                        || self
                            .owned(*k)
                            .any(|id| calls_math(&self.f.nodes[id as usize]))
                }
                Step::Let(id) => {
                    calls_math(&self.f.nodes[*id as usize])
                        || self.fusion().is_some_and(|fu| fu.nodes.contains_key(id))
                }
            })
            .then(|| quote!(use #math as m;))
    }

    pub(crate) fn name(&self, id: NodeId) -> Ident {
        ident(
            self.s.names[id as usize]
                .as_deref()
                .expect("non-constant nodes are named"),
        )
    }

    /// A node used as an operand: its variable, or its literal.
    pub(crate) fn operand(&self, id: NodeId) -> TokenStream {
        match self.f.nodes[id as usize].as_const() {
            Some(v) => literal(v),
            None => {
                let n = self.name(id);
                quote!(#n)
            }
        }
    }

    pub(crate) fn step(&self, step: Step) -> TokenStream {
        self.step_in(step, &|_| true)
    }

    /// A statement; `local(k)`: lane op k's vector is a variable in scope
    /// (else it is rebuilt from its lanes' scalars).
    pub(crate) fn step_in(&self, step: Step, local: &dyn Fn(usize) -> bool) -> TokenStream {
        match step {
            Step::Lanes(k) => self.lane_step(k, local),
            Step::Let(id) => {
                let name = self.name(id);
                let expr = match self.fusion().and_then(|fu| fu.nodes.get(&id)) {
                    Some(fma) => {
                        let f = ident(fma_name(fma.kind, false));
                        let (x, y, c) = (
                            self.operand(fma.x),
                            self.operand(fma.y),
                            self.operand(fma.c),
                        );
                        let l = self.lanes_module();
                        quote!(#l::#f(#x, #y, #c))
                    }
                    None => self.expr(self.f.nodes[id as usize]),
                };
                quote!(let #name = #expr;)
            }
            Step::SinCos { sin, cos } => {
                let Op::Sin(arg) = self.f.nodes[sin as usize] else {
                    unreachable!("a pair starts from a sine")
                };
                let (s, c, x) = (self.name(sin), self.name(cos), self.operand(arg));
                // an angle computed in the body is not checked beforehand
                if self.kernel && matches!(self.f.nodes[arg as usize], Op::Input { .. }) {
                    quote!(let (#s, #c) = m::sin_cos_kernel(#x);)
                } else {
                    quote!(let (#s, #c) = m::sin_cos(#x);)
                }
            }
            Step::SinCos4(pairs) if self.backend.lanes().is_none() => {
                let one =
                    |&(sin, cos): &(NodeId, NodeId)| self.step_in(Step::SinCos { sin, cos }, local);
                let pairs = pairs.iter().flatten().map(one);
                quote!(#(#pairs)*)
            }
            Step::SinCos4(pairs) => {
                let l = self.lanes_module();
                let name = |p: Option<(NodeId, NodeId)>, cos: bool| match p {
                    Some((s, c)) => {
                        let n = self.name(if cos { c } else { s });
                        quote!(#n)
                    }
                    None => quote!(_),
                };
                let (s, c) = (pairs.map(|p| name(p, false)), pairs.map(|p| name(p, true)));
                // an empty lane repeats the first angle (a 0 would leave the kernels)
                let first = pairs[0].expect("a batch starts with a pair");
                let x = pairs.map(|p| {
                    let Op::Sin(arg) = self.f.nodes[p.unwrap_or(first).0 as usize] else {
                        unreachable!("a pair starts from a sine")
                    };
                    self.operand(arg)
                });
                // batches hold inputs' angles only (schedule)
                let f = ident(if self.kernel {
                    "sin_cos_kernel"
                } else {
                    "sin_cos"
                });
                quote!(let ([#(#s),*], [#(#c),*]) = #l::#f([#(#x),*]);)
            }
        }
    }

    /// The backend's lanes interface, `m::f4`, `m::x4`, ….
    fn lanes_module(&self) -> TokenStream {
        let l = ident(self.backend.lanes().expect("a backend with lanes"));
        quote!(m::#l)
    }

    /// The nodes lane op `k` computes and names (a node in two of its lanes
    /// is named once).
    pub(crate) fn owned(&self, k: usize) -> impl Iterator<Item = NodeId> + '_ {
        let plan = &self.f.lanes;
        (plan.ops[k].lanes.iter().enumerate())
            .filter_map(move |(i, l)| l.filter(|id| plan.owner.get(id) == Some(&(k, i))))
    }

    /// Lane op `k` lane by lane: a `let` per node it owns, each its node's
    /// own op (the same IEEE op as on four lanes, so the same bits).
    fn lane_step_scalar(&self, k: usize) -> TokenStream {
        let lets = self.owned(k).map(|id| {
            let (name, expr) = (self.name(id), self.expr(self.f.nodes[id as usize]));
            quote!(let #name = #expr;)
        });
        quote!(#(#lets)*)
    }

    /// `let lanes_k = m::f4::mul(a, b); let [a, b, c, d] = m::f4::lanes(lanes_k);`,
    /// `_` for a lane this op does not own.
    fn lane_step(&self, k: usize, local: &dyn Fn(usize) -> bool) -> TokenStream {
        if self.backend.lanes().is_none() {
            return self.lane_step_scalar(k);
        }
        let plan = &self.f.lanes;
        let op = &plan.ops[k];
        let v = ident(&self.s.lane_names[k]);
        let l = self.lanes_module();
        let gather = |xs: &[Option<NodeId>; WIDTH]| {
            let xs = xs
                .iter()
                .map(|x| x.map_or_else(|| literal(0.0), |x| self.operand(x)));
            quote!(#l::new([#(#xs),*]))
        };
        let src = |a: &Src| match a {
            Src::Vector(h) if local(*h) => {
                let h = ident(&self.s.lane_names[*h]);
                quote!(#h)
            }
            Src::Vector(h) => gather(&plan.ops[*h].lanes),
            Src::Splat(x) => {
                let x = self.operand(*x);
                quote!(#l::splat(#x))
            }
            Src::Gather(xs) => gather(xs),
        };
        let f = ident(match op.kind {
            LaneKind::Add => "add",
            LaneKind::Sub => "sub",
            LaneKind::Mul => "mul",
            LaneKind::Div => "div",
            LaneKind::Neg => "neg",
            LaneKind::Sqrt => "sqrt",
            LaneKind::Atan2 => "atan2",
            LaneKind::XOverSin => "x_over_sin",
        });
        let fused = self.fusion().and_then(|fu| fu.lane_ops.get(&k));
        let (f, args): (Ident, Vec<TokenStream>) = match fused {
            // the product's operands and this op's other one
            Some(l) => {
                let prod = plan.ops[l.prod].args.iter().map(src);
                let other = src(&op.args[1 - l.operand]);
                let args = prod.chain(std::iter::once(other)).collect();
                (ident(fma_name(l.kind, true)), args)
            }
            None => (f, op.args.iter().map(src).collect()),
        };
        // atan2 leaves its fast path for a bad argument: the lanes in use
        let live = (op.kind == LaneKind::Atan2).then(|| {
            let mask = (op.lanes.iter().enumerate())
                .filter(|(_, l)| l.is_some())
                .fold(0i32, |m, (i, _)| m | 1 << i);
            let mask = Literal::i32_unsuffixed(mask);
            quote!(::<#mask>)
        });
        let pats = op.lanes.iter().enumerate().map(|(i, l)| match l {
            Some(id) if plan.owner.get(id) == Some(&(k, i)) => {
                let n = self.name(*id);
                quote!(#n)
            }
            _ => quote!(_),
        });
        let call = quote!(#l::#f #live(#(#args),*));
        quote! {
            let #v = #call;
            let [#(#pats),*] = #l::lanes(#v);
        }
    }

    pub(crate) fn expr(&self, op: Op) -> TokenStream {
        let o = |id| self.operand(id);
        match op {
            Op::Input { arg, index } => {
                let p = ident(&self.s.params[arg as usize]);
                let i = Literal::u32_unsuffixed(index);
                quote!(#p[#i])
            }
            Op::Const(_) => unreachable!("constants are inlined"),
            Op::Add(a, b) => binary(o(a), quote!(+), o(b)),
            Op::Sub(a, b) => binary(o(a), quote!(-), o(b)),
            Op::Mul(a, b) => binary(o(a), quote!(*), o(b)),
            Op::Div(a, b) => binary(o(a), quote!(/), o(b)),
            Op::Neg(a) => {
                let a = o(a);
                quote!(-#a)
            }
            Op::Sqrt(a) => call("sqrt", &[o(a)]),
            Op::Sin(a) => call("sin", &[o(a)]),
            Op::Cos(a) => call("cos", &[o(a)]),
            Op::Acos(a) => call("acos", &[o(a)]),
            Op::Asin(a) => call("asin", &[o(a)]),
            Op::Atan2(y, x) => call("atan2", &[o(y), o(x)]),
            Op::XOverSin(a, s) => call("x_over_sin", &[o(a), o(s)]),
            Op::DivOrZero(a, b) => call("div_or_zero", &[o(a), o(b)]),
            Op::XOverSinDx(a, s) => call("x_over_sin_dx", &[o(a), o(s)]),
            Op::XOverSinDs(a, s) => call("x_over_sin_ds", &[o(a), o(s)]),
        }
    }

    /// The return type and the returned array expression.
    pub(crate) fn output(&self) -> (TokenStream, TokenStream) {
        let elems: Vec<TokenStream> = self.f.outputs.iter().map(|&o| self.operand(o)).collect();
        match self.f.shape {
            Shape::Vector(n) => {
                let n = Literal::usize_unsuffixed(n);
                (quote!([f64; #n]), quote!([#(#elems),*]))
            }
            Shape::Matrix { rows, cols } => {
                let rows_ts = (0..rows).map(|r| {
                    let row = &elems[r * cols..(r + 1) * cols];
                    quote!([#(#row),*])
                });
                let (r, c) = (
                    Literal::usize_unsuffixed(rows),
                    Literal::usize_unsuffixed(cols),
                );
                (quote!([[f64; #c]; #r]), quote!([#(#rows_ts),*]))
            }
        }
    }
}

/// The math function of a fused multiply–add, scalar or on lanes.
fn fma_name(kind: FmaKind, lanes: bool) -> &'static str {
    match (kind, lanes) {
        (FmaKind::Add, false) => "mul_add",
        (FmaKind::Sub, false) => "mul_sub",
        (FmaKind::NegAdd, false) => "neg_mul_add",
        (FmaKind::Add, true) => "fmadd",
        (FmaKind::Sub, true) => "fmsub",
        (FmaKind::NegAdd, true) => "fnmadd",
    }
}

/// Operands are variables or literals, so no parentheses are ever needed.
fn binary(a: TokenStream, op: TokenStream, b: TokenStream) -> TokenStream {
    quote!(#a #op #b)
}

fn call(f: &str, args: &[TokenStream]) -> TokenStream {
    let f = ident(f);
    quote!(m::#f(#(#args),*))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literals_round_trip() {
        for v in [
            0.1,
            -0.5,
            1.0,
            1e-300,
            6.02214076e23,
            -0.0,
            core::f64::consts::PI,
        ] {
            let s = literal(v).to_string().replace(' ', "");
            let back: f64 = s.trim_end_matches("_f64").parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{s}");
        }
        assert_eq!(literal(0.1).to_string(), "0.1_f64");
    }
}
