//! [`Slab`]: an immutable array that is either owned or a section of a memory-mapped cache
//! entry, read the same way.

use std::any::Any;
use std::ops::Deref;
use std::sync::Arc;

use bytemuck::Pod;

/// What keeps a slab's memory alive: a `Vec` built in this process (shared, so that a
/// slab's bytes can be kept for a cache write after the renderer is done with it), or a
/// mapping.
#[derive(Clone)]
enum Keep {
    Owned(#[allow(dead_code)] Arc<dyn Any + Send + Sync>),
    Mapped(#[allow(dead_code)] Arc<memmap2::Mmap>),
}

/// An immutable `[T]`: a `Vec` built in this process, or a section of a cache file mapped
/// into memory (read in place: its pages are faulted in as the renderer touches them, no
/// copy is made).
///
/// Why not `Cow<[T]>`: the borrow would tie every holder (the BVH, the prepared frame) to
/// the lifetime of the mapping; the `Arc` keeps the mapping alive as long as any slab of it.
pub struct Slab<T> {
    ptr: *const T,
    len: usize,
    _keep: Keep,
}

// SAFETY: a slab is never written after it is made; the memory it points to is owned by
// `_keep` (a Vec's heap buffer does not move when the Vec does, a mapping stays where it was
// mapped), so sharing `&[T]` across threads is what `[T]: Sync` allows.
unsafe impl<T: Sync> Sync for Slab<T> {}
// SAFETY: as above; moving the slab moves the owner of the memory with it.
unsafe impl<T: Send + Sync> Send for Slab<T> {}

impl<T: Send + Sync + 'static> From<Vec<T>> for Slab<T> {
    fn from(v: Vec<T>) -> Self {
        Slab {
            ptr: v.as_ptr(),
            len: v.len(),
            _keep: Keep::Owned(Arc::new(v)),
        }
    }
}

impl<T: Send + Sync + 'static> Default for Slab<T> {
    fn default() -> Self {
        Vec::new().into()
    }
}

impl<T: Pod> Slab<T> {
    /// `len` values of `T` at byte `offset` of `map`; `None` if they do not lie inside it or
    /// the offset is not aligned for `T` (a cache file's sections are 64-byte aligned and
    /// the mapping page-aligned, so a well-formed file always fits).
    pub fn mapped(map: &Arc<memmap2::Mmap>, offset: usize, len: usize) -> Option<Self> {
        let bytes = len.checked_mul(size_of::<T>())?;
        let end = offset.checked_add(bytes)?;
        let section = map.get(offset..end)?;
        let values: &[T] = bytemuck::try_cast_slice(section).ok()?;
        Some(Slab {
            ptr: values.as_ptr(),
            len: values.len(),
            _keep: Keep::Mapped(Arc::clone(map)),
        })
    }
}

impl<T: Pod> Slab<T> {
    /// The same memory as bytes, kept alive as long as either slab is (no copy).
    pub fn bytes(&self) -> Slab<u8> {
        let bytes: &[u8] = bytemuck::cast_slice(self);
        Slab {
            ptr: bytes.as_ptr(),
            len: bytes.len(),
            _keep: self._keep.clone(),
        }
    }
}

impl<T> Deref for Slab<T> {
    type Target = [T];

    #[inline]
    fn deref(&self) -> &[T] {
        // SAFETY: `ptr` and `len` describe memory owned by `_keep` (see the `Sync` impl),
        // initialized, aligned for `T` (a Vec's buffer, or checked by `try_cast_slice`).
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }
}

impl<T: std::fmt::Debug> std::fmt::Debug for Slab<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}
