//! The interpreter: evaluates a function's retained graph on `f64` inputs,
//! with the same op semantics as constant folding and the `Real for f64`
//! reference, so traced code can be checked without compiling it.

use crate::error::CodegenError;
use crate::function::Function;
use crate::graph::Op;

impl Function {
    /// The outputs (row-major for matrices) for one value slice per input
    /// argument, in parameter order.
    pub fn eval(&self, inputs: &[&[f64]]) -> Result<Vec<f64>, CodegenError> {
        if inputs.len() != self.inputs.len() {
            return Err(CodegenError::InputCount {
                function: self.name.clone(),
                expected: self.inputs.len(),
                got: inputs.len(),
            });
        }
        for (arg, values) in self.inputs.iter().zip(inputs) {
            if arg.elements.len() != values.len() {
                return Err(CodegenError::InputLength {
                    function: self.name.clone(),
                    arg: arg.name.clone(),
                    expected: arg.elements.len(),
                    got: values.len(),
                });
            }
        }
        let mut vals = Vec::with_capacity(self.nodes.len());
        for op in &self.nodes {
            let v = match *op {
                Op::Input { arg, index } => inputs[arg as usize][index as usize],
                op => op.eval(|a| vals[a as usize]),
            };
            vals.push(v);
        }
        Ok(self.outputs.iter().map(|&o| vals[o as usize]).collect())
    }
}
