//! Model files (TOML): reading, and validation that names the file, the field
//! and the bad value.

use crate::quadruped::QuadrupedParams;
use crate::tail::TailParams;
use crate::ModelError;
use serde::{Deserialize, Serialize};
use std::fmt::Display;
use std::path::{Path, PathBuf};

/// A model file as written: the quadruped and one tail (Table 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// A short name for reports and generated code (`pendulum`, `r3`, …).
    pub name: String,
    /// `g` (m/s²)
    pub gravity: f64,
    pub quadruped: QuadrupedParams,
    pub tail: TailParams,
    /// The tail's tracking controller (Sect. 5; EXPERIMENTS.md), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<Control>,
}

/// PD gains of the tail controller `u = u_static + Kp·(q_d − q) + Kd·(q̇_d − q̇)`:
/// one per tail input in its own units per rad (PT: N·m/rad on θ_ta, θ_tb;
/// R3: N·m/rad on α, N/rad on each β_j), or for the USRT one per segment, on the
/// segment's total bending (N·m/rad), turned into cable tensions by the cable law.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Control {
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
}

/// The three model files of the paper, built in.
pub mod builtin {
    pub const PENDULUM: &str = include_str!("../../../models/pendulum.toml");
    pub const R3: &str = include_str!("../../../models/r3.toml");
    pub const USRT: &str = include_str!("../../../models/usrt.toml");
}

impl ModelFile {
    /// Parses and validates model-file text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ModelError> {
        let file: ModelFile = from_toml(text, path)?;
        file.validate(path)?;
        Ok(file)
    }

    /// Reads and validates a model file.
    pub fn read(path: &Path) -> Result<Self, ModelError> {
        Self::parse(&read_text(path)?, path)
    }

    fn validate(&self, path: &Path) -> Result<(), ModelError> {
        let c = Check {
            path: path.to_owned(),
        };
        if self.name.trim().is_empty() {
            return Err(c.invalid("name", "\"\"", "must not be empty"));
        }
        if self.name.chars().count() > limits::NAME_CHARS {
            return Err(c.invalid(
                "name",
                format!("\"{}…\"", self.name.chars().take(16).collect::<String>()),
                &format!("must be at most {} characters", limits::NAME_CHARS),
            ));
        }
        c.within("gravity", self.gravity, limits::GRAVITY)?;
        let q = &self.quadruped;
        for (f, v) in [
            ("quadruped.torso_width", q.torso_width),
            ("quadruped.torso_length", q.torso_length),
            ("quadruped.thigh_length", q.thigh_length),
            ("quadruped.shank_length", q.shank_length),
        ] {
            c.within(f, v, limits::LENGTH)?;
        }
        for (f, v) in [
            ("quadruped.torso_mass", q.torso_mass),
            ("quadruped.thigh_mass", q.thigh_mass),
            ("quadruped.shank_mass", q.shank_mass),
        ] {
            c.within(f, v, limits::MASS)?;
        }
        c.within_vec("quadruped.tail_base", &q.tail_base, limits::POSITION)?;
        c.within_vec(
            "quadruped.initial_position",
            &q.initial_position,
            limits::POSITION,
        )?;
        crate::with_tail!(&self.tail, t => crate::tail::TailTopology::validate(t, &c))?;
        if let Some(ctl) = &self.control {
            let k = match &self.tail {
                TailParams::Usrt(u) => u.segments().len(),
                t => t.n_inputs(),
            };
            for (f, g) in [("control.kp", &ctl.kp), ("control.kd", &ctl.kd)] {
                c.length(f, g.len(), k)?;
                for (i, &x) in g.iter().enumerate() {
                    c.within(&format!("{f}[{i}]"), x, limits::GAIN)?;
                }
            }
        }
        let p0 = nalgebra::Vector3::from(q.initial_position);
        q.check_reach(&p0, &nalgebra::Matrix3::identity())
            .map_err(|e| {
                c.invalid(
                    "quadruped.initial_position",
                    num_list(&q.initial_position),
                    &e.to_string(),
                )
            })
    }
}

/// The plausible ranges a model or scenario file is checked against.
/// Values outside them are finite but absurd, and would only come back as
/// round-off noise, overflow or a run that never ends.
pub mod limits {
    /// A closed range `[lo, hi]` and its unit.
    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct Range {
        pub lo: f64,
        pub hi: f64,
        pub unit: &'static str,
    }
    impl Range {
        pub const fn new(lo: f64, hi: f64, unit: &'static str) -> Range {
            Range { lo, hi, unit }
        }
    }
    /// Lengths, radii, spacings: 1 µm to 100 m.
    pub const LENGTH: Range = Range::new(1e-6, 100.0, "m");
    /// Points and offsets (may be 0 or negative).
    pub const POSITION: Range = Range::new(-100.0, 100.0, "m");
    /// Offsets along a link (`com_offset`).
    pub const OFFSET: Range = Range::new(0.0, 100.0, "m");
    pub const MASS: Range = Range::new(1e-6, 1e6, "kg");
    /// Principal moments of inertia.
    pub const INERTIA: Range = Range::new(1e-15, 1e9, "kg·m²");
    pub const GRAVITY: Range = Range::new(1e-3, 1e3, "m/s²");
    /// Spring stiffnesses (N/m or N·m/rad).
    pub const STIFFNESS: Range = Range::new(0.0, 1e9, "N/m or N·m/rad");
    pub const DAMPING: Range = Range::new(0.0, 1e9, "N·m·s/rad");
    /// Controller gains (per rad, per rad/s).
    pub const GAIN: Range = Range::new(0.0, 1e9, "per rad or rad/s");
    /// Angles in a file: two turns either way.
    pub const ANGLE_DEG: Range = Range::new(-720.0, 720.0, "°");
    /// Cable tensions and tail inputs given in a scenario (N or N·m).
    pub const FORCE: Range = Range::new(-1e6, 1e6, "N or N·m");
    /// Characters of a model `name`.
    pub const NAME_CHARS: usize = 64;
    /// R3: segments, links per segment, and links in all.
    pub const R3_SEGMENTS: usize = 8;
    pub const R3_LINKS_PER_SEGMENT: usize = 16;
    pub const R3_LINKS: usize = 32;
    /// USRT: universal joints and cables.
    pub const USRT_JOINTS: usize = 16;
    pub const USRT_CABLES: usize = 16;
    /// Bytes of an input file (model, scenario, model list).
    pub const FILE_BYTES: u64 = 1 << 20;
}

/// Reads a text input file of at most [`limits::FILE_BYTES`]: a folder, a
/// device that never ends (`/dev/zero`) or binary data is an error naming it.
pub fn read_text(path: &Path) -> Result<String, ModelError> {
    use std::io::Read;
    let io = |source| ModelError::Io {
        path: path.to_owned(),
        source,
    };
    let bad = |msg: String| io(std::io::Error::new(std::io::ErrorKind::InvalidData, msg));
    if std::fs::metadata(path).map_err(io)?.is_dir() {
        return Err(bad("it is a folder, not a file".into()));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .map_err(io)?
        .take(limits::FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > limits::FILE_BYTES {
        return Err(bad(format!(
            "larger than {} KiB, the limit for an input file",
            limits::FILE_BYTES / 1024
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        bad(format!(
            "not UTF-8 text (byte {})",
            e.utf8_error().valid_up_to()
        ))
    })
}

/// The nearest existing ancestor of `dir` when it is not a folder: then no
/// folder can be made at `dir`.
pub fn file_above(dir: &Path) -> Option<&Path> {
    dir.ancestors()
        .skip(1)
        .find(|a| a.exists())
        .filter(|a| !a.is_dir())
}

/// Why no output folder can be at `dir` (`flag` names the option in the
/// message), or `None` when one is there or can be made.
pub fn folder_problem(dir: &Path, flag: &str) -> Option<String> {
    if dir.exists() && !dir.is_dir() {
        return Some(format!(
            "{}: is a file, not a folder ({flag})",
            dir.display()
        ));
    }
    file_above(dir).map(|a| {
        format!(
            "{}: cannot be a folder: {} is a file ({flag})",
            dir.display(),
            a.display()
        )
    })
}

/// Whether `a` and `b` name one existing file (through links and `..`).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Writes `bytes` to `path` whole or not at all: into a temporary file in
/// the same folder, then renamed over `path`. A link planted at `path` is
/// replaced, not written through.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// [`write_atomic`] with the contents from `fill`.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    use std::io::Write;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut b = tempfile::Builder::new();
    b.prefix(".quadtail-").suffix(".tmp");
    // an ordinary file's mode (less the umask), not a temporary file's 0600
    #[cfg(unix)]
    b.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
    let mut tmp = b.tempfile_in(dir)?;
    {
        let mut w = std::io::BufWriter::new(tmp.as_file_mut());
        fill(&mut w)?;
        w.flush()?;
    }
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// Separates a nested field path from its message in errors of
/// [`variant`], so [`from_toml`] can join it to the outer path.
const NESTED: char = '\u{1f}';

/// Deserializes TOML text, naming the field of a type error by its path
/// (`tail.link.mass: invalid type: …`) and a syntax error by its line.
pub fn from_toml<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T, ModelError> {
    let parse = |message: String| ModelError::Parse {
        path: path.to_owned(),
        message,
    };
    let de = toml::Deserializer::parse(text).map_err(|e| parse(syntax_error(text, &e)))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let outer = e.path().to_string();
        let message = tidy(e.inner().message());
        let (field, message) = match message.split_once(NESTED) {
            Some((_, rest)) => {
                let (inner, m) = rest.split_once(NESTED).unwrap_or(("", rest));
                (join_path(&outer, inner), m.to_string())
            }
            None => (outer, message),
        };
        if field == "." {
            parse(message)
        } else {
            parse(format!("{field}: {message}"))
        }
    })
}

/// A TOML syntax error by its line and column, without the line itself
/// (which may be a megabyte long).
fn syntax_error(text: &str, e: &toml::de::Error) -> String {
    let at = e.span().and_then(|r| text.get(..r.start));
    match at {
        Some(before) => {
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().unwrap_or("").chars().count() + 1;
            format!(
                "TOML syntax error at line {line}, column {column}: {}",
                tidy(e.message())
            )
        }
        None => format!("TOML syntax error: {}", tidy(e.message())),
    }
}

/// serde's message on one line, a quoted number in it by [`num`]
/// (serde writes `floating point \`1e300\`` with all 301 digits).
fn tidy(message: &str) -> String {
    let mut out = String::new();
    let mut rest = message.trim_end();
    while let Some(i) = rest.find('`') {
        out.push_str(&rest[..=i]);
        rest = &rest[i + 1..];
        if let Some(j) = rest.find('`') {
            match rest[..j].parse::<f64>() {
                Ok(x) if rest[..j].len() > 20 => out.push_str(&num(x)),
                _ => out.push_str(&rest[..j]),
            }
            out.push('`');
            rest = &rest[j + 1..];
        }
    }
    out.push_str(rest);
    out.replace('\n', " ")
}

fn join_path(outer: &str, inner: &str) -> String {
    match (outer, inner) {
        (".", i) | (i, ".") | (i, "") => i.to_string(),
        (o, i) => format!("{o}.{i}"),
    }
}

/// The tag of an internally tagged table (`kind = "r3"`) and the rest of
/// the table, for a hand-written `Deserialize` that keeps field paths (serde's
/// own tagged enums buffer the table and lose them).
pub fn split_tag<'de, D: serde::Deserializer<'de>>(
    d: D,
    tag: &'static str,
    variants: &'static [&'static str],
) -> Result<(String, toml::Table), D::Error> {
    use serde::de::Error;
    let mut t = toml::Table::deserialize(d)?;
    let nested = |m: String| D::Error::custom(format!("{NESTED}{tag}{NESTED}{m}"));
    match t.remove(tag) {
        None => Err(D::Error::missing_field(tag)),
        Some(toml::Value::String(s)) if variants.contains(&s.as_str()) => Ok((s, t)),
        Some(toml::Value::String(s)) => Err(nested(format!(
            "unknown value \"{s}\", expected one of {}",
            variants
                .iter()
                .map(|v| format!("\"{v}\""))
                .collect::<Vec<_>>()
                .join(", ")
        ))),
        Some(v) => Err(nested(format!(
            "must be a string, one of {}; got {}",
            variants.join(", "),
            v.type_str()
        ))),
    }
}

/// One variant of a tagged table from the rest of it ([`split_tag`]),
/// keeping the field path of an error.
pub fn variant<T: serde::de::DeserializeOwned, E: serde::de::Error>(
    t: toml::Table,
) -> Result<T, E> {
    serde_path_to_error::deserialize(t).map_err(|e| {
        E::custom(format!(
            "{NESTED}{}{NESTED}{}",
            e.path(),
            tidy(e.inner().message())
        ))
    })
}

/// `[x, y, z]` with exactly three numbers (serde's arrays drop extra ones).
pub fn vec3<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    <[f64; 3]>::try_from(v.as_slice())
        .map_err(|_| serde::de::Error::invalid_length(v.len(), &"3 numbers [x, y, z]"))
}

/// A number as a person reads it: plain for everyday magnitudes, in
/// exponent form otherwise (never 300 digits).
pub fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e15).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// `x` with `digits` decimals, or by [`num`] when that would print more
/// than a dozen digits before the point.
pub fn fixed(x: f64, digits: usize) -> String {
    if x.abs() < 1e12 {
        format!("{x:.digits$}")
    } else {
        num(x)
    }
}

/// `[a, b, c]` by [`num`].
pub fn num_list(v: &[f64]) -> String {
    format!(
        "[{}]",
        v.iter().map(|&x| num(x)).collect::<Vec<_>>().join(", ")
    )
}

/// Field checks for one file.
pub struct Check {
    pub path: PathBuf,
}

impl Check {
    pub fn invalid(&self, field: &str, value: impl Display, reason: &str) -> ModelError {
        ModelError::Invalid {
            path: self.path.clone(),
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }
    pub fn finite(&self, field: &str, v: f64) -> Result<(), ModelError> {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.invalid(field, num(v), "must be a finite number"))
        }
    }
    pub fn positive(&self, field: &str, v: f64) -> Result<(), ModelError> {
        self.finite(field, v)?;
        if v > 0.0 {
            Ok(())
        } else {
            Err(self.invalid(field, num(v), "must be positive"))
        }
    }
    /// Finite and within the plausible range `r`.
    pub fn within(&self, field: &str, v: f64, r: limits::Range) -> Result<(), ModelError> {
        self.finite(field, v)?;
        if r.lo > 0.0 && v <= 0.0 {
            return Err(self.invalid(field, num(v), "must be positive"));
        }
        if r.lo == 0.0 && v < 0.0 {
            return Err(self.invalid(field, num(v), "must not be negative"));
        }
        if (r.lo..=r.hi).contains(&v) {
            Ok(())
        } else {
            Err(self.invalid(
                field,
                num(v),
                format!(
                    "outside the plausible range {} to {} {}",
                    num(r.lo),
                    num(r.hi),
                    r.unit
                )
                .trim_end(),
            ))
        }
    }
    pub fn within_vec(&self, field: &str, v: &[f64], r: limits::Range) -> Result<(), ModelError> {
        v.iter()
            .enumerate()
            .try_for_each(|(i, &x)| self.within(&format!("{field}[{i}]"), x, r))
    }
    pub fn finite_vec(&self, field: &str, v: &[f64]) -> Result<(), ModelError> {
        v.iter()
            .enumerate()
            .try_for_each(|(i, &x)| self.finite(&format!("{field}[{i}]"), x))
    }
    /// A count in `1..=max`; `max` keeps the reference and the generator practical.
    pub fn count(&self, field: &str, v: usize, max: usize) -> Result<(), ModelError> {
        if v == 0 {
            Err(self.invalid(field, v, "must be at least 1"))
        } else if v > max {
            Err(self.invalid(field, v, &format!("must be at most {max}")))
        } else {
            Ok(())
        }
    }
    pub fn length(&self, field: &str, got: usize, expected: usize) -> Result<(), ModelError> {
        if got == expected {
            Ok(())
        } else {
            Err(self.invalid(
                field,
                format!("a list of {got}"),
                &format!("must have {expected} entries"),
            ))
        }
    }
    /// Principal moments of a rigid body: each in [`limits::INERTIA`], and
    /// every one at most the sum of the other two (the triangle inequality
    /// that any real mass distribution satisfies).
    pub fn inertia(&self, field: &str, v: &[f64; 3]) -> Result<(), ModelError> {
        self.finite_vec(field, v)?;
        if !v.iter().all(|&x| x > 0.0) {
            return Err(self.invalid(
                field,
                num_list(v),
                "inertia must be positive definite (every moment > 0)",
            ));
        }
        self.within_vec(field, v, limits::INERTIA)?;
        let sum: f64 = v.iter().sum();
        if v.iter().any(|&x| x > (sum - x) * (1.0 + 1e-9)) {
            return Err(self.invalid(
                field,
                num_list(v),
                "no body has these moments: each must be at most the sum of the other two",
            ));
        }
        Ok(())
    }
}
