//! Errors of extraction and emission.

/// What can go wrong turning a trace into code.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CodegenError {
    #[error("function `{0}`: not a valid Rust identifier")]
    BadFunctionName(String),
    #[error("function `{function}`: no input `{input}` was declared")]
    UnknownInput { function: String, input: String },
    #[error("function `{function}`: input `{input}` listed twice")]
    DuplicateInput { function: String, input: String },
    #[error("function `{function}`: output needs input `{input}`, which is not an argument")]
    MissingInput { function: String, input: String },
    #[error("function `{function}`: output has a Sym from another trace")]
    ForeignSym { function: String },
    #[error("function `{function}`: {rows}x{cols} matrix given {len} elements")]
    MatrixShape {
        function: String,
        rows: usize,
        cols: usize,
        len: usize,
    },
    #[error("function `{function}`: argument {arg} has {expected} elements, got {got}")]
    InputLength {
        function: String,
        arg: String,
        expected: usize,
        got: usize,
    },
    #[error("function `{function}`: {expected} input arguments, got {got}")]
    InputCount {
        function: String,
        expected: usize,
        got: usize,
    },
    #[error("math path `{0}` is not a Rust path")]
    BadMathPath(String),
    #[error("emitted code does not parse: {0}")]
    Unparsable(String),
    #[error("function `{function}`: a constant is {value} (the model's magnitudes overflow f64)")]
    NonFiniteConstant { function: String, value: String },
    #[error("parameter `{variable}` was declared but the model never read it through Real::param (it reads a copy of its field, so the parametric code would fold it in)")]
    UnreadParameter { variable: String },
    #[error("model name `{name}` would make the module `{module}`, {why}; rename the model")]
    ReservedName {
        name: String,
        module: String,
        why: &'static str,
    },
}
