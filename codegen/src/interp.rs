//! The interpreter: evaluates a function's retained graph on `f64` inputs,
//! with the same op semantics as constant folding and the `Real for f64`
//! reference, so traced code can be checked without compiling it.

use crate::error::CodegenError;
use crate::function::Function;
use crate::graph::Op;

impl Function {
    /// The outputs (row-major for matrices) for one value slice per input
    /// argument, in parameter order: the bits of the baseline body.
    pub fn eval(&self, inputs: &[&[f64]]) -> Result<Vec<f64>, CodegenError> {
        self.run(inputs, false)
    }

    /// As [`Function::eval`], with the multiply–adds fused as the body
    /// compiled for AVX2 and FMA fuses them: that body's bits.
    pub fn eval_fma(&self, inputs: &[&[f64]]) -> Result<Vec<f64>, CodegenError> {
        self.run(inputs, true)
    }

    fn run(&self, inputs: &[&[f64]], fma: bool) -> Result<Vec<f64>, CodegenError> {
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
        let mut vals: Vec<f64> = Vec::with_capacity(self.nodes.len());
        for (id, op) in self.nodes.iter().enumerate() {
            let fused = fma.then(|| self.fusion.nodes.get(&(id as u32))).flatten();
            let v = match (*op, fused) {
                (Op::Input { arg, index }, _) => inputs[arg as usize][index as usize],
                (_, Some(f)) => f.eval(|a| vals[a as usize]),
                (op, None) => op.eval(|a| vals[a as usize]),
            };
            vals.push(v);
        }
        Ok(self.outputs.iter().map(|&o| vals[o as usize]).collect())
    }
}
