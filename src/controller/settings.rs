//! The machinery of the controller's settings structs: each is declared
//! once with `settings!`, which writes the struct (serde, unknown fields
//! refused), its patch (every field optional: a settings file's subset,
//! laid over a preset), and the field table the documented file is written
//! from (the fields' own doc comments, so a field's text exists once).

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
    /// Lays the patch over the value.
    fn apply(&mut self, patch: Self::Patch);
    /// The value for the documented writer.
    fn entry(&self) -> Entry<'_>;
}

/// A number as YAML that reads back to the same bits (`.nan`, `.inf`).
pub fn yaml_f64(x: f64) -> String {
    if x.is_nan() {
        ".nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { ".inf" } else { "-.inf" }.into()
    } else {
        format!("{x:?}")
    }
}

macro_rules! leaf_setting {
    ($($t:ty => $text:expr),* $(,)?) => {$(
        impl Setting for $t {
            type Patch = $t;
            fn apply(&mut self, patch: $t) {
                *self = patch;
            }
            fn entry(&self) -> Entry<'_> {
                let text: fn(&$t) -> String = $text;
                Entry::Value(text(self))
            }
        }
    )*};
}

leaf_setting! {
    f64 => |x| yaml_f64(*x),
    bool => |b| b.to_string(),
    u32 => |n| n.to_string(),
    usize => |n| n.to_string(),
    Vec3 => |v| format!("[{}, {}, {}]", yaml_f64(v.x), yaml_f64(v.y), yaml_f64(v.z)),
    Option<Vec<String>> => |v| match v {
        None => "null".into(),
        Some(names) => {
            let quoted: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
            format!("[{}]", quoted.join(", "))
        }
    },
}

/// Declares a settings struct: the struct with its doc comments, serde
/// (`deny_unknown_fields`), its patch struct (named after the slash; extra
/// patch-only fields in brackets) and the [`Setting`] and [`Section`]
/// impls. The struct's doc comment comes first, then one `#[derive(..)]`
/// (no other attributes); every field needs a doc comment: it is the
/// file's comment.
macro_rules! settings {
    (
        $(#[doc = $sdoc:literal])+
        #[derive($($derive:path),* $(,)?)]
        pub struct $name:ident / $patch:ident $([ $($(#[doc = $xdoc:literal])* pub $xf:ident : $xt:ty),* $(,)? ])? {
            $( $(#[doc = $doc:literal])+ pub $field:ident : $ty:ty, )*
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
            $($( $(#[doc = $xdoc])* pub $xf: $xt, )*)?
            $(
                #[doc = concat!("[`", stringify!($name), "::", stringify!($field), "`], if given.")]
                pub $field: Option<<$ty as $crate::controller::settings::Setting>::Patch>,
            )*
        }

        impl $crate::controller::settings::Setting for $name {
            type Patch = $patch;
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
