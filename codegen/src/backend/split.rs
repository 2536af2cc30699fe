//! Splitting a long function into parts: `f_1 … f_k` run its statements in
//! order; a value that a later part needs travels in one array `w`, whose
//! slots are reused once their value is dead. The outer function keeps the
//! signature and the doc; each part re-reads the inputs it uses.

use proc_macro2::{Literal, TokenStream};
use quote::quote;

use super::render::{allow_lints, ident, Emitter};
use crate::graph::{NodeId, Op};
use crate::passes::lanes::Src;
use crate::schedule::Step;

/// The nodes a step defines.
fn defs(e: &Emitter, step: Step) -> Vec<NodeId> {
    match step {
        Step::Let(id) => vec![id],
        Step::SinCos { sin, cos } => vec![sin, cos],
        Step::SinCos4(pairs) => pairs.iter().flatten().flat_map(|&(s, c)| [s, c]).collect(),
        Step::Lanes(k) => e.owned(k).collect(),
    }
}

/// The non-constant nodes a step reads (a lane op: its operands' lanes, so
/// that a vector from an earlier part can be rebuilt from them).
fn uses(e: &Emitter, step: Step) -> Vec<NodeId> {
    let op = |id: NodeId| e.f.nodes[id as usize];
    let fusion = e.fusion();
    let args: Vec<NodeId> = match step {
        Step::Let(id) => match fusion.and_then(|fu| fu.nodes.get(&id)) {
            Some(fma) => vec![fma.x, fma.y, fma.c],
            None => op(id).args().collect(),
        },
        Step::SinCos { sin, .. } => op(sin).args().collect(),
        Step::SinCos4(pairs) => pairs
            .iter()
            .flatten()
            .flat_map(|&(s, _)| op(s).args())
            .collect(),
        Step::Lanes(k) => {
            let plan = &e.f.lanes;
            let mut v = Vec::new();
            // a fused op reads its product's operands instead of the product
            let mut srcs: Vec<&Src> = plan.ops[k].args.iter().collect();
            if let Some(l) = fusion.and_then(|fu| fu.lane_ops.get(&k)) {
                srcs.remove(l.operand);
                srcs.extend(&plan.ops[l.prod].args);
            }
            for src in srcs {
                match src {
                    Src::Vector(h) => v.extend(plan.ops[*h].lanes.iter().flatten()),
                    Src::Splat(x) => v.push(*x),
                    Src::Gather(xs) => v.extend(xs.iter().flatten()),
                }
            }
            v
        }
    };
    args.into_iter()
        .filter(|&a| op(a).as_const().is_none())
        .collect()
}

/// Parts of one body that may be inlined into it: rustc's debug info
/// recursed through about 10 000 nested `let`s (the default parts hold 1 500).
const MAX_INLINED_PARTS: usize = 4;

/// The parts and the outer function, or `None` if it fits in one part.
pub(crate) fn split_tokens(
    e: &Emitter,
    math: &TokenStream,
    max: usize,
    imp: &proc_macro2::Ident,
    attrs: &TokenStream,
    many_parts_attrs: &TokenStream,
) -> Option<TokenStream> {
    let f = e.f;
    let is_input = |id: NodeId| matches!(f.nodes[id as usize], Op::Input { .. });
    // inputs are not statements of a part: each part binds the ones it reads
    let steps: Vec<Step> = (e.stated(&e.s.steps).into_iter())
        .filter(|&st| !matches!(st, Step::Let(id) if is_input(id)))
        .collect();
    if steps.len() <= max {
        return None;
    }
    let parts: Vec<&[Step]> = steps.chunks(max).collect();
    let last = parts.len() - 1;
    // a few parts inline into the body (values stay in registers across
    // them); many would nest as deep as the unsplit body, so they do not
    let part_attrs = if parts.len() > MAX_INLINED_PARTS {
        many_parts_attrs
    } else {
        attrs
    };

    let n = f.nodes.len();
    let mut def_part = vec![usize::MAX; n];
    let mut last_use = vec![0usize; n];
    let mut used_by: Vec<Vec<NodeId>> = vec![Vec::new(); parts.len()];
    for (p, part) in parts.iter().enumerate() {
        for &st in *part {
            for d in defs(e, st) {
                def_part[d as usize] = p;
            }
            used_by[p].extend(uses(e, st));
        }
    }
    used_by[last].extend(
        f.outputs
            .iter()
            .copied()
            .filter(|&o| f.nodes[o as usize].as_const().is_none()),
    );
    for (p, u) in used_by.iter_mut().enumerate() {
        u.sort_unstable();
        u.dedup();
        for &id in u.iter() {
            last_use[id as usize] = last_use[id as usize].max(p);
        }
    }

    // slots: a value defined in part p and read in a later part
    let mut slot = vec![usize::MAX; n];
    let mut free: Vec<usize> = Vec::new();
    let mut width = 0;
    let mut carried_out: Vec<Vec<NodeId>> = vec![Vec::new(); parts.len()];
    for (p, part) in parts.iter().enumerate() {
        // every read of part p comes first, so its last reads free slots now
        for &id in &used_by[p] {
            if !is_input(id) && def_part[id as usize] < p && last_use[id as usize] == p {
                free.push(slot[id as usize]);
            }
        }
        free.sort_unstable_by(|a, b| b.cmp(a)); // lowest slot first, deterministic
        for &st in *part {
            for d in defs(e, st) {
                if last_use[d as usize] > p {
                    slot[d as usize] = free.pop().unwrap_or_else(|| {
                        width += 1;
                        width - 1
                    });
                    carried_out[p].push(d);
                }
            }
        }
    }

    let width_lit = Literal::usize_unsuffixed(width.max(1));
    let allow = allow_lints(!e.f.lanes.ops.is_empty());
    let (ret_ty, ret) = e.output();
    let name = &f.name;
    let part_name = |p: usize| ident(&format!("{imp}_part{}", p + 1));
    let mut items = Vec::new();
    for (p, part) in parts.iter().enumerate() {
        let mut used_args = vec![false; f.inputs.len()];
        let mut reads = Vec::new();
        for &id in &used_by[p] {
            let var = e.name(id);
            if let Op::Input { arg, index } = f.nodes[id as usize] {
                used_args[arg as usize] = true;
                let pname = ident(&e.s.params[arg as usize]);
                let i = Literal::u32_unsuffixed(index);
                reads.push(quote!(let #var = #pname[#i];));
            } else if def_part[id as usize] < p {
                let k = Literal::usize_unsuffixed(slot[id as usize]);
                reads.push(quote!(let #var = w[#k];));
            }
        }
        let params = e.params(Some(&used_args));
        let use_math = e.use_math(part, math);
        let local: std::collections::HashSet<usize> = part
            .iter()
            .filter_map(|st| match st {
                Step::Lanes(k) => Some(*k),
                _ => None,
            })
            .collect();
        let stmts = part
            .iter()
            .map(|&st| e.step_in(st, &|k| local.contains(&k)));
        let writes = carried_out[p].iter().map(|&id| {
            let var = e.name(id);
            let k = Literal::usize_unsuffixed(slot[id as usize]);
            quote!(w[#k] = #var;)
        });
        let pn = part_name(p);
        let doc = format!(" Part {} of {} of [`{name}`].", p + 1, parts.len());
        items.push(if p == last {
            quote! {
                #[doc = #doc]
                #part_attrs
                #allow
                fn #pn(#(#params,)* w: &[f64; #width_lit]) -> #ret_ty {
                    #use_math
                    #(#reads)*
                    #(#stmts)*
                    #ret
                }
            }
        } else {
            quote! {
                #[doc = #doc]
                #part_attrs
                #allow
                fn #pn(#(#params,)* w: &mut [f64; #width_lit]) {
                    #use_math
                    #(#reads)*
                    #(#stmts)*
                    #(#writes)*
                }
            }
        });
    }

    let args = e.args();
    let calls = (0..last).map(|p| {
        let pn = part_name(p);
        quote!(#pn(#(#args,)* &mut w);)
    });
    let last_name = part_name(last);
    let outer_params = e.params(None);
    let doc = format!(" The body of [`{name}`], in {} parts.", parts.len());
    Some(quote! {
        #[doc = #doc]
        #attrs
        #allow
        fn #imp(#(#outer_params),*) -> #ret_ty {
            let mut w = [0.0_f64; #width_lit];
            #(#calls)*
            #last_name(#(#args,)* &w)
        }
        #(#items)*
    })
}
