//! Enumerations carried as a `u8` on the wire. Shared memory written by another process is
//! never trusted to hold a valid Rust enum, so fields store the raw byte and readers decode it
//! with `from_wire`, which rejects unknown values.

/// Defines a `#[repr(u8)]` enum with `from_wire(u8) -> Option<Self>`, `to_wire()` and
/// `name()`.
macro_rules! wire_enum {
    (
        $(#[doc = $doc:literal])*
        pub enum $name:ident {
            $( $(#[doc = $vdoc:literal])* $variant:ident = $value:literal, )*
        }
    ) => {
        $(#[doc = $doc])*
        #[repr(u8)]
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $( $(#[doc = $vdoc])* $variant = $value, )*
        }

        impl $name {
            /// Every variant, in wire-value order.
            pub const ALL: &'static [$name] = &[$($name::$variant),*];

            /// Decodes a wire byte; `None` for a value no variant has.
            pub const fn from_wire(value: u8) -> Option<Self> {
                match value {
                    $( $value => Some($name::$variant), )*
                    _ => None,
                }
            }

            /// The wire byte.
            pub const fn to_wire(self) -> u8 {
                self as u8
            }

            /// The variant's name, for logs and summaries.
            pub const fn name(self) -> &'static str {
                match self {
                    $( $name::$variant => stringify!($variant), )*
                }
            }
        }
    };
}
