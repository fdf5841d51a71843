//! What a model's variable table is made of. Each model writes its table once
//! (name, value reference, type, causality, unit, start value), and both model
//! descriptions, both C APIs and the FMU token are generated from it, so FMI 2.0
//! and FMI 3.0 cannot drift apart.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Type {
    Real,
    Integer,
    Boolean,
    String,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// The independent variable, time.
    Independent,
    Parameter,
    Input,
    Output,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    /// Set before initialisation only.
    Fixed,
    /// May also change between steps.
    Tunable,
    /// Changes only at the model's own instants (a controller's actions).
    Discrete,
    Continuous,
}

/// A variable's value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl Value {
    pub fn ty(&self) -> Type {
        match self {
            Value::Real(_) => Type::Real,
            Value::Integer(_) => Type::Integer,
            Value::Boolean(_) => Type::Boolean,
            Value::String(_) => Type::String,
        }
    }

    /// A count as an FMI Integer (saturating).
    pub fn count(n: u64) -> Value {
        Value::Integer(n.min(i32::MAX as u64) as i32)
    }
}

/// One row of a model's table; `F` is the model's own name for what it stands for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variable<F: 'static> {
    pub name: &'static str,
    pub vr: u32,
    pub ty: Type,
    pub causality: Causality,
    pub variability: Variability,
    /// "" for none.
    pub unit: &'static str,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub field: F,
    pub description: &'static str,
}

/// A row with the variability its causality and type give: parameters fixed, real
/// inputs and outputs continuous, the rest discrete. A model with other rules changes
/// the field afterwards (the controller's outputs are sampled: discrete).
#[allow(clippy::too_many_arguments)]
pub const fn var<F: Copy>(
    field: F,
    vr: u32,
    name: &'static str,
    ty: Type,
    causality: Causality,
    unit: &'static str,
    range: (Option<f64>, Option<f64>),
    description: &'static str,
) -> Variable<F> {
    let variability = match (causality, ty) {
        (Causality::Parameter, _) => Variability::Fixed,
        (_, Type::Real) => Variability::Continuous,
        _ => Variability::Discrete,
    };
    Variable { name, vr, ty, causality, variability, unit, min: range.0, max: range.1, field, description }
}

/// No bounds.
pub const ANY: (Option<f64>, Option<f64>) = (None, None);
/// Not negative.
pub const POS: (Option<f64>, Option<f64>) = (Some(0.0), None);

/// Units declared in the model descriptions: (name, exponents of kg, m, s).
pub const UNITS: &[(&str, [i32; 3])] = &[
    ("m", [0, 1, 0]),
    ("m/s", [0, 1, -1]),
    ("N", [1, 1, -2]),
    ("N/m", [1, 0, -2]),
    ("N.s/m", [1, 0, -1]),
    ("kg", [1, 0, 0]),
    ("s", [0, 0, 1]),
    ("1", [0, 0, 0]),
];

/// The values of every variable of a table, in table order.
#[derive(Clone, Debug, PartialEq)]
pub struct Values<F: 'static> {
    pub table: &'static [Variable<F>],
    pub values: Vec<Value>,
}

impl<F: Copy + PartialEq> Values<F> {
    /// The row of value reference `vr` (tables are sorted by value reference).
    pub fn index_of(&self, vr: u32) -> Option<usize> {
        self.table.binary_search_by_key(&vr, |v| v.vr).ok()
    }

    fn position(&self, field: F) -> usize {
        self.table.iter().position(|v| v.field == field).expect("field in table")
    }

    pub fn get(&self, field: F) -> &Value {
        &self.values[self.position(field)]
    }

    pub fn set(&mut self, field: F, v: Value) {
        let i = self.position(field);
        self.values[i] = v;
    }

    /// A Real's value (NaN for another type).
    pub fn real(&self, field: F) -> f64 {
        match self.get(field) {
            Value::Real(r) => *r,
            _ => f64::NAN,
        }
    }

    /// An Integer's value, negatives as 0.
    pub fn count(&self, field: F) -> u64 {
        match self.get(field) {
            Value::Integer(i) => (*i).max(0) as u64,
            _ => 0,
        }
    }

    pub fn boolean(&self, field: F) -> bool {
        matches!(self.get(field), Value::Boolean(true))
    }

    pub fn string(&self, field: F) -> &str {
        match self.get(field) {
            Value::String(s) => s,
            _ => "",
        }
    }
}

/// A deterministic token of a table (FMI 2 guid, FMI 3 instantiationToken): any
/// change of a variable changes it, so an FMU's binary and description must match.
pub fn token<F>(identifier: &str, table: &[Variable<F>]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |s: &str| {
        for b in s.bytes().chain([0u8]) {
            h ^= b as u64;
            h = h.wrapping_mul(0x1000_0000_01b3);
        }
    };
    eat(env!("CARGO_PKG_VERSION"));
    eat(identifier);
    for v in table {
        eat(&format!("{}|{}|{:?}|{:?}|{:?}|{}", v.name, v.vr, v.ty, v.causality, v.variability, v.unit));
    }
    let a = h;
    let b = h.rotate_left(29).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    format!("{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}", (a >> 32) as u32, (a >> 16) as u16, a as u16, (b >> 48) as u16, b & 0xffff_ffff_ffff)
}

/// Checks what every table must satisfy: value references ascending and unique,
/// names unique, start values of the declared types.
pub fn check_table<F>(table: &[Variable<F>], starts: &[Value]) -> Result<(), String> {
    if !table.windows(2).all(|w| w[0].vr < w[1].vr) {
        return Err("value references are not ascending".into());
    }
    let names: std::collections::HashSet<_> = table.iter().map(|v| v.name).collect();
    if names.len() != table.len() {
        return Err("a name is used twice".into());
    }
    if starts.len() != table.len() {
        return Err(format!("{} start values for {} variables", starts.len(), table.len()));
    }
    match table.iter().zip(starts).find(|(v, s)| s.ty() != v.ty) {
        Some((v, _)) => Err(format!("{}: start value of the wrong type", v.name)),
        None => Ok(()),
    }
}
