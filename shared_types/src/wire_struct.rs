//! The one macro that defines a fixed-layout wire struct together with its field table and
//! JSON rendering, so layout, documentation and units cannot drift apart.

/// Defines a `#[repr(C)]`, `ZeroCopySend` struct with a versioned type name, plus
/// `FIELDS` (name, unit, doc, offset, type of every field), `DOC`, `TYPE_NAME` and a
/// [`crate::WireField`] impl (JSON rendering). Every field states its unit in brackets.
///
/// With `message` before `struct`, the struct also implements [`crate::WireMessage`]; it must
/// then have a first field `header: Header`.
macro_rules! wire_struct {
    (@define
        $(#[doc = $doc:literal])*
        #[type_name($tn:literal)]
        pub struct $name:ident {
            $(
                $(#[doc = $fdoc:literal])*
                pub $field:ident : $ty:ty [$unit:literal],
            )*
        }
    ) => {
        $(#[doc = $doc])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
        #[type_name($tn)]
        pub struct $name {
            $(
                $(#[doc = $fdoc])*
                #[doc = concat!("\n\nUnit: `", $unit, "`.")]
                pub $field: $ty,
            )*
        }

        impl $name {
            /// Versioned type name on the wire (iceoryx2 checks it when a port connects).
            pub const TYPE_NAME: &'static str = $tn;
            /// The struct's doc comment.
            pub const DOC: &'static str = concat!($($doc),*);
            /// Every field, in declaration order.
            pub const FIELDS: &'static [$crate::FieldDesc] = &[$(
                $crate::FieldDesc {
                    name: stringify!($field),
                    unit: $unit,
                    doc: concat!($($fdoc),*),
                    offset: core::mem::offset_of!($name, $field),
                    ty: <$ty as $crate::WireField>::TYPE,
                },
            )*];
        }

        impl $crate::WireField for $name {
            const TYPE: $crate::FieldType =
                $crate::FieldType::Struct(Self::FIELDS, core::mem::size_of::<Self>());

            #[allow(unused_assignments)] // the separator written after the last field
            fn write_json(&self, out: &mut String) {
                out.push('{');
                let mut sep = "";
                $(
                    out.push_str(sep);
                    sep = ",";
                    $crate::write_json_string(stringify!($field), out);
                    out.push(':');
                    $crate::WireField::write_json(&self.$field, out);
                )*
                out.push('}');
            }

            fn read_json(&mut self, v: &serde_json::Value) -> Result<(), String> {
                $(
                    let field = v
                        .get(stringify!($field))
                        .ok_or_else(|| format!("missing field {}", stringify!($field)))?;
                    $crate::WireField::read_json(&mut self.$field, field)
                        .map_err(|e| format!("{}: {e}", stringify!($field)))?;
                )*
                Ok(())
            }
        }
    };

    (
        $(#[doc = $doc:literal])*
        #[type_name($tn:literal)]
        pub struct $name:ident $body:tt
    ) => {
        wire_struct!(@define $(#[doc = $doc])* #[type_name($tn)] pub struct $name $body);
    };

    (
        $(#[doc = $doc:literal])*
        #[type_name($tn:literal)]
        pub message struct $name:ident $body:tt
    ) => {
        wire_struct!(@define $(#[doc = $doc])* #[type_name($tn)] pub struct $name $body);

        impl $crate::WireMessage for $name {
            const TYPE_NAME: &'static str = $tn;
            const DOC: &'static str = $name::DOC;
            const FIELDS: &'static [$crate::FieldDesc] = $name::FIELDS;

            fn header(&self) -> &$crate::Header {
                &self.header
            }

            fn header_mut(&mut self) -> &mut $crate::Header {
                &mut self.header
            }
        }
    };
}
