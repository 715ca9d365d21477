//! Value checks on the TOML document before serde sees it, so that a wrong type, a wrong array
//! length or an unknown choice is reported at the key's own line, naming what was found and
//! what was expected. serde cannot: a material table is an internally tagged enum and an
//! `[assign]` value an untagged one, both of which buffer the table and lose the key's position
//! (serde's own text was "invalid type … at the `[materials.X]` header" or "data did not match
//! any variant of untagged enum RawAssign").
//!
//! Also here: every number of a material table must be finite and of magnitude at most
//! [`MAX_MAGNITUDE`] (the solver squares products of moduli and displacements: `E = 1e300`
//! made the first residual non-finite, naming no key).
use crate::input::{BadInput, Source};
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// The largest magnitude of a material parameter. Squares and cubes of it (norms, the 3 × 3
/// determinants of the bifurcation check) must stay far below f64's 1.8e308; 1e60 is beyond any
/// modulus, strength or stiffness in any unit system.
pub const MAX_MAGNITUDE: f64 = 1e60;

/// What a key's value must be.
#[derive(Debug, Clone, Copy)]
enum Expect {
    Number,
    /// An array of this many numbers.
    Numbers(usize, &'static str),
    /// An array of `[a, b]` pairs.
    Pairs(&'static str),
    /// A 3 × 3 array of numbers.
    Matrix,
}

impl Expect {
    fn describe(self) -> String {
        match self {
            Expect::Number => "a number".into(),
            Expect::Numbers(n, what) => format!("an array of {n} numbers {what}"),
            Expect::Pairs(what) => format!("an array of pairs {what}, e.g. [[2000.0, 1.0]]"),
            Expect::Matrix => "a 3 × 3 array of numbers (rows xx, yy, xy)".into(),
        }
    }
}

/// The keys of each material model (config.rs's `RawMaterial`).
fn material_keys(model: &str) -> Option<&'static [(&'static str, Expect)]> {
    const PRONY: Expect = Expect::Pairs("[E_i, rho_i]");
    const RATE_INDEPENDENT: &[(&str, Expect)] =
        &[("sigma_c", Expect::Number), ("G_c", Expect::Number), ("K0", Expect::Number), ("beta", Expect::Number), ("penalty", Expect::Number)];
    Some(match model {
        "elastic" => &[("E", Expect::Number), ("nu", Expect::Number)],
        "anisotropic_elastic" => &[("C", Expect::Matrix)],
        "viscoelastic" => &[("E_inf", Expect::Number), ("prony", PRONY), ("nu", Expect::Number)],
        "allen_searcy" => &[
            ("delta_n", Expect::Number),
            ("delta_t", Expect::Number),
            ("sigma_f", Expect::Numbers(2, "[normal, tangential]")),
            ("E_inf", Expect::Number),
            ("prony", PRONY),
            ("A", Expect::Number),
            ("m", Expect::Number),
            ("penalty", Expect::Number),
        ],
        "bilinear" | "exponential" => RATE_INDEPENDENT,
        _ => return None,
    })
}

const MODELS: &str = "\"elastic\", \"anisotropic_elastic\", \"viscoelastic\", \"allen_searcy\", \"bilinear\" or \"exponential\"";

/// What a value is, for messages.
fn found(v: &DeValue<'_>) -> String {
    match v {
        DeValue::String(s) => format!("the string \"{s}\""),
        DeValue::Integer(i) => format!("the integer {}", i.as_str()),
        DeValue::Float(f) => format!("the number {}", f.as_str()),
        DeValue::Boolean(b) => format!("the boolean {b}"),
        DeValue::Datetime(d) => format!("the date {d}"),
        DeValue::Array(a) => format!("an array of {} item{}", a.len(), if a.len() == 1 { "" } else { "s" }),
        DeValue::Table(_) => "a table".into(),
    }
}

/// The value of a number (TOML integers are numbers too).
fn number(v: &DeValue<'_>) -> Option<f64> {
    match v {
        DeValue::Integer(i) => i64::from_str_radix(&i.as_str().replace('_', ""), i.radix()).ok().map(|i| i as f64),
        DeValue::Float(f) => float(f.as_str()),
        _ => None,
    }
}

/// A TOML float's text as f64 (`inf`, `nan` with signs; underscores allowed).
fn float(text: &str) -> Option<f64> {
    let t = text.replace('_', "");
    match t.trim_start_matches(['+', '-']) {
        "inf" => Some(if t.starts_with('-') { f64::NEG_INFINITY } else { f64::INFINITY }),
        "nan" => Some(f64::NAN),
        _ => t.parse().ok(),
    }
}

/// A checker over one document.
struct Check<'a> {
    src: &'a Source,
}

impl Check<'_> {
    fn at(&self, value: &Spanned<DeValue<'_>>, key: &str, problem: impl std::fmt::Display) -> BadInput {
        self.src.at_offset(value.span().start, key, problem)
    }

    /// A number within the material range.
    fn material_number(&self, v: &Spanned<DeValue<'_>>, key: &str, what: &str) -> Result<(), BadInput> {
        let x = number(v.get_ref()).ok_or_else(|| self.at(v, key, format!("found {}{what}: expected a number", found(v.get_ref()))))?;
        if !x.is_finite() {
            return Err(self.at(v, key, format!("{x}{what}: expected a finite number")));
        }
        if x.abs() > MAX_MAGNITUDE {
            return Err(self.at(v, key, format!("{x:e}{what}: expected a magnitude of at most {MAX_MAGNITUDE:e} (products of it overflow in the solver)")));
        }
        Ok(())
    }

    fn array<'v, 'i>(&self, v: &'v Spanned<DeValue<'i>>, key: &str, expect: Expect) -> Result<&'v [Spanned<DeValue<'i>>], BadInput> {
        match v.get_ref() {
            DeValue::Array(a) => Ok(&a[..]),
            other => Err(self.at(v, key, format!("found {}: expected {}", found(other), expect.describe()))),
        }
    }

    fn value(&self, v: &Spanned<DeValue<'_>>, key: &str, expect: Expect) -> Result<(), BadInput> {
        match expect {
            Expect::Number => self.material_number(v, key, ""),
            Expect::Numbers(n, _) => {
                let items = self.array(v, key, expect)?;
                if items.len() != n {
                    return Err(self.at(v, key, format!("found {}: expected {}", found(v.get_ref()), expect.describe())));
                }
                items.iter().enumerate().try_for_each(|(i, x)| self.material_number(x, key, &format!(" (item {})", i + 1)))
            }
            Expect::Pairs(_) => {
                for (i, pair) in self.array(v, key, expect)?.iter().enumerate() {
                    let ok = matches!(pair.get_ref(), DeValue::Array(p) if p.len() == 2);
                    if !ok {
                        return Err(self.at(pair, key, format!("entry {} is {}: expected a pair {}", i + 1, found(pair.get_ref()), expect.describe())));
                    }
                    if let DeValue::Array(p) = pair.get_ref() {
                        p.iter().try_for_each(|x| self.material_number(x, key, &format!(" (entry {})", i + 1)))?;
                    }
                }
                Ok(())
            }
            Expect::Matrix => {
                let rows = self.array(v, key, expect)?;
                if rows.len() != 3 {
                    return Err(self.at(v, key, format!("found {} rows: expected {}", rows.len(), expect.describe())));
                }
                for (i, row) in rows.iter().enumerate() {
                    match row.get_ref() {
                        DeValue::Array(r) if r.len() == 3 => r.iter().enumerate().try_for_each(|(j, x)| self.material_number(x, key, &format!(" (C{}{})", i + 1, j + 1)))?,
                        other => return Err(self.at(row, key, format!("row {} is {}: expected 3 numbers", i + 1, found(other)))),
                    }
                }
                Ok(())
            }
        }
    }

    /// One material table at dotted path `path`.
    fn material(&self, path: &str, table: &Spanned<DeValue<'_>>) -> Result<(), BadInput> {
        let DeValue::Table(t) = table.get_ref() else {
            return Err(self.at(table, path, format!("found {}: expected a material table with `model = …`", found(table.get_ref()))));
        };
        let Some(model) = t.get("model") else {
            return Err(self.at(table, path, format!("missing key `model`: expected one of {MODELS}")));
        };
        let key = format!("{path}.model");
        let DeValue::String(name) = model.get_ref() else {
            return Err(self.at(model, &key, format!("found {}: expected one of {MODELS}", found(model.get_ref()))));
        };
        let Some(keys) = material_keys(name) else {
            return Err(self.at(model, &key, format!("unknown model \"{name}\": expected one of {MODELS}")));
        };
        for (k, v) in t.iter() {
            let k = k.get_ref();
            if k == "model" {
                continue;
            }
            let key = format!("{path}.{k}");
            match keys.iter().find(|(name, _)| *name == k.as_ref()) {
                Some((_, expect)) => self.value(v, &key, *expect)?,
                None => {
                    let known = keys.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ");
                    return Err(self.src.error(path, k, format!("unknown key for model \"{name}\": expected one of model, {known}")));
                }
            }
        }
        Ok(())
    }

    /// Every `NAME = { … }` of the table `materials` at `prefix`.
    fn materials(&self, doc: &DeTable<'_>, prefix: &[&str]) -> Result<(), BadInput> {
        let Some(DeValue::Table(materials)) = lookup(doc, prefix) else { return Ok(()) };
        for (name, table) in materials.iter() {
            self.material(&format!("{}.{}", prefix.join("."), name.get_ref()), table)?;
        }
        Ok(())
    }

    /// `[assign]` of a run config: `SET = "material"` or `SET = { rve = "NAME", hierarchical = true|false }`.
    fn run_assign(&self, doc: &DeTable<'_>) -> Result<(), BadInput> {
        let Some(DeValue::Table(assign)) = lookup(doc, &["assign"]) else { return Ok(()) };
        const EXPECTED: &str = "a material name (\"matrix\") or an RVE link ({ rve = \"NAME\", hierarchical = true or false })";
        for (set, v) in assign.iter() {
            let key = format!("assign.{}", set.get_ref());
            match v.get_ref() {
                DeValue::String(_) => {}
                DeValue::Table(t) => {
                    for (k, x) in t.iter() {
                        let sub = format!("{key}.{}", k.get_ref());
                        match (k.get_ref().as_ref(), x.get_ref()) {
                            ("rve", DeValue::String(_)) | ("hierarchical", DeValue::Boolean(_)) => {}
                            ("rve", other) => return Err(self.at(x, &sub, format!("found {}: expected the name of an [rve.NAME] table as a string", found(other)))),
                            ("hierarchical", other) => return Err(self.at(x, &sub, format!("found {}: expected true (homogenized once) or false (two-way linked)", found(other)))),
                            (other, _) => return Err(self.src.error(&key, other, format!("unknown key: an RVE link takes `rve` and `hierarchical`; expected {EXPECTED}"))),
                        }
                    }
                    if t.get("rve").is_none() {
                        return Err(self.at(v, &key, format!("missing key `rve`: expected {EXPECTED}")));
                    }
                }
                other => return Err(self.at(v, &key, format!("found {}: expected {EXPECTED}", found(other)))),
            }
        }
        Ok(())
    }
}

/// The value at the dotted path `path` of `doc`.
fn lookup<'a, 'i>(doc: &'a DeTable<'i>, path: &[&str]) -> Option<&'a DeValue<'i>> {
    let (first, rest) = path.split_first()?;
    let v = doc.get(*first)?.get_ref();
    if rest.is_empty() {
        return Some(v);
    }
    match v {
        DeValue::Table(t) => lookup(t, rest),
        _ => None,
    }
}

/// Parses `src` for the checks (a syntax error is left to serde's parse, which locates it).
fn with_doc(src: &Source, f: impl FnOnce(&Check<'_>, &DeTable<'_>) -> Result<(), BadInput>) -> Result<(), BadInput> {
    let Ok(doc) = DeTable::parse(&src.text) else { return Ok(()) };
    f(&Check { src }, doc.get_ref())
}

/// A run config: its `[materials.*]`, the `[rve.NAME.materials.*]` of inline RVEs, `[assign]`.
pub fn check_run(src: &Source) -> Result<(), BadInput> {
    with_doc(src, |c, doc| {
        c.materials(doc, &["materials"])?;
        if let Some(DeValue::Table(rves)) = lookup(doc, &["rve"]) {
            for (name, _) in rves.iter() {
                c.materials(doc, &["rve", name.get_ref(), "materials"])?;
            }
        }
        c.run_assign(doc)
    })
}

/// An RVE file: its `[materials.*]`.
pub fn check_rve(src: &Source) -> Result<(), BadInput> {
    with_doc(src, |c, doc| c.materials(doc, &["materials"]))
}

/// A drive config: its `[material]`.
pub fn check_drive(src: &Source) -> Result<(), BadInput> {
    with_doc(src, |c, doc| match doc.get("material") {
        Some(m) => c.material("material", m),
        None => Ok(()),
    })
}

/// Every float of the document must be finite (`inf`, `nan` are valid TOML but no value of
/// ours) and of magnitude at most [`MAX_MAGNITUDE`] (a prescribed displacement of 1e200 on a
/// finite modulus overflows the first residual as surely as the modulus does); the message
/// names the key and its line.
pub fn check_finite(src: &Source) -> Result<(), BadInput> {
    fn walk(src: &Source, table: &DeTable<'_>, prefix: &str) -> Result<(), BadInput> {
        for (k, v) in table.iter() {
            let path = if prefix.is_empty() { k.get_ref().to_string() } else { format!("{prefix}.{}", k.get_ref()) };
            value(src, v, &path)?;
        }
        Ok(())
    }
    fn value(src: &Source, v: &Spanned<DeValue<'_>>, path: &str) -> Result<(), BadInput> {
        match v.get_ref() {
            DeValue::Float(f) if float(f.as_str()).is_some_and(|x| !x.is_finite()) => Err(src.at_offset(v.span().start, path, format!("{}: expected a finite number", f.as_str()))),
            DeValue::Float(f) if float(f.as_str()).is_some_and(|x| x.abs() > MAX_MAGNITUDE) => {
                Err(src.at_offset(v.span().start, path, format!("{}: expected a magnitude of at most {MAX_MAGNITUDE:e} (products of it overflow in the solver)", f.as_str())))
            }
            DeValue::Table(t) => walk(src, t, path),
            // `bc.2.ux` in the third `[[bc]]`; the items of a plain array go under its key.
            DeValue::Array(items) => items.iter().enumerate().try_for_each(|(i, item)| match item.get_ref() {
                DeValue::Table(_) => value(src, item, &format!("{path}.{i}")),
                _ => value(src, item, path),
            }),
            _ => Ok(()),
        }
    }
    let Ok(doc) = DeTable::parse(&src.text) else { return Ok(()) };
    walk(src, doc.get_ref(), "")
}
