//! The machinery of the controller's settings structs: each is declared
//! once with `settings!`, which writes the struct (serde, unknown fields
//! refused), its patch (every field optional: a settings file's subset,
//! laid over a preset), the field table the documented file is written
//! from (the fields' own doc comments, so a field's text exists once) and
//! the numbers with their range rules (each numeric field's `#[range(..)]`
//! beside it, its key path its own name under its section's).

use std::sync::{Mutex, PoisonError};

use super::config::MAX_IK_ITERATIONS;
use crate::geometry::Vec3;

/// A field's value as the documented writer sees it.
pub enum Entry<'a> {
    /// A value, as YAML text that reads back to the same value.
    Value(String),
    /// A nested settings struct (a section of the file).
    Section(&'a dyn Section),
}

/// One field of a [`Section`]: its key, its doc comment and its value.
pub struct Field<'a> {
    /// The key (the Rust field name).
    pub name: &'static str,
    /// The field's doc comment (rustdoc text, one line per doc line).
    pub doc: &'static str,
    /// Its value.
    pub entry: Entry<'a>,
}

/// A settings struct seen field by field (in declaration order).
pub trait Section {
    /// The struct's own doc comment.
    fn doc(&self) -> &'static str;
    /// Its fields.
    fn fields(&self) -> Vec<Field<'_>>;
}

/// A settings value: a leaf (replaced whole by a patch) or a nested
/// settings struct (patched field by field).
pub trait Setting {
    /// What a settings file may give for it.
    type Patch: for<'de> serde::Deserialize<'de>;
    /// What its declaration gives beside it: a [`Rule`] for a number
    /// (a numeric field without `#[range(..)]` does not compile), `()` for
    /// anything else (a section's fields carry their own).
    type Rule;
    /// Lays the patch over the value.
    fn apply(&mut self, patch: Self::Patch);
    /// The value for the documented writer.
    fn entry(&self) -> Entry<'_>;
    /// Appends its numbers, at key path `path`, to `out`.
    fn numbers<'a>(&'a mut self, path: &str, rule: Self::Rule, out: &mut Vec<NumberField<'a>>);
}

/// What a numeric field must satisfy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// Any finite number.
    Finite,
    /// Finite and > 0.
    Positive,
    /// Finite and >= 0.
    NonNegative,
    /// In [0, 1].
    Unit,
    /// An iteration count in `1..=MAX_IK_ITERATIONS`.
    Iterations,
    /// A count >= 1.
    Count,
}

impl Rule {
    /// Whether `v` satisfies it (never for NaN or an infinity).
    pub fn holds(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Rule::Finite => true,
                Rule::Positive => v > 0.0,
                Rule::NonNegative => v >= 0.0,
                Rule::Unit => (0.0..=1.0).contains(&v),
                Rule::Iterations => (1.0..=MAX_IK_ITERATIONS as f64).contains(&v),
                Rule::Count => v >= 1.0,
            }
    }

    /// The rule as text, e.g. `finite and > 0`.
    pub fn text(self) -> &'static str {
        match self {
            Rule::Finite => "finite",
            Rule::Positive => "finite and > 0",
            Rule::NonNegative => "finite and >= 0",
            Rule::Unit => "in [0, 1]",
            Rule::Iterations => "an integer in 1..=1000",
            Rule::Count => "an integer >= 1",
        }
    }
}

/// A numeric setting, by reference (what an editor changes).
pub enum Num<'a> {
    /// A real number.
    Real(&'a mut f64),
    /// A count.
    Count(&'a mut usize),
    /// A small count.
    Count32(&'a mut u32),
}

impl Num<'_> {
    /// The value (counts converted).
    pub fn get(&self) -> f64 {
        match self {
            Num::Real(v) => **v,
            Num::Count(v) => **v as f64,
            Num::Count32(v) => f64::from(**v),
        }
    }

    /// Sets the value; a count must be a whole number >= 0 that fits.
    pub fn set(self, x: f64) -> Result<(), String> {
        let whole = x.fract() == 0.0 && x >= 0.0;
        match self {
            Num::Real(v) => *v = x,
            Num::Count(v) if whole && x <= usize::MAX as f64 => *v = x as usize,
            Num::Count32(v) if whole && x <= f64::from(u32::MAX) => *v = x as u32,
            _ => return Err(format!("{x} is not a whole number >= 0")),
        }
        Ok(())
    }
}

/// One numeric setting: its key path (`offset.max_total_rad`), value and
/// rule.
pub struct NumberField<'a> {
    /// The field's key path in its file (sections joined by `.`, a
    /// vector's components as `[i]`).
    pub path: &'static str,
    /// Its value.
    pub value: Num<'a>,
    /// The rule it must satisfy.
    pub rule: Rule,
}

/// `path.key` (`key` at the top).
pub fn key_path(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// The same key path as a `&'static str` (errors and editors hold it):
/// each distinct path is stored once, and the paths are the structs'
/// fields, a fixed set.
fn interned(path: String) -> &'static str {
    static PATHS: Mutex<Vec<&'static str>> = Mutex::new(Vec::new());
    let mut paths = PATHS.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(p) = paths.iter().find(|p| **p == path) {
        return p;
    }
    let p: &'static str = Box::leak(path.into_boxed_str());
    paths.push(p);
    p
}

/// A patch field that is written: `Some` of its value, `null` included
/// (`hand_cameras: null` is the value "every hand camera", not "not
/// given"; a field that cannot be null is refused). A field not written
/// is `None` (`serde(default)`).
pub fn given<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: serde::Deserialize<'de>,
{
    T::deserialize(d).map(Some)
}

/// A number as YAML that reads back to the same bits (`.nan`, `.inf`),
/// spelt as YAML 1.1 readers take a float ([`crate::yaml::number`]).
pub fn yaml_f64(x: f64) -> String {
    crate::yaml::number(x)
}

/// Leaves replaced whole by a patch: the type, its YAML text, and either
/// `number Variant` (a [`Num`] variant: it takes a [`Rule`]) or `not a
/// number`.
macro_rules! leaf_setting {
    ($($t:ty => $text:expr, $($kind:ident)+;)*) => {$(
        impl Setting for $t {
            type Patch = $t;
            type Rule = leaf_setting!(@rule $($kind)+);
            fn apply(&mut self, patch: $t) {
                *self = patch;
            }
            fn entry(&self) -> Entry<'_> {
                let text: fn(&$t) -> String = $text;
                Entry::Value(text(self))
            }
            leaf_setting!(@numbers $($kind)+);
        }
    )*};
    (@rule number $num:ident) => { Rule };
    (@rule not a number) => { () };
    (@numbers number $num:ident) => {
        fn numbers<'a>(&'a mut self, path: &str, rule: Rule, out: &mut Vec<NumberField<'a>>) {
            let path = interned(path.to_string());
            out.push(NumberField { path, value: Num::$num(self), rule });
        }
    };
    (@numbers not a number) => {
        fn numbers<'a>(&'a mut self, _: &str, _: (), _: &mut Vec<NumberField<'a>>) {}
    };
}

leaf_setting! {
    f64 => |x| yaml_f64(*x), number Real;
    bool => |b| b.to_string(), not a number;
    u32 => |n| n.to_string(), number Count32;
    usize => |n| n.to_string(), number Count;
    Option<Vec<String>> => |v| match v {
        None => "null".into(),
        Some(names) => {
            let quoted: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
            format!("[{}]", quoted.join(", "))
        }
    }, not a number;
}

/// A vector: three numbers under one rule, `path[0]` ... `path[2]`.
impl Setting for Vec3 {
    type Patch = Vec3;
    type Rule = Rule;
    fn apply(&mut self, patch: Vec3) {
        *self = patch;
    }
    fn entry(&self) -> Entry<'_> {
        let [x, y, z] = [self.x, self.y, self.z].map(yaml_f64);
        Entry::Value(format!("[{x}, {y}, {z}]"))
    }
    fn numbers<'a>(&'a mut self, path: &str, rule: Rule, out: &mut Vec<NumberField<'a>>) {
        for (i, v) in self.iter_mut().enumerate() {
            let path = interned(format!("{path}[{i}]"));
            out.push(NumberField {
                path,
                value: Num::Real(v),
                rule,
            });
        }
    }
}

/// The rule a `settings!` field declares: `Rule::X` for `#[range(X)]`,
/// `()` without one.
macro_rules! range_rule {
    () => {
        ()
    };
    ($rule:ident) => {
        $crate::controller::settings::Rule::$rule
    };
}
pub(crate) use range_rule;

/// Declares a settings struct: the struct with its doc comments, serde
/// (`deny_unknown_fields`), its patch struct (named after the slash; extra
/// patch-only `Option` fields in brackets) and the [`Setting`] and
/// [`Section`] impls. The struct's doc comment comes first, then one
/// `#[derive(..)]` (no other attributes); every field needs a doc comment:
/// it is the file's comment. A number (`f64`, a count, `Vec3`) also needs
/// its range rule after its doc comment, `#[range(Positive)]` (a [`Rule`]
/// variant): without it the field does not compile (`expected Rule, found
/// ()`), and a rule on anything else neither. In a patch `null` is a value
/// ([`given`]): refused unless the field's type can be null.
macro_rules! settings {
    (
        $(#[doc = $sdoc:literal])+
        #[derive($($derive:path),* $(,)?)]
        pub struct $name:ident / $patch:ident $([ $($(#[doc = $xdoc:literal])* pub $xf:ident : $xt:ty),* $(,)? ])? {
            $( $(#[doc = $doc:literal])+ $(#[range($rule:ident)])? pub $field:ident : $ty:ty, )*
        }
    ) => {
        $(#[doc = $sdoc])+
        #[derive($($derive),*)]
        #[derive(serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
        }

        #[doc = concat!("Some fields of [`", stringify!($name), "`] (what a settings file gives), each replacing the base's.")]
        #[derive(Debug, Default, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $patch {
            $($(
                $(#[doc = $xdoc])*
                #[serde(default, deserialize_with = "crate::controller::settings::given")]
                pub $xf: $xt,
            )*)?
            $(
                #[doc = concat!("[`", stringify!($name), "::", stringify!($field), "`], if given (`null` too).")]
                #[serde(default, deserialize_with = "crate::controller::settings::given")]
                pub $field: Option<<$ty as $crate::controller::settings::Setting>::Patch>,
            )*
        }

        impl $crate::controller::settings::Setting for $name {
            type Patch = $patch;
            type Rule = ();
            fn apply(&mut self, patch: $patch) {
                $(
                    if let Some(v) = patch.$field {
                        $crate::controller::settings::Setting::apply(&mut self.$field, v);
                    }
                )*
            }
            fn entry(&self) -> $crate::controller::settings::Entry<'_> {
                $crate::controller::settings::Entry::Section(self)
            }
            fn numbers<'a>(
                &'a mut self,
                path: &str,
                _: (),
                out: &mut Vec<$crate::controller::settings::NumberField<'a>>,
            ) {
                $(
                    $crate::controller::settings::Setting::numbers(
                        &mut self.$field,
                        &$crate::controller::settings::key_path(path, stringify!($field)),
                        $crate::controller::settings::range_rule!($($rule)?),
                        out,
                    );
                )*
            }
        }

        impl $crate::controller::settings::Section for $name {
            fn doc(&self) -> &'static str {
                concat!($($sdoc, "\n"),+)
            }
            fn fields(&self) -> Vec<$crate::controller::settings::Field<'_>> {
                vec![$(
                    $crate::controller::settings::Field {
                        name: stringify!($field),
                        doc: concat!($($doc, "\n"),+),
                        entry: $crate::controller::settings::Setting::entry(&self.$field),
                    },
                )*]
            }
        }
    };
}
pub(crate) use settings;

/// Rustdoc text as a plain comment: links ``[`a::b::C`]`` become `` `C` ``
/// (``[`a::Stereo::covariance`]``: `` `Stereo::covariance` ``),
/// lines are trimmed, empty lines dropped.
pub fn plain_doc(doc: &str) -> Vec<String> {
    doc.lines()
        .map(|l| unlink(l.trim()))
        .filter(|l| !l.is_empty())
        .collect()
}

/// ``[`path::Name`]`` -> `` `Name` `` in one line.
fn unlink(line: &str) -> String {
    let mut out = String::new();
    let mut rest = line;
    while let Some(i) = rest.find("[`") {
        out.push_str(&rest[..i]);
        let after = &rest[i + 2..];
        match after.find("`]") {
            Some(j) => {
                // The item's name; a function or method keeps its owner.
                let parts: Vec<&str> = after[..j].rsplit("::").collect();
                let name = match parts.as_slice() {
                    [f, owner, ..] if f.starts_with(char::is_lowercase) => format!("{owner}::{f}"),
                    [n, ..] => n.to_string(),
                    [] => String::new(),
                };
                out.push('`');
                out.push_str(&name);
                out.push('`');
                rest = &after[j + 2..];
            }
            None => {
                out.push_str("[`");
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}
