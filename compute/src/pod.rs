//! Plain-old-data values that may be copied to and from GPU memory as raw bytes.
//!
//! A hand-written stand-in for `bytemuck::Pod`: only the casts the runtime needs, each with its
//! safety argument in one place.

/// A type whose values are nothing but their bytes.
///
/// # Safety
///
/// Implement only for types that (1) have no padding bytes (reading padding as `u8` is undefined
/// behaviour), (2) are valid for every bit pattern (buffer reads produce whatever the GPU wrote),
/// and (3) hold no pointers, references or other owned resources. `#[repr(C)]` structs of `u32`,
/// `i32` and `f32` fields qualify; `bool`, `char`, enums and references do not.
pub unsafe trait Pod: Copy + 'static {}

// SAFETY: primitive integers and floats have no padding and every bit pattern is a value.
unsafe impl Pod for u8 {}
unsafe impl Pod for u16 {}
unsafe impl Pod for u32 {}
unsafe impl Pod for u64 {}
unsafe impl Pod for i8 {}
unsafe impl Pod for i16 {}
unsafe impl Pod for i32 {}
unsafe impl Pod for i64 {}
unsafe impl Pod for f32 {}
unsafe impl Pod for f64 {}
// SAFETY: an array has no padding between elements of a Pod type (its size is N * size_of::<T>).
unsafe impl<T: Pod, const N: usize> Pod for [T; N] {}

/// The bytes of one value (push constants, specialization data).
pub fn bytes_of<T: Pod>(value: &T) -> &[u8] {
    // SAFETY: T: Pod has no padding, so all size_of::<T>() bytes are initialised; u8 has
    // alignment 1; the lifetime is tied to `value`.
    unsafe { std::slice::from_raw_parts((value as *const T).cast::<u8>(), size_of::<T>()) }
}

/// The bytes of a slice of values.
pub fn cast_bytes<T: Pod>(values: &[T]) -> &[u8] {
    // SAFETY: as in bytes_of; size_of_val never overflows for an existing slice.
    unsafe { std::slice::from_raw_parts(values.as_ptr().cast::<u8>(), size_of_val(values)) }
}

/// The bytes of a mutable slice of values, for filling it from GPU memory.
pub(crate) fn cast_bytes_mut<T: Pod>(values: &mut [T]) -> &mut [u8] {
    // SAFETY: as in bytes_of, and any bytes written through the result form valid T values
    // (T: Pod is valid for every bit pattern).
    unsafe { std::slice::from_raw_parts_mut(values.as_mut_ptr().cast::<u8>(), size_of_val(values)) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_are_little_endian_native_layout() {
        assert_eq!(bytes_of(&0x0403_0201u32), &0x0403_0201u32.to_ne_bytes());
        assert_eq!(cast_bytes(&[1.0f32, 2.0]).len(), 8);
        let mut back = [0u32; 2];
        cast_bytes_mut(&mut back).copy_from_slice(cast_bytes(&[7u32, 9]));
        assert_eq!(back, [7, 9]);
    }
}
