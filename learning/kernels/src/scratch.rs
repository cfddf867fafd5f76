//! Reused buffers: the one way the kernels get working space without
//! allocating per call.

/// `buf[..n]` as scratch space, growing `buf` if needed (reused buffers
/// allocate only to grow); what was there is left for the caller to overwrite.
pub fn scratch<T: Copy + Default>(buf: &mut Vec<T>, n: usize) -> &mut [T] {
    if buf.len() < n {
        buf.resize(n, T::default());
    }
    &mut buf[..n]
}
