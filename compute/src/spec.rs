//! Specialization constants: values baked into a pipeline when it is created.
//!
//! A light's component mask is one (docs/architecture.md, "Lights and specialization"): the
//! driver compiles each light's kernel with only its components, as Lpics did with its macro
//! preprocessor. The constants of a
//! kernel are described by one `#[repr(C)]` struct with one map entry per field; declare it with
//! [`spec_constants!`](crate::spec_constants) rather than implementing [`SpecConstants`] by hand.

use ash::vk;

use crate::pod::Pod;

/// The values and layout of a kernel's specialization constants.
///
/// Entries are checked against `bytes()` when a pipeline is created, so a wrong implementation is
/// an [`Error::InvalidSpecConstants`](crate::Error::InvalidSpecConstants), not undefined behaviour.
pub trait SpecConstants {
    /// One entry per constant: its `constant_id` in GLSL, byte offset and size in `bytes()`.
    fn map_entries() -> Vec<vk::SpecializationMapEntry>;
    /// The constants' values, laid out as `map_entries()` says.
    fn bytes(&self) -> &[u8];
}

/// No specialization constants: the kernel's GLSL defaults are used.
impl SpecConstants for () {
    fn map_entries() -> Vec<vk::SpecializationMapEntry> {
        Vec::new()
    }
    fn bytes(&self) -> &[u8] {
        &[]
    }
}

/// Types a GLSL scalar specialization constant can have: `uint`, `int`, `float`, and `bool`
/// (pass a `u32` 0 or 1: a `VkBool32`). All are 4 bytes.
pub trait SpecScalar: Pod + sealed::Sealed {}
impl SpecScalar for u32 {}
impl SpecScalar for i32 {}
impl SpecScalar for f32 {}
mod sealed {
    pub trait Sealed {}
    impl Sealed for u32 {}
    impl Sealed for i32 {}
    impl Sealed for f32 {}
}

/// Size of the field `f` selects; lets the macro size each entry without naming field types twice.
#[doc(hidden)]
pub fn field_size<S, T: SpecScalar>(_select: fn(&S) -> &T) -> usize {
    size_of::<T>()
}

/// Declares a `#[repr(C)]` struct of specialization constants and implements [`SpecConstants`]
/// for it, one map entry per field. Each field starts with `#[id = N]`, its GLSL
/// `layout(constant_id = N)`, and has type `u32`, `i32` or `f32`:
///
/// ```
/// relit_compute::spec_constants! {
///     /// Constants of `kernels/tests/spec_scale.comp`.
///     #[derive(Debug, PartialEq)]
///     pub struct MaskScale {
///         #[id = 0]
///         /// Bits of the input kept.
///         pub mask: u32,
///         #[id = 1]
///         pub scale: f32,
///     }
/// }
/// ```
///
/// The struct also derives `Clone` and `Copy`; a compile-time check proves it has no padding (so
/// its bytes are all initialised and form the pipeline-cache key).
#[macro_export]
macro_rules! spec_constants {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $(
                #[id = $id:literal]
                $(#[$field_meta:meta])*
                $field_vis:vis $field:ident : $field_ty:ty
            ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy)]
        $vis struct $name {
            $( $(#[$field_meta])* $field_vis $field: $field_ty, )*
        }

        // No padding: the size is the sum of the fields' sizes. (All SpecScalar types are 4
        // bytes with alignment 4, so this holds by construction; the check keeps it so.)
        const _: () = assert!(
            ::core::mem::size_of::<$name>() == 0 $( + ::core::mem::size_of::<$field_ty>() )*,
            "specialization constant structs must not contain padding"
        );

        impl $crate::SpecConstants for $name {
            fn map_entries() -> ::std::vec::Vec<$crate::vk::SpecializationMapEntry> {
                ::std::vec![
                    $(
                        $crate::vk::SpecializationMapEntry {
                            constant_id: $id,
                            offset: ::core::mem::offset_of!($name, $field) as u32,
                            size: $crate::__field_size(|s: &$name| &s.$field),
                        },
                    )*
                ]
            }

            fn bytes(&self) -> &[u8] {
                // SAFETY: repr(C), no padding (checked above), and every field is a SpecScalar
                // (Pod): all bytes are initialised.
                unsafe {
                    ::core::slice::from_raw_parts(
                        (self as *const Self).cast::<u8>(),
                        ::core::mem::size_of::<Self>(),
                    )
                }
            }
        }
    };
}

/// Checks that every entry lies inside `len` bytes; returns the first offending entry.
pub(crate) fn find_out_of_range(entries: &[vk::SpecializationMapEntry], len: usize) -> Option<vk::SpecializationMapEntry> {
    entries.iter().copied().find(|e| (e.offset as usize).checked_add(e.size).is_none_or(|end| end > len))
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::spec_constants! {
        #[derive(Debug)]
        struct Three {
            #[id = 4]
            a: u32,
            #[id = 0]
            /// A float constant.
            b: f32,
            #[id = 9]
            c: i32,
        }
    }

    #[test]
    fn macro_makes_one_entry_per_field_at_its_offset() {
        let entries = Three::map_entries();
        let triples: Vec<_> = entries.iter().map(|e| (e.constant_id, e.offset, e.size)).collect();
        assert_eq!(triples, vec![(4, 0, 4), (0, 4, 4), (9, 8, 4)]);
        let v = Three { a: 1, b: 2.0, c: -3 };
        let mut expected = Vec::new();
        expected.extend_from_slice(&1u32.to_ne_bytes());
        expected.extend_from_slice(&2.0f32.to_ne_bytes());
        expected.extend_from_slice(&(-3i32).to_ne_bytes());
        assert_eq!(v.bytes(), &expected[..]);
        assert!(find_out_of_range(&entries, v.bytes().len()).is_none());
        assert_eq!(find_out_of_range(&entries, 8).map(|e| e.constant_id), Some(9));
    }
}
